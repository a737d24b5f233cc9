"""Session 12's try for issue 11, not taken: the final drones of an ordered formation kept on its corners.

The shipped post-processing (the paper's) cuts the best contour into M equal joined segments
(:func:`planner.contour.resample_closed`). For an ordered formation, whose contour is the polygon
through its own drones, that rounds off every corner the even spacing misses: the polygon flown
keeps a median 0.966 of the scored one (normalised-mask IoU, seed 0's paper words), 0.811 at worst.
:func:`resample_keeping_corners` keeps the corners (median 0.978, 0.942 at worst), but the judge and
blind readers both read its formations slightly worse (docs/scorer.md, "Session 12"). Kept here so
that ``bench/paper_assess.py --keep-corners`` repeats the try.
"""

from __future__ import annotations

import numpy as np

from planner.contour import resample_closed

#: A vertex where a closed outline turns by at least this many degrees is a corner that
#: :func:`resample_keeping_corners` gives a drone of its own.
CORNER_TURN_DEG = 25.0

#: A drone moved onto a corner keeps at least this fraction of the even spacing, along the outline,
#: from the drones before and after it.
CORNER_MIN_GAP = 0.5


def turning_deg(ring: np.ndarray) -> np.ndarray:
    """How far the closed polyline ``ring`` (K, 2) turns at each vertex: (K,) degrees in [0, 180]."""
    ring = np.asarray(ring, dtype=np.float64)
    into, out = ring - np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0) - ring
    cross = into[:, 0] * out[:, 1] - into[:, 1] * out[:, 0]
    return np.degrees(np.abs(np.arctan2(cross, (into * out).sum(axis=1))))


def resample_keeping_corners(ring: np.ndarray, m: int, turn_deg: float = CORNER_TURN_DEG,
                             min_gap: float = CORNER_MIN_GAP) -> np.ndarray:
    """``m`` drones along the closed polyline ``ring`` (K, 2), evenly spaced, on its corners.

    :func:`resample_closed` cuts every corner its even spacing does not happen to hit, so the
    polygon through its points is rounder than ``ring``. Here the spacing starts at the sharpest
    corner, and each further corner (turning by ``turn_deg`` or more, sharpest first) takes the drone
    nearest to it along the outline, when that drone is at most half a spacing away and would stay
    ``min_gap`` spacings or more from the drones before and after it. A drone moves only along the
    outline, by half a spacing at most, and the drones keep the ring's order: (m, 2). A ring with
    no corner gives :func:`resample_closed`'s points.
    """
    ring = np.asarray(ring, dtype=np.float64)
    turn = turning_deg(ring) if len(ring) >= 3 else np.zeros(len(ring))
    corners = [int(i) for i in np.argsort(-turn, kind="stable") if turn[i] >= turn_deg]
    closed = np.vstack([ring, ring[:1]])
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    total = cum[-1]
    if not corners or m < 3 or total <= 0:
        return resample_closed(ring, m)
    spacing = total / m
    pos = cum[corners[0]] + np.arange(m) * spacing  # along the outline from vertex 0, unwrapped
    moved = np.zeros(m, dtype=bool)
    moved[0] = True
    tol = 1e-9 * spacing  # a corner half a spacing away (a square's at 30 drones) still counts
    for c in corners[1:]:
        at = pos[0] + (cum[c] - pos[0]) % total
        j = int(np.rint((at - pos[0]) / spacing))  # the nearest slot of the even spacing
        if j == m:  # just behind the first drone
            j, at = 0, at - total
        if moved[j] or abs(at - pos[0] - j * spacing) > spacing / 2 + tol:
            continue
        before = at - (pos[j - 1] if j > 0 else pos[-1] - total)
        after = (pos[j + 1] if j < m - 1 else pos[0] + total) - at
        if min(before, after) >= min_gap * spacing - tol:
            pos[j], moved[j] = at, True
    pos %= total
    return np.column_stack([np.interp(pos, cum, closed[:, 0]), np.interp(pos, cum, closed[:, 1])])
