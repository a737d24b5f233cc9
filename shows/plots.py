"""PNG of a safety report: nearest-neighbour distance, speeds and acceleration over show time."""

from __future__ import annotations

import io

import numpy as np

from .safety import SafetyReport


def figure_png(fig, **savefig_kw) -> bytes:
    """PNG bytes of a matplotlib figure, which is then closed (write them with :func:`shows.io.write_atomic`)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", **savefig_kw)
    finally:
        plt.close(fig)
    return buf.getvalue()


def report_png(report: SafetyReport, title: str = "") -> bytes:
    """PNG bytes with three panels: nearest-neighbour distance, max speeds, max acceleration vs time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s, env = report.series, report.envelope
    t = s["t_s"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    ax = axes[0]
    ax.plot(t, s["nn_distance_m"], color="tab:blue", lw=1, label="nearest-neighbour distance (all drones)")
    ax.axhline(env.min_distance_m, color="tab:red", ls="--", label=f"min distance {env.min_distance_m:g} m")
    c = report.closest
    if np.isfinite(c.distance_m):
        ax.plot([c.t_s], [c.distance_m], "o", color="tab:red",
                label=f"closest pair {c.drone_a}-{c.drone_b}: {c.distance_m:.2f} m")
    ax.set_ylabel("m")
    ax.set_ylim(0, max(env.min_distance_m * 3, float(np.nanpercentile(s["nn_distance_m"], 95)) * 1.2))
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[1]
    ax.plot(t, s["speed_xy_m_s"], color="tab:green", lw=1, label="max horizontal speed")
    ax.plot(t, s["speed_z_m_s"], color="tab:purple", lw=1, label="max vertical speed")
    ax.axhline(env.max_speed_xy_m_s, color="tab:green", ls="--", lw=0.8, label=f"limit {env.max_speed_xy_m_s:g} m/s")
    ax.axhline(env.max_speed_z_m_s, color="tab:purple", ls="--", lw=0.8, label=f"limit {env.max_speed_z_m_s:g} m/s")
    ax.set_ylabel("m/s")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[2]
    ax.plot(t, s["accel_m_s2"], color="tab:orange", lw=1, label="max acceleration (sampled)")
    ax.axhline(env.max_accel_m_s2, color="tab:orange", ls="--", lw=0.8, label=f"limit {env.max_accel_m_s2:g} m/s²")
    ax.set_ylabel("m/s²")
    ax.set_xlabel("show time (s)")
    ax.legend(loc="upper right", fontsize=8)
    verdict = "OK" if report.ok else f"{len(report.violations)} VIOLATION(S)"
    fig.suptitle(f"{title}  —  safety check: {verdict}".strip(" —"))
    fig.tight_layout()
    return figure_png(fig, dpi=100)
