"""What the ground station needs from a show: vectorised sampling of every drone at one time, and
each drone's takeoff, hand-over and landing times (Skybrush's rule: landing starts when the
trajectory crosses the takeoff altitude downwards for the last time)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shows.model import Show


def _pad(rows: list[np.ndarray], fill: float) -> np.ndarray:
    k = max(len(r) for r in rows)
    out = np.full((len(rows), k) + rows[0].shape[1:], fill, dtype=np.float64)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


class ShowSampler:
    """Samples all N drones at one show time in a few vectorised numpy operations."""

    def __init__(self, show: Show) -> None:
        self.n = show.drone_count
        self.t = _pad([d.trajectory.t_s for d in show.drones], np.inf)  # (N, K)
        self.k = np.array([len(d.trajectory.t_s) for d in show.drones])
        self.p = _pad([d.trajectory.pos_m for d in show.drones], 0.0)  # (N, K, 3)
        self.v = _pad([d.trajectory.vel_m_s for d in show.drones], 0.0)
        self.lt = _pad([d.lights.t_s for d in show.drones], np.inf)
        self.lk = np.array([len(d.lights.t_s) for d in show.drones])
        self.rgb = _pad([d.lights.rgb.astype(np.float64) for d in show.drones], 0.0)
        self.fade = _pad([d.lights.fade.astype(np.float64) for d in show.drones], 0.0) > 0.5
        self.rows = np.arange(self.n)

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Planned position (N, 3) m and velocity (N, 3) m/s, show ENU, at ``t_s``."""
        rows, k = self.rows, self.k
        i = np.clip((self.t <= t_s).sum(axis=1) - 1, 0, np.maximum(k - 2, 0))
        j = np.minimum(i + 1, k - 1)
        t0, t1 = self.t[rows, i], self.t[rows, j]
        h = np.where(j > i, t1 - t0, 1.0)
        s = np.clip((t_s - t0) / h, 0.0, 1.0)[:, None]
        p0, p1 = self.p[rows, i], self.p[rows, j]
        m0, m1 = self.v[rows, i] * h[:, None], self.v[rows, j] * h[:, None]
        s2, s3 = s * s, s * s * s
        pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
        vel = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1
               + (3 * s2 - 2 * s) * m1) / h[:, None]
        single = (j == i)[:, None]
        pos = np.where(single, self.p[rows, 0], pos)
        outside = ((t_s < self.t[:, 0]) | (t_s > self.t[rows, k - 1]) | (j == i))[:, None]
        return pos, np.where(outside, 0.0, vel)

    def colours(self, t_s: float) -> np.ndarray:
        """Planned colour (N, 3) float in [0, 255] at ``t_s``."""
        rows, k = self.rows, self.lk
        j = np.clip((self.lt <= t_s).sum(axis=1), 1, np.maximum(k - 1, 1))
        jm = np.minimum(j - 1, k - 1)
        jj = np.minimum(j, k - 1)
        t0, t1 = self.lt[rows, jm], self.lt[rows, jj]
        dt = np.where(jj > jm, t1 - t0, 1.0)
        s = np.clip((t_s - t0) / dt, 0.0, 1.0)[:, None]
        c0, c1 = self.rgb[rows, jm], self.rgb[rows, jj]
        out = np.where(self.fade[rows, jj][:, None], (1 - s) * c0 + s * c1, c0)
        out = np.where((t_s >= self.lt[rows, k - 1])[:, None], self.rgb[rows, k - 1], out)
        return np.where((t_s < self.lt[:, 0])[:, None], self.rgb[:, 0], out)


@dataclass(frozen=True, eq=False)
class Timeline:
    """Per-drone event times in show seconds (N,) each; NaN where a drone never does it."""

    liftoff_s: np.ndarray
    """First time the plan leaves the ground (z > 0.2 m): the takeoff command goes out then."""
    handover_s: np.ndarray
    """First time the plan reaches the takeoff altitude: setpoint streaming may begin."""
    land_s: np.ndarray
    """Last time the plan crosses the landing altitude downwards: LAND is commanded then."""
    slot_enu_m: np.ndarray
    """(N, 3) the landing spot (last planned position)."""
    end_s: float
    """End of the show."""


def timeline(show: Show, takeoff_alt_m: float, landing_alt_m: float, step_s: float = 0.05) -> Timeline:
    """Event times of every drone, found on a ``step_s`` grid and refined by linear interpolation."""
    end = show.duration_s
    t = np.arange(0.0, end + step_s, step_s)
    pos, _, _ = show.sample_positions(t)  # (N, T, 3)
    z = pos[:, :, 2]
    n = show.drone_count
    lift, hand, land = (np.full(n, np.nan) for _ in range(3))

    def cross(zi: np.ndarray, level: float, first: bool, up: bool) -> float:
        above = zi >= level if up else zi < level
        idx = np.flatnonzero(above[1:] & ~above[:-1]) + 1
        if zi[0] >= level and up:
            idx = np.concatenate([[0], idx])
        if len(idx) == 0:
            return float("nan")
        k = int(idx[0] if first else idx[-1])
        if k == 0:
            return float(t[0])
        z0, z1 = zi[k - 1], zi[k]
        f = (level - z0) / (z1 - z0) if z1 != z0 else 1.0
        return float(t[k - 1] + f * (t[k] - t[k - 1]))

    for i in range(n):
        lift[i] = cross(z[i], 0.2, True, True)
        hand[i] = cross(z[i], takeoff_alt_m, True, True)
        land[i] = cross(z[i], landing_alt_m, False, False)
    slots = np.array([d.trajectory.pos_m[-1] for d in show.drones])
    return Timeline(lift, hand, land, slots, float(end))
