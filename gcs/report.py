"""The flight report: figures from a :class:`gcs.flightdata.FlightRecord`, written as JSON + PNG (+ Rerun).

Figures: ``landed`` (every vehicle on the ground and disarmed), ``closest_pair`` flown (pairs with both
vehicles below the show's min navigation altitude are exempt, as in the show checker), per-vehicle
``tracking`` error against the show while the vehicle was flown by setpoints, LED timing (when the
LED_CONTROL carrying each colour switch went out, against the light program), the setpoint loop's
achieved rate and period, and every event.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.distance import pdist

from gcs.flightdata import FlightRecord, Role
from shows.io import write_atomic
from shows.model import Show
from shows.plots import figure_png

if TYPE_CHECKING:
    import rerun.blueprint as rrb


def _arrays(rec: FlightRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(rec.t_s, dtype=np.float64)
    n = len(rec.sysids)
    if len(t) == 0:
        e = np.zeros((0, n, 3))
        return t, e, e, np.zeros((0, n), np.int8), np.zeros((0, n), bool)
    return (t, np.stack(rec.pos_enu_m).astype(np.float64), np.stack(rec.plan_enu_m).astype(np.float64),
            np.stack(rec.role), np.stack(rec.lost))


def closest_pair(t: np.ndarray, pos: np.ndarray, role: np.ndarray, min_nav_alt_m: float) -> dict | None:
    """Closest pair of airborne vehicles over the recording: {a, b, t_s, distance_m} (sysids)."""
    best: dict | None = None
    flying = np.isin(role, [int(Role.TAKEOFF), int(Role.SHOW), int(Role.LAND), int(Role.FAILSAFE), int(Role.ABORT)])
    for k in range(len(t)):
        idx = np.flatnonzero(flying[k] & np.isfinite(pos[k, :, 0]) & (pos[k, :, 2] > 0.3))
        if len(idx) < 2:
            continue
        p = pos[k, idx]
        d = pdist(p)
        low = p[:, 2] < min_nav_alt_m
        a_i, b_i = np.triu_indices(len(idx), 1)
        d = np.where(low[a_i] & low[b_i], np.inf, d)
        j = int(np.argmin(d))
        if np.isfinite(d[j]) and (best is None or d[j] < best["distance_m"]):
            best = {"a": int(idx[a_i[j]]) + 1, "b": int(idx[b_i[j]]) + 1, "t_s": round(float(t[k]), 3),
                    "distance_m": round(float(d[j]), 3)}
    return best


def tracking(pos: np.ndarray, plan: np.ndarray, role: np.ndarray, lost: np.ndarray, sysids: list[int]) -> dict:
    """Per vehicle {rms_m, max_m, samples}: error to the plan while flown by setpoints (role SHOW)."""
    out = {}
    for i, sysid in enumerate(sysids):
        m = (role[:, i] == Role.SHOW) & ~lost[:, i] & np.isfinite(pos[:, i, 0])
        err = np.linalg.norm(pos[m, i] - plan[m, i], axis=1)
        out[str(sysid)] = {
            "rms_m": round(float(np.sqrt(np.mean(err**2))), 3) if len(err) else None,
            "max_m": round(float(err.max()), 3) if len(err) else None,
            "samples": int(len(err)),
        }
    return out


def led_timing(show: Show, rec: FlightRecord) -> dict:
    """When each colour keyframe was reached on the LED commands, against the light program (show s).

    Every keyframe whose colour differs from the previous one counts: a hard switch must show its
    colour at its time, a fade must have arrived there. The delay is that of the first LED_CONTROL
    carrying that colour, searched from one tick before a switch, or from halfway through a fade (a
    slow fade rounds to its final colour early: arriving early counts as on time), up to the next
    keyframe (later is missed). A switch must match exactly; a fade within one tick's colour step
    (+1 for rounding), since ticks need not fall on the keyframe.
    """
    sent: dict[int, list[tuple[float, tuple[int, int, int]]]] = {}
    for t, i, r, g, b in rec.led_sent:
        sent.setdefault(i, []).append((t, (r, g, b)))
    tick = float(np.median(np.diff(rec.t_s))) if len(rec.t_s) > 2 else 0.1
    delays, missed = [], 0
    t_first, t_end = (rec.t_s[0], rec.t_s[-1]) if rec.t_s else (0.0, 0.0)
    for i, d in enumerate(show.drones):
        lp = d.lights
        mine = sent.get(i, [])
        for k in range(1, len(lp.t_s)):
            tk = float(lp.t_s[k])
            if np.array_equal(lp.rgb[k], lp.rgb[k - 1]) or not t_first <= tk <= t_end - 1.0:
                continue
            want = np.asarray(lp.rgb[k], dtype=np.int64)
            t_prev = float(lp.t_s[k - 1])
            start = 0.5 * (tk + t_prev) if lp.fade[k] else tk - tick - 1e-9
            # a fade is sampled once a tick: the colour sent nearest its end may be a tick's step short
            tol = rec.led_colour_tol
            if lp.fade[k]:
                step = np.abs(want - np.asarray(lp.rgb[k - 1], dtype=np.int64)).max() * tick / max(tk - t_prev, tick)
                tol = max(tol, 1 + int(math.ceil(step)))
            # a colour first sent after the next keyframe was missed (the same colour may come back later)
            stop = float(lp.t_s[k + 1]) + tick if k + 1 < len(lp.t_s) else math.inf
            hit = [t for t, c in mine if start <= t <= stop and np.abs(np.asarray(c) - want).max() <= tol]
            if hit:
                delays.append(max(0.0, hit[0] - tk))
            else:
                missed += 1
    arr = np.abs(np.asarray(delays))
    return {
        "keyframes": int(len(arr)),
        "missed": missed,
        "mean_abs_s": round(float(arr.mean()), 4) if len(arr) else None,
        "max_abs_s": round(float(arr.max()), 4) if len(arr) else None,
        "p99_abs_s": round(float(np.percentile(arr, 99)), 4) if len(arr) else None,
    }


def loop_stats(rec: FlightRecord, speedup: float) -> dict:
    """Achieved setpoint rate (per show second) and tick period (wall ms): mean, p99, max."""
    w = np.diff(np.asarray(rec.wall_s))
    t = np.asarray(rec.t_s)
    if len(w) < 2:
        return {"ticks": len(t)}
    return {
        "ticks": len(t),
        "rate_hz_show": round(float((len(t) - 1) / max(t[-1] - t[0], 1e-9)), 2),
        "period_ms_wall_mean": round(float(w.mean() * 1e3), 2),
        "period_ms_wall_p99": round(float(np.percentile(w, 99) * 1e3), 2),
        "period_ms_wall_max": round(float(w.max() * 1e3), 2),
        "speedup": speedup,
        "tick_ms_mean": round(float(np.mean(rec.tick_ms)), 3) if rec.tick_ms else None,
        "tick_ms_p99": round(float(np.percentile(rec.tick_ms, 99)), 3) if rec.tick_ms else None,
        "setpoints_sent": rec.setpoints_sent,
        "overruns": rec.overruns,
    }


def build_report(show: Show, rec: FlightRecord, speedup: float = 1.0, extra: dict | None = None) -> dict:
    """The report dict (JSON-ready)."""
    t, pos, plan, role, lost = _arrays(rec)
    final_ok = [not armed and r in (int(Role.DONE), int(Role.OUT)) for armed, r in
                zip(rec.final_armed, rec.final_role, strict=True)]
    track = tracking(pos, plan, role, lost, rec.sysids)
    rms = [v["rms_m"] for v in track.values() if v["rms_m"] is not None]
    report = {
        "show": show.title,
        "drones": show.drone_count,
        "landed": bool(final_ok) and all(final_ok),
        # every vehicle flew its whole show (none left it by a failsafe, a lost link or a refusal)
        "flown": bool(rec.completed) and all(rec.completed) and not rec.stalled,
        "left_show": [s for k, s in enumerate(rec.sysids) if not (k < len(rec.completed) and rec.completed[k])],
        "stalled": rec.stalled,
        "aborted": rec.aborted,
        "crashed": list(rec.crashed),
        "closest_pair": closest_pair(t, pos, role, show.safety.min_nav_altitude_m),
        "min_distance_m": show.safety.min_distance_m,
        "tracking": track,
        "tracking_summary": {"rms_m_mean": round(float(np.mean(rms)), 3) if rms else None,
                             "max_m": max((v["max_m"] for v in track.values() if v["max_m"] is not None),
                                          default=None)},
        "led_timing": led_timing(show, rec),
        "loop": loop_stats(rec, speedup),
        "vehicles": [{"sysid": s, "final_role": Role(r).name, "armed": a}
                     for s, r, a in zip(rec.sysids, rec.final_role, rec.final_armed, strict=True)],
        "events": [vars(e) for e in rec.events],
        "duration_s": round(float(t[-1] - t[0]), 2) if len(t) else 0.0,
    }
    if extra:
        report.update(extra)
    return report


def write_report(report: dict, path: str | Path) -> None:
    """Write the report JSON atomically."""
    write_atomic(path, (json.dumps(report, indent=1) + "\n").encode("utf-8"))


def write_png(show: Show, rec: FlightRecord, report: dict, path: str | Path) -> None:
    """Four panels: top view and audience view (planned vs flown), tracking error, nearest neighbour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, pos, plan, role, lost = _arrays(rec)
    n = len(rec.sysids)
    full_t = np.linspace(0.0, show.duration_s, 400)
    fp, _, _ = show.sample_positions(full_t)
    fig, ax = plt.subplots(2, 2, figsize=(13, 9))
    colours = plt.cm.tab20(np.linspace(0, 1, max(n, 2)))
    for i in range(n):
        c = colours[i % len(colours)]
        for a, (u, v) in zip((ax[0, 0], ax[0, 1]), ((0, 1), (0, 2)), strict=True):
            a.plot(fp[i, :, u], fp[i, :, v], "--", color=c, lw=0.8, alpha=0.7)
            a.plot(pos[:, i, u], pos[:, i, v], "-", color=c, lw=1.2)
    ax[0, 0].set(title="top view: planned (dashed) vs flown", xlabel="x east (m)", ylabel="y north (m)")
    ax[0, 1].set(title="audience view", xlabel="x (m)", ylabel="z up (m)")
    for a in ax[0]:
        a.set_aspect("equal", adjustable="datalim")
        a.grid(alpha=0.3)
    err = np.linalg.norm(pos - plan, axis=2)
    err = np.where(role == Role.SHOW, err, np.nan)
    for i in range(n):
        ax[1, 0].plot(t, err[:, i], color=colours[i % len(colours)], lw=0.8)
    ax[1, 0].axhline(3.0, color="orange", ls=":", label="drift flag 3 m")
    ax[1, 0].set(title="tracking error while flown by setpoints", xlabel="show time (s)", ylabel="m")
    ax[1, 0].legend(loc="upper right")
    nn = np.full(len(t), np.nan)
    for k in range(len(t)):
        ok = np.isfinite(pos[k, :, 0]) & (pos[k, :, 2] > show.safety.min_nav_altitude_m)
        if ok.sum() >= 2:
            nn[k] = pdist(pos[k, ok]).min()
    ax[1, 1].plot(t, nn, color="k", lw=1, label="closest pair flown (above min nav alt)")
    ax[1, 1].axhline(show.safety.min_distance_m, color="red", ls=":", label="show min distance")
    for ev in rec.events:
        if ev.kind not in ("landed", "retry", "param_set"):
            ax[1, 1].axvline(ev.t_s, color="tab:purple", alpha=0.4, lw=0.8)
    cp = report.get("closest_pair") or {}
    ax[1, 1].set(title=f"separation; closest {cp.get('distance_m', '-')} m (sysid {cp.get('a')}-{cp.get('b')}); "
                 f"purple: events", xlabel="show time (s)", ylabel="m")
    ax[1, 1].legend(loc="upper right")
    fig.suptitle(f"{show.title}: {n} vehicles, landed={report['landed']}, "
                 f"tracking rms mean {report['tracking_summary']['rms_m_mean']} m")
    fig.tight_layout()
    write_atomic(path, figure_png(fig, dpi=90))


