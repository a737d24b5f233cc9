"""Motion primitives: time-optimal trapezoid profiles, synchronized straight moves, exact conflict
checks of straight moves, and per-drone keyframe tracks.

A synchronized move takes every drone i from a_i to b_i along p_i(t) = a_i + s(t) (b_i - a_i) with
one shared profile s: [0, T] -> [0, 1] (constant acceleration, cruise, constant deceleration).
Such a profile is exactly a cubic Hermite spline with knots at the phase changes, so the keyframes
carry it without approximation. Between two drones of one synchronized move the relative position
is linear in s, so the closest approach has a closed form.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shows.model import SafetyEnvelope


@dataclass
class Track:
    """Growing keyframe list of one drone (times strictly increasing)."""

    t_s: list[float] = field(default_factory=list)
    pos_m: list[np.ndarray] = field(default_factory=list)
    vel_m_s: list[np.ndarray] = field(default_factory=list)

    def add(self, t_s: float, pos_m: np.ndarray, vel_m_s: np.ndarray) -> None:
        """Append a keyframe; a keyframe at the time of the last one replaces nothing and is dropped."""
        if self.t_s and t_s <= self.t_s[-1] + 1e-9:
            return
        self.t_s.append(float(t_s))
        self.pos_m.append(np.asarray(pos_m, dtype=np.float64).copy())
        self.vel_m_s.append(np.asarray(vel_m_s, dtype=np.float64).copy())

    @property
    def end_s(self) -> float:
        """Time of the last keyframe."""
        return self.t_s[-1]

    @property
    def last_pos(self) -> np.ndarray:
        """Position at the last keyframe."""
        return self.pos_m[-1]


def trapezoid_knots(distance: float, v_max: float, a_max: float) -> list[tuple[float, float, float]]:
    """Knots (t, s, ds/dt) of the fastest rest-to-rest move of ``distance`` (normalised to s in [0, 1])
    with speed <= v_max and |acceleration| <= a_max."""
    if distance <= 0:
        return [(0.0, 0.0, 0.0)]
    sv, sa = v_max / distance, a_max / distance  # limits in s units
    if sv * sv / sa >= 1.0:  # triangular: never reaches cruise speed
        t_half = (1.0 / sa) ** 0.5
        return [(0.0, 0.0, 0.0), (t_half, 0.5, sa * t_half), (2 * t_half, 1.0, 0.0)]
    ta = sv / sa
    s_a = 0.5 * sa * ta * ta
    t_total = ta + (1.0 - 2 * s_a) / sv + ta
    return [(0.0, 0.0, 0.0), (ta, s_a, sv), (t_total - ta, 1.0 - s_a, sv), (t_total, 1.0, 0.0)]


def move_knots(starts: np.ndarray, goals: np.ndarray, env: SafetyEnvelope, margin: float,
               v_xy: float | None = None, v_z: float | None = None) -> list[tuple[float, float, float]]:
    """Shared profile knots of a synchronized move of starts (N, 3) to goals (N, 3) within the envelope."""
    d = goals - starts
    dxy = float(np.max(np.linalg.norm(d[:, :2], axis=1), initial=0.0))
    dz = float(np.max(np.abs(d[:, 2]), initial=0.0))
    dn = float(np.max(np.linalg.norm(d, axis=1), initial=0.0))
    if dn <= 1e-12:
        return [(0.0, 0.0, 0.0)]
    v_xy = (v_xy if v_xy is not None else env.max_speed_xy_m_s) * margin
    v_z = (v_z if v_z is not None else env.max_speed_z_m_s) * margin
    # s' limit from each axis group, expressed as a speed along the longest path
    s_dot = min(v_xy / dxy if dxy > 1e-12 else np.inf, v_z / dz if dz > 1e-12 else np.inf)
    return trapezoid_knots(dn, s_dot * dn, env.max_accel_m_s2 * margin)


def add_move(tracks: list[Track], drones: np.ndarray, t0_s: float, starts: np.ndarray, goals: np.ndarray,
             knots: list[tuple[float, float, float]]) -> float:
    """Append a synchronized move of the given drones starting at t0_s; returns its end time."""
    d = goals - starts
    for row, i in enumerate(drones):
        for t, s, sd in knots:
            tracks[i].add(t0_s + t, starts[row] + s * d[row], sd * d[row])
    return t0_s + knots[-1][0]


def hold_all(tracks: list[Track], t_s: float) -> None:
    """Every drone holds its last position until t_s."""
    for tr in tracks:
        tr.add(t_s, tr.last_pos, np.zeros(3))


def segment_min_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """min over u in [0, 1] of |a + u (b - a)| for rows of a, b (P, 3): closest approach of two drones
    whose relative position goes linearly from a to b."""
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    u = np.clip(-np.einsum("ij,ij->i", a, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(a + u[:, None] * d, axis=1)


def synchronized_conflicts(starts: np.ndarray, goals: np.ndarray, min_distance_m: float,
                           chunk: int = 256) -> np.ndarray:
    """Pairs (P, 2) of drones closer than min_distance_m at some time of a synchronized straight move."""
    n = len(starts)
    out = []
    for lo in range(0, n, chunk):
        rows = np.arange(lo, min(n, lo + chunk))
        a = starts[rows, None, :] - starts[None, :, :]
        b = goals[rows, None, :] - goals[None, :, :]
        dist = segment_min_distance(a.reshape(-1, 3), b.reshape(-1, 3)).reshape(len(rows), n)
        i, j = np.nonzero(dist < min_distance_m)
        keep = rows[i] < j
        if np.any(keep):
            out.append(np.stack([rows[i][keep], j[keep]], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2), dtype=int)


def point_segment_conflicts(starts: np.ndarray, goals: np.ndarray, points: np.ndarray,
                            min_distance_m: float) -> np.ndarray:
    """Pairs (P, 2) (moving row, point row) where segment start->goal passes within min_distance_m of a point."""
    if len(starts) == 0 or len(points) == 0:
        return np.zeros((0, 2), dtype=int)
    a = starts[:, None, :] - points[None, :, :]
    b = goals[:, None, :] - points[None, :, :]
    dist = segment_min_distance(a.reshape(-1, 3), b.reshape(-1, 3)).reshape(len(starts), len(points))
    i, j = np.nonzero(dist < min_distance_m)
    return np.stack([i, j], axis=1)
