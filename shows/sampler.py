"""Fast sampling of a whole fleet at one instant (for a ground station's setpoint loop).

``Trajectory.sample`` is vectorised over time for one drone; a GCS needs the opposite: every drone
at one time, many times a second. :class:`FleetSampler` packs all keyframes into padded (N, K)
arrays once and evaluates every drone's Hermite segment (and light colour) in a few numpy ops.
"""

from __future__ import annotations

import numpy as np

from .model import Show


def _pad(rows: list[np.ndarray], fill: float) -> np.ndarray:
    k = max(len(r) for r in rows)
    out = np.full((len(rows), k) + rows[0].shape[1:], fill, dtype=np.float64)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


class FleetSampler:
    """Position, velocity, acceleration and colour of every drone of a show at a time t_s.

    Matches ``Trajectory.sample`` / ``LightProgram.sample`` exactly (same holds before the first and
    after the last keyframe).
    """

    def __init__(self, show: Show) -> None:
        trs = [d.trajectory for d in show.drones]
        self._n = len(trs)
        self._count = np.array([len(t.t_s) for t in trs])
        self._t = _pad([t.t_s for t in trs], np.inf)
        self._p = _pad([t.pos_m for t in trs], 0.0)
        self._v = _pad([t.vel_m_s for t in trs], 0.0)
        lps = [d.lights for d in show.drones]
        self._lcount = np.array([len(lp.t_s) for lp in lps])
        self._lt = _pad([lp.t_s for lp in lps], np.inf)
        self._lrgb = _pad([lp.rgb.astype(np.float64) for lp in lps], 0.0)
        self._lfade = _pad([lp.fade.astype(np.float64) for lp in lps], 0.0) > 0.5
        self._rows = np.arange(self._n)

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pos (N, 3) m, vel (N, 3) m/s, acc (N, 3) m/s²) of every drone at time t_s (ENU)."""
        rows, count = self._rows, self._count
        c = (self._t <= t_s).sum(axis=1)
        i = np.clip(c - 1, 0, np.maximum(count - 2, 0))
        single = count == 1
        j = np.where(single, i, i + 1)
        t0, t1 = self._t[rows, i], self._t[rows, j]
        h = np.where(single, 1.0, t1 - t0)[:, None]
        s = np.clip((t_s - t0) / h[:, 0], 0.0, 1.0)[:, None]
        p0, p1 = self._p[rows, i], self._p[rows, j]
        m0, m1 = self._v[rows, i] * h, self._v[rows, j] * h
        s2, s3 = s * s, s * s * s
        pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
        vel = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1) / h
        acc = ((12 * s - 6) * p0 + (6 * s - 4) * m0 + (-12 * s + 6) * p1 + (6 * s - 2) * m1) / (h * h)
        end = self._t[rows, count - 1]
        still = (single | (t_s < self._t[:, 0]) | (t_s > end))[:, None]
        pos = np.where(single[:, None], p0, pos)
        return pos, np.where(still, 0.0, vel), np.where(still, 0.0, acc)

    def positions(self, rows: np.ndarray, t_s: np.ndarray) -> np.ndarray:
        """Position (M, 3) m of drone ``rows[k]`` at its own time ``t_s[k]`` (M,), as ``Trajectory.sample``."""
        rows = np.asarray(rows, dtype=np.intp)
        t = np.asarray(t_s, dtype=np.float64)
        count = self._count[rows]
        tk = self._t[rows]
        c = (tk <= t[:, None]).sum(axis=1)
        i = np.clip(c - 1, 0, np.maximum(count - 2, 0))
        single = count == 1
        j = np.where(single, i, i + 1)
        t0, t1 = self._t[rows, i], self._t[rows, j]
        h = np.where(single, 1.0, t1 - t0)[:, None]
        s = np.clip((t - t0) / h[:, 0], 0.0, 1.0)[:, None]
        p0, p1 = self._p[rows, i], self._p[rows, j]
        m0, m1 = self._v[rows, i] * h, self._v[rows, j] * h
        s2, s3 = s * s, s * s * s
        pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
        return np.where(single[:, None], p0, pos)

    def colours(self, t_s: float) -> np.ndarray:
        """Colour (N, 3) float64 in [0, 255] of every drone at time t_s."""
        rows, count = self._rows, self._lcount
        single = count == 1
        j = np.clip((self._lt <= t_s).sum(axis=1), 1, np.maximum(count - 1, 1))
        jm = np.where(single, 0, j - 1)
        j = np.where(single, 0, j)
        t0, t1 = self._lt[rows, jm], self._lt[rows, j]
        span = np.where(single, 1.0, t1 - t0)
        s = np.clip((t_s - t0) / span, 0.0, 1.0)[:, None]
        c0, c1 = self._lrgb[rows, jm], self._lrgb[rows, j]
        out = np.where(self._lfade[rows, j][:, None], (1 - s) * c0 + s * c1, c0)
        last = self._lrgb[rows, count - 1]
        out = np.where(((t_s >= self._lt[rows, count - 1]) | single)[:, None], last, out)
        return np.where((t_s < self._lt[:, 0])[:, None], self._lrgb[:, 0], out)
