"""Contour post-processing: M robots evenly spaced along a closed outline."""

from __future__ import annotations

import numpy as np


def resample_closed(ring: np.ndarray, m: int, start: int | None = None) -> np.ndarray:
    """Divide the closed polyline ``ring`` (K, 2) into ``m`` equal, joined segments; return their end points.

    The result (m, 2) follows the ring's direction. It starts at vertex ``start`` of the ring, or,
    by default, at the topmost vertex (largest y, then smallest x) so that results are stable.
    """
    ring = np.asarray(ring, dtype=np.float64)
    if m < 1 or len(ring) < 2:
        raise ValueError(f"need m >= 1 and a ring of >= 2 vertices, got m={m}, {len(ring)} vertices")
    if start is None:
        start = int(np.lexsort((ring[:, 0], -ring[:, 1]))[0])
    ring = np.roll(ring, -start, axis=0)
    closed = np.vstack([ring, ring[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    if total <= 0:
        return np.repeat(ring[:1], m, axis=0)
    targets = np.arange(m) * (total / m)
    x = np.interp(targets, cum, closed[:, 0])
    y = np.interp(targets, cum, closed[:, 1])
    return np.column_stack([x, y])


def fit_centred(points: np.ndarray, span: float) -> np.ndarray:
    """Points (K, 2) moved and scaled uniformly so their bounding box is centred in the unit square
    with its longer side ``span`` (a shape's position and size taken out, its proportions kept)."""
    pts = np.asarray(points, dtype=np.float64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (pts - (lo + hi) / 2) / max(float((hi - lo).max()), 1e-9) * span + 0.5


def gap_ratio(ring: np.ndarray, m: int, skip: int = 3) -> float:
    """How legible ``m`` drones evenly spaced on ``ring`` are: the smallest distance between two drones
    at least ``skip`` places apart along the contour, over the spacing of neighbours.

    About 2.9 for a circle; well below 1 when two parts of the outline run close together (a slit
    that almost closes a ring, a thin spike), where an audience sees two lines of drones instead of one
    outline (and the show needs depth layers to keep them apart).
    """
    pts = resample_closed(ring, m)
    spacing = float(np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1).mean())
    if spacing <= 0 or m <= 2 * skip:
        return float("inf")
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
    idx = np.arange(m)
    sep = np.abs(idx[:, None] - idx[None, :])
    sep = np.minimum(sep, m - sep)
    return float(d[sep >= skip].min() / spacing)
