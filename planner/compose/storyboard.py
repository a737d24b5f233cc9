"""Storyboard PNG of a show: each formation in 3D, drones in their light colour, as the audience sees it."""

from __future__ import annotations

import math

import numpy as np

from shows.model import Show
from shows.plots import figure_png


def _filled(show: Show) -> bool:
    fill = show.meta.get("fill")
    return isinstance(fill, list) and any(isinstance(f, dict) and f.get("fill") == "solid" for f in fill)


def storyboard_png(show: Show, columns: int = 3) -> bytes:
    """PNG bytes: one panel per formation (mid-hold positions and colours), seen from the audience: in 3D
    for contour shows, face-on (east vs up, depth layers behind one another) where a formation is filled."""
    if _filled(show):
        return _front_png(show, columns)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(show.formations)
    cols = max(1, min(columns, len(panels)))
    rows = max(1, math.ceil(len(panels) / cols))
    fig = plt.figure(figsize=(4.2 * cols, 4.8 * rows), facecolor="black")
    everything, _, _ = show.sample_positions(np.linspace(0, show.duration_s, 60))
    lo, hi = everything.reshape(-1, 3).min(axis=0), everything.reshape(-1, 3).max(axis=0)
    for k, f in enumerate(panels):
        t = (f.t_start_s + f.t_end_s) / 2
        pos, _, _ = show.sample_positions(np.array([t]))
        rgb = np.clip(show.sample_colours(np.array([t]))[:, 0] / 255.0, 0, 1)
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        ax.set_facecolor("black")
        ax.scatter(pos[:, 0, 0], pos[:, 0, 1], pos[:, 0, 2], c=np.maximum(rgb, 0.15), s=14, depthshade=False)
        homes = np.array([d.home_m for d in show.drones])
        ax.scatter(homes[:, 0], homes[:, 1], homes[:, 2], c="#555555", s=2, depthshade=False)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1] - 5, hi[1] + 5)
        ax.set_zlim(0, hi[2])
        ax.set_box_aspect((hi[0] - lo[0], max(hi[1] - lo[1] + 10, 1), hi[2]))
        ax.view_init(elev=12, azim=-75)  # from the audience side (south), a little to the east
        ax.set_title(f"{k + 1}. {f.word} ({f.colour})\nscore {f.score:.4f}  t={f.t_start_s:.0f}-{f.t_end_s:.0f} s",
                     color="white", fontsize=10)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_tick_params(colors="#888888", labelsize=6)
            axis.pane.set_facecolor((0.08, 0.08, 0.08, 1.0))
        ax.set_xlabel("east (m)", color="#888888", fontsize=7)
        ax.set_ylabel("north (m)", color="#888888", fontsize=7)
        ax.set_zlabel("up (m)", color="#888888", fontsize=7)
    fig.suptitle(f"{show.title}  —  {show.drone_count} drones, {show.duration_s:.0f} s", color="white")
    fig.tight_layout()
    return figure_png(fig, dpi=90, facecolor="black")


def _front_png(show: Show, columns: int) -> bytes:
    """The storyboard of a filled show: every formation face-on, as the audience sees it, metres to scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(show.formations)
    cols = max(1, min(columns, len(panels)))
    rows = max(1, math.ceil(len(panels) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 4.6 * rows), facecolor="black", squeeze=False)
    mids = np.array([(f.t_start_s + f.t_end_s) / 2 for f in panels])
    pos, _, _ = show.sample_positions(mids)
    rgb = np.clip(show.sample_colours(mids) / 255.0, 0, 1)
    lo, hi = pos.reshape(-1, 3).min(axis=0), pos.reshape(-1, 3).max(axis=0)
    dot = float(np.clip(9000 / show.drone_count, 2, 14))
    for k, ax in enumerate(axes.ravel()):
        ax.set_facecolor("black")
        if k >= len(panels):
            ax.axis("off")
            continue
        f = panels[k]
        order = np.argsort(-pos[:, k, 1])  # far layers first, so the front layer is drawn on top
        ax.scatter(pos[order, k, 0], pos[order, k, 2], c=np.maximum(rgb[order, k], 0.15), s=dot, linewidths=0)
        ax.set_xlim(lo[0] - 5, hi[0] + 5)
        ax.set_ylim(0, hi[2] + 5)
        ax.set_aspect("equal")
        ax.tick_params(colors="#888888", labelsize=6)
        ax.set_xlabel("east (m)", color="#888888", fontsize=7)
        ax.set_ylabel("up (m)", color="#888888", fontsize=7)
        ax.set_title(f"{k + 1}. {f.word} ({f.colour})\nscore {f.score:.4f}  t={f.t_start_s:.0f}-{f.t_end_s:.0f} s",
                     color="white", fontsize=10)
    fig.suptitle(f"{show.title}  —  {show.drone_count} drones, {show.duration_s:.0f} s (seen from the audience)",
                 color="white")
    fig.tight_layout()
    return figure_png(fig, dpi=90, facecolor="black")