#: Events drawn as warnings in the flight's event log (the rest are informational).
WARN_EVENTS = frozenset({"vehicle_failsafe", "drift", "link_lost", "abort", "command_failed", "fleet_silent", "crashed",
                         "retry"})


def commanded_colours(rec: FlightRecord, t: np.ndarray) -> np.ndarray:
    """(T, N, 3) uint8: per tick time the colour of the last LED_CONTROL sent to each vehicle at or
    before it (black before the first), from ``rec.led_sent`` -- what the vehicles were told to show."""
    n = len(rec.sysids)
    out = np.zeros((len(t), n, 3), dtype=np.uint8)
    by_vehicle: dict[int, list[tuple[float, int, int, int]]] = {}
    for ts, i, r, g, b in rec.led_sent:
        by_vehicle.setdefault(int(i), []).append((float(ts), r, g, b))
    for i, sent in by_vehicle.items():
        sent.sort(key=lambda x: x[0])
        times = np.array([x[0] for x in sent])
        rgb = np.array([x[1:] for x in sent], dtype=np.uint8)
        k = np.searchsorted(times, t, side="right") - 1
        out[k >= 0, i] = rgb[k[k >= 0]]
    return out


def closest_pair_flown(t: np.ndarray, pos: np.ndarray, role: np.ndarray, min_nav_alt_m: float) -> np.ndarray:
    """(T,) closest pair of airborne vehicles per tick as :func:`closest_pair` counts it; NaN if < 2 fly."""
    from shows.review import closest_pair_series

    flying = np.isin(role, [int(r) for r in (Role.TAKEOFF, Role.SHOW, Role.LAND, Role.FAILSAFE, Role.ABORT)])
    out = np.full(len(t), np.nan)
    for k in range(len(t)):
        ok = flying[k] & np.isfinite(pos[k, :, 0]) & (pos[k, :, 2] > 0.3)
        if ok.sum() >= 2:
            out[k] = closest_pair_series(pos[k, ok][:, None, :], min_nav_alt_m)[0]
    return out


