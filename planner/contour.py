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
