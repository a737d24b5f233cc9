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


def _resample_same_length(rings: np.ndarray, m: int) -> np.ndarray:
    """:func:`resample_closed` (default start) of rings (G, K, 2) of one length at once: (G, m, 2),
    the same numbers as one call per ring (the same sums, and ``np.interp``'s formula)."""
    g, k, _ = rings.shape
    rows = np.arange(g)[:, None]
    x, y = rings[..., 0], rings[..., 1]
    top = y == y.max(axis=1, keepdims=True)  # topmost vertex, then leftmost, then first (np.lexsort)
    leftmost = top & (x == np.where(top, x, np.inf).min(axis=1, keepdims=True))
    start = np.argmax(leftmost, axis=1)
    ring = rings[rows, (start[:, None] + np.arange(k)) % k]
    closed = np.concatenate([ring, ring[:, :1]], axis=1)
    seg = np.linalg.norm(np.diff(closed, axis=1), axis=2)
    cum = np.concatenate([np.zeros((g, 1)), np.cumsum(seg, axis=1)], axis=1)
    total = cum[:, -1:]
    targets = np.arange(m) * (total / m)  # (G, m)
    j = (cum[:, None, :] <= targets[:, :, None]).sum(axis=2) - 1  # xp[j] <= x < xp[j + 1]
    j = np.clip(j, 0, k - 1)
    x0, x1 = cum[rows, j], cum[rows, j + 1]
    out = np.empty((g, m, 2))
    for c in range(2):
        f0, f1 = closed[rows, j, c], closed[rows, j + 1, c]
        with np.errstate(invalid="ignore", divide="ignore"):
            v = (f1 - f0) / (x1 - x0) * (targets - x0) + f0
        out[..., c] = np.where(x0 == targets, f0, v)
    flat = total[:, 0] <= 0
    out[flat] = ring[flat, :1]
    return out


def resample_many(rings: list[np.ndarray | None], m: int) -> list[np.ndarray | None]:
    """:func:`resample_closed` (default start) of many rings at once (rings of one length together):
    the same (m, 2) arrays; ``None`` stays ``None``."""
    out: list[np.ndarray | None] = [None] * len(rings)
    by_len: dict[int, list[int]] = {}
    for n, r in enumerate(rings):
        if r is not None:
            by_len.setdefault(len(r), []).append(n)
    for k, members in by_len.items():
        if k < 2:
            for n in members:
                out[n] = resample_closed(rings[n], m)  # type: ignore[arg-type]  # raises as it does
            continue
        pts = _resample_same_length(np.stack([np.asarray(rings[n], dtype=np.float64) for n in members]), m)
        for n, q in zip(members, pts, strict=True):
            out[n] = q
    return out


def gap_ratios(rings: list[np.ndarray | None], m: int, skip: int = 3) -> np.ndarray:
    """:func:`gap_ratio` of many rings at once (rings of one length computed together): (B,) float64,
    0.0 for ``None``."""
    out = np.zeros(len(rings))
    by_len: dict[int, list[int]] = {}
    for n, r in enumerate(rings):
        if r is not None:
            by_len.setdefault(len(r), []).append(n)
    i, j = np.triu_indices(m, 1)
    far = np.minimum(j - i, m - (j - i)) >= skip
    i, j = i[far], j[far]  # each pair of drones at least ``skip`` places apart, once
    for k, members in by_len.items():
        if k < 2 or m <= 2 * skip:
            for n in members:
                out[n] = gap_ratio(rings[n], m, skip)  # type: ignore[arg-type]
            continue
        pts = _resample_same_length(np.stack([np.asarray(rings[n], dtype=np.float64) for n in members]), m)
        x, y = np.ascontiguousarray(pts[..., 0]), np.ascontiguousarray(pts[..., 1])
        ex, ey = np.diff(np.concatenate([x, x[:, :1]], axis=1), axis=1), np.diff(np.concatenate([y, y[:, :1]], axis=1), axis=1)
        spacing = np.sqrt(ex * ex + ey * ey).mean(axis=1)
        # sqrt is monotone and correctly rounded: the root of the least square is the least distance
        nearest = np.sqrt(((x[:, i] - x[:, j]) ** 2 + (y[:, i] - y[:, j]) ** 2).min(axis=1))
        with np.errstate(invalid="ignore", divide="ignore"):
            out[members] = np.where(spacing <= 0, np.inf, nearest / spacing)
    return out