def flight_blueprint(show: Show, pos: np.ndarray) -> rrb.Blueprint:
    """The flight layout (the same for every flight mode): planned vs flown in 3D from the audience,
    tracking error per vehicle, closest pair with event markers, and the event log."""
    import rerun.blueprint as rrb

    from shows.rerunkit import audience_eye

    planned = show.sample_positions(np.linspace(0.0, show.duration_s, 60))[0]
    eye, target = audience_eye(np.concatenate([planned.reshape(-1, 3), pos.reshape(-1, 3)]),
                               show.meta.get("audience_position_m"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="flown (LED colours commanded) vs planned (white)", origin="flight",
                              contents=["+ $origin/**", "- $origin/tracking/**", "- $origin/separation/**",
                                        "- $origin/events"],
                              eye_controls=rrb.EyeControls3D(position=eye, look_target=target, eye_up=[0, 0, 1]),
                              line_grid=rrb.LineGrid3D(visible=False)),
            rrb.Vertical(
                rrb.TimeSeriesView(name="tracking error per vehicle (m), while flown by setpoints",
                                   origin="flight/tracking", plot_legend=rrb.PlotLegend(visible=False)),
                rrb.TimeSeriesView(name="closest pair flown (m); diamonds: events", origin="flight/separation"),
                rrb.TextLogView(name="events", origin="flight/events"),
                row_shares=[2, 2, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="show_time", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
    )


def write_rerun(show: Show, rec: FlightRecord, path: str | Path, strict: bool = False) -> bool:
    """The flight in Rerun on the ``show_time`` timeline (layout: :func:`flight_blueprint`).

    Entities: ``flight/flown`` (vehicles as flown, coloured by the LED_CONTROL last sent to each, unlit
    grey, system-id labels), ``flight/planned`` (where the show had them), ``flight/trails``, static
    ``flight/planned_paths``, ground, homes and audience; ``flight/tracking/<sysid>`` (error to the
    plan while flown by setpoints) with the drift flag; ``flight/separation`` (closest pair flown,
    the show's minimum distance, ``events`` as markers); ``flight/events`` (text log) and
    ``flight/event_markers`` (where each event happened, for 3 s). False (warned once) on failure;
    ``strict`` raises instead (tests).
    """
    try:
        _write_rerun(show, rec, path)
        return True
    except Exception as exc:  # noqa: BLE001 - logging must never take a flight down
        if strict:
            raise
        warnings.warn(f"Rerun recording {path} failed: {exc}", RuntimeWarning, stacklevel=2)
        return False


def _write_rerun(show: Show, rec: FlightRecord, path: str | Path) -> None:
    import rerun as rr

    from shows.rerunkit import display_colours, log_scene

    t, pos, plan, role, lost = _arrays(rec)
    stream = rr.RecordingStream("clipswarm-flight")
    stream.save(str(path))
    stream.send_blueprint(flight_blueprint(show, pos))
    audience = show.meta.get("audience_position_m")
    log_scene(rr, stream, "flight", np.array([d.home_m for d in show.drones]),
              audience if isinstance(audience, list) and len(audience) == 3 else None)
    full_t = np.linspace(0.0, show.duration_s, 400)
    fp, _, _ = show.sample_positions(full_t)
    stream.log("flight/planned_paths", rr.LineStrips3D(list(fp), colors=[(90, 90, 100)], radii=0.03), static=True)
    labels = [str(s) for s in rec.sysids]
    leds = commanded_colours(rec, t)
    stride = max(1, int(round(len(t) / max(1.0, (t[-1] - t[0]) * 10)))) if len(t) > 1 else 1
    frames = list(range(0, len(t), stride))
    for j, k in enumerate(frames):
        stream.set_time("show_time", duration=float(t[k]))
        ok = np.isfinite(pos[k, :, 0])
        colours = display_colours(leds[k])
        stream.log("flight/planned", rr.Points3D(plan[k], colors=[(235, 235, 235)], radii=0.18))
        stream.log("flight/flown", rr.Points3D(pos[k, ok], colors=colours[ok], radii=0.5,
                                               labels=[s for s, o in zip(labels, ok, strict=True) if o],
                                               show_labels=len(labels) <= 60))
        trail = pos[frames[max(0, j - 30)] : k + 1 : stride]
        if len(trail) >= 2:
            strips = [trail[np.isfinite(trail[:, i, 0]), i] for i in range(pos.shape[1])]
            stream.log("flight/trails", rr.LineStrips3D(strips, colors=colours, radii=0.05))
    stream.reset_time()
    _log_series(rr, stream, show, rec, t, pos, plan, role, lost)
    _log_events(rr, stream, rec, t, pos)
    stream.flush(timeout_sec=60.0)
    stream.disconnect()


def _log_series(rr, stream, show: Show, rec: FlightRecord, t, pos, plan, role, lost) -> None:
    """Tracking error per vehicle (while flown by setpoints) and the closest pair flown, with limits."""
    def column(entity: str, values: np.ndarray, name: str, colour=None) -> None:
        style = rr.SeriesLines(names=[name], colors=[colour]) if colour else rr.SeriesLines(names=[name])
        stream.log(entity, style, static=True)
        ok = np.isfinite(values)
        if ok.any():
            stream.send_columns(entity, indexes=[rr.TimeColumn("show_time", duration=t[ok])],
                                columns=rr.Scalars.columns(scalars=values[ok]))

    err = np.linalg.norm(pos - plan, axis=2) if len(t) else np.zeros((0, len(rec.sysids)))
    for i, sysid in enumerate(rec.sysids):
        shown = (role[:, i] == Role.SHOW) & ~lost[:, i]
        column(f"flight/tracking/{sysid}", np.where(shown, err[:, i], np.nan), f"sysid {sysid}")
    if len(t):
        column("flight/tracking/drift_flag_m", np.full(len(t), 3.0), "drift flag 3 m", (255, 150, 0))
        column("flight/separation/closest_pair_m", closest_pair_flown(t, pos, role, show.safety.min_nav_altitude_m),
               "closest pair flown", (255, 200, 0))
        column("flight/separation/min_distance_m", np.full(len(t), show.safety.min_distance_m),
               "show minimum distance", (255, 60, 60))


def _log_events(rr, stream, rec: FlightRecord, t, pos) -> None:
    """Every event as a log line, a diamond on the separation plot and, for 3 s, a marker where it happened."""
    if not rec.events:
        return
    stream.log("flight/separation/events", rr.SeriesPoints(names=["events"], colors=[(200, 120, 255)],
                                                           markers=["diamond"], marker_sizes=[6]), static=True)
    sysids = list(rec.sysids)
    for ev in sorted(rec.events, key=lambda e: e.t_s):
        stream.set_time("show_time", duration=float(ev.t_s))
        warn = ev.kind in WARN_EVENTS
        stream.log("flight/events", rr.TextLog(f"sysid {ev.sysid}: {ev.kind}: {ev.text}",
                                               level="WARN" if warn else "INFO"))
        stream.log("flight/separation/events", rr.Scalars(0.0))
        if ev.sysid in sysids and len(t):
            k = int(np.clip(np.searchsorted(t, ev.t_s), 0, len(t) - 1))
            p = pos[k, sysids.index(ev.sysid)]
            if np.isfinite(p).all():
                stream.log("flight/event_markers", rr.Points3D([p], colors=[(200, 120, 255)], radii=1.2,
                                                               labels=[f"{ev.sysid}: {ev.kind}"], show_labels=True))
                stream.set_time("show_time", duration=float(ev.t_s) + 3.0)
                stream.log("flight/event_markers", rr.Clear(recursive=False))
    stream.reset_time()
