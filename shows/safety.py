"""Safety check of a whole show against its envelope.

The show is sampled every ``dt_s``; nearest pairs are found with a k-d tree per sample and every
pair closer than ``min_distance + (max relative speed) * dt / 2`` is re-examined on a fine grid
around the sample, so a close approach between samples is not missed. Accelerations are bounded
exactly (within a cubic segment acceleration is linear, so its extremes are at the keyframes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .errors import SettingError
from .flags import bounded, validate
from .model import SafetyEnvelope, Show

#: Numerical slack on every limit (a limit met to within this is met).
TOLERANCE = 1e-6
#: Horizontal speed below min_nav_altitude_m that still counts as "no sideways motion".
SIDEWAYS_SPEED_TOLERANCE_M_S = 0.05
#: Largest spacing of the fine grid a candidate pair is re-examined on (seconds).
FINE_STEP_S = 0.0025
#: Most samples one check takes (duration / dt_s); beyond it dt_s is refused as too small for the show.
MAX_SAMPLES = 5_000_000


@dataclass(frozen=True)
class CheckConfig:
    """How densely the checker samples a show."""

    dt_s: float = bounded(0.05, ge=0.001, le=1.0, unit="s")
    """Sampling step of the whole-show check (every pair that could come too close between samples is
    re-examined on a grid of at most 2.5 ms, so no step within the range can hide a violation)."""
    chunk: int = bounded(400, ge=1, le=100_000)
    """Samples processed at once (bounds memory for big fleets)."""

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class Extreme:
    """The worst value of one quantity, where and when it happened."""

    value: float
    drone: int
    t_s: float


@dataclass(frozen=True)
class ClosestPair:
    """The closest approach of two drones over the whole show (pairs both below min nav altitude exempt)."""

    distance_m: float
    drone_a: int
    drone_b: int
    t_s: float


@dataclass(frozen=True)
class Violation:
    """One broken limit (the worst instance of its kind)."""

    kind: str
    value: float
    limit: float
    drones: tuple[int, ...]
    t_s: float

    def describe(self) -> str:
        """One line, e.g. ``min_distance: 2.41 m < 3.00 m (drones 3, 7 at t=41.20 s)``."""
        ids = ", ".join(str(i) for i in self.drones)
        return f"{self.kind}: {self.value:.3f} vs limit {self.limit:.3f} (drones {ids} at t={self.t_s:.2f} s)"


@dataclass(frozen=True, eq=False)
class SafetyReport:
    """Result of :func:`check_show`; ``series`` holds per-sample curves (each (T,)) for plotting."""

    envelope: SafetyEnvelope
    duration_s: float
    closest: ClosestPair
    max_altitude: Extreme
    max_speed_xy: Extreme
    max_speed_z: Extreme
    max_accel: Extreme
    max_sideways_low: Extreme
    violations: tuple[Violation, ...]
    series: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when no limit is broken."""
        return not self.violations

    def summary_lines(self) -> list[str]:
        """Human-readable report lines."""
        e, c = self.envelope, self.closest
        lines = [
            f"drones: {len(self.series.get('drone_ids', []))}   duration: {self.duration_s:.1f} s",
            f"closest pair: drones {c.drone_a} and {c.drone_b}, {c.distance_m:.3f} m at t={c.t_s:.2f} s"
            f"   (limit {e.min_distance_m:g} m)",
        ]
        for name, ex, lim, unit in (
            ("max altitude", self.max_altitude, e.max_altitude_m, "m"),
            ("max horizontal speed", self.max_speed_xy, e.max_speed_xy_m_s, "m/s"),
            ("max vertical speed", self.max_speed_z, e.max_speed_z_m_s, "m/s"),
            ("max acceleration", self.max_accel, e.max_accel_m_s2, "m/s²"),
            (f"max sideways speed below {e.min_nav_altitude_m:g} m", self.max_sideways_low,
             SIDEWAYS_SPEED_TOLERANCE_M_S, "m/s"),
        ):
            lines.append(f"{name}: {ex.value:.3f} {unit} (drone {ex.drone} at t={ex.t_s:.2f} s)   (limit {lim:g} {unit})")
        lines.append("OK: no violations" if self.ok else f"VIOLATIONS: {len(self.violations)}")
        lines += ["  " + v.describe() for v in self.violations]
        return lines


class _Worst:
    def __init__(self) -> None:
        self.value, self.drone, self.t = -np.inf, -1, 0.0

    def update(self, values: np.ndarray, t: np.ndarray) -> None:
        """values: (N, T)."""
        if values.size == 0:
            return
        i, k = np.unravel_index(int(np.argmax(values)), values.shape)
        if values[i, k] > self.value:
            self.value, self.drone, self.t = float(values[i, k]), int(i), float(t[k])

    def extreme(self) -> Extreme:
        return Extreme(max(self.value, 0.0), self.drone, self.t)


def _exempt(za: np.ndarray, zb: np.ndarray, env: SafetyEnvelope) -> np.ndarray:
    return (za < env.min_nav_altitude_m) & (zb < env.min_nav_altitude_m)


def _refine_pairs(show: Show, pairs: np.ndarray, t_k: np.ndarray, half_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Minimum distance of each pair (P, 2) on a fine grid (steps <= FINE_STEP_S) around its sample time t_k (P,)."""
    offsets = np.linspace(-half_s, half_s, max(21, int(np.ceil(2 * half_s / FINE_STEP_S)) + 1))
    times = t_k[:, None] + offsets[None, :]  # (P, 21)
    pos = np.empty((len(pairs), 2, len(offsets), 3))
    for col in (0, 1):
        for drone in np.unique(pairs[:, col]):
            rows = np.nonzero(pairs[:, col] == drone)[0]
            p, _, _ = show.drones[drone].trajectory.sample(times[rows].reshape(-1))
            pos[rows, col] = p.reshape(len(rows), len(offsets), 3)
    dist = np.linalg.norm(pos[:, 0] - pos[:, 1], axis=-1)  # (P, 21)
    exempt = _exempt(pos[:, 0, :, 2], pos[:, 1, :, 2], show.safety)
    dist = np.where(exempt, np.inf, dist)
    j = np.argmin(dist, axis=1)
    return dist[np.arange(len(pairs)), j], times[np.arange(len(pairs)), j]


def _max_segment_accel(show: Show) -> Extreme:
    """Exact maximum acceleration magnitude over all trajectories (at segment ends)."""
    worst = Extreme(0.0, -1, 0.0)
    for drone in show.drones:
        tr = drone.trajectory
        if len(tr.t_s) < 2:
            continue
        a0, a1 = tr.segment_end_accelerations()
        m0, m1 = np.linalg.norm(a0, axis=1), np.linalg.norm(a1, axis=1)
        k0, k1 = int(np.argmax(m0)), int(np.argmax(m1))
        if m0[k0] > worst.value:
            worst = Extreme(float(m0[k0]), drone.id, float(tr.t_s[k0]))
        if m1[k1] > worst.value:
            worst = Extreme(float(m1[k1]), drone.id, float(tr.t_s[k1 + 1]))
    return worst


def check_show(show: Show, config: CheckConfig | None = None) -> SafetyReport:
    """Sample the whole show and report the closest pair, altitude, speeds, acceleration and violations."""
    config = config or CheckConfig()
    validate(config)
    env = show.safety
    n = show.drone_count
    if show.duration_s / config.dt_s > MAX_SAMPLES:
        raise SettingError("dt_s", f"{config.dt_s:g} s is too fine for a {show.duration_s:g} s show "
                           f"(more than {MAX_SAMPLES} samples)")
    t_all = np.arange(0.0, show.duration_s + config.dt_s, config.dt_s)
    t_all[-1] = min(t_all[-1], show.duration_s)
    alt, vxy, vz, side = _Worst(), _Worst(), _Worst(), _Worst()
    best = ClosestPair(np.inf, -1, -1, 0.0)
    series = {k: np.full(len(t_all), np.nan) for k in ("nn_distance_m", "speed_xy_m_s", "speed_z_m_s", "accel_m_s2")}
    a_rel = 2.0 * max(env.max_accel_m_s2, _max_segment_accel(show).value)
    half = config.dt_s / 2
    for start in range(0, len(t_all), config.chunk):
        t = t_all[start : start + config.chunk]
        pos, vel, acc = show.sample_positions(t)
        sp_xy = np.linalg.norm(vel[..., :2], axis=-1)
        sp_z = np.abs(vel[..., 2])
        alt.update(pos[..., 2], t)
        vxy.update(sp_xy, t)
        vz.update(sp_z, t)
        side.update(np.where(pos[..., 2] < env.min_nav_altitude_m - TOLERANCE, sp_xy, 0.0), t)
        sl = slice(start, start + len(t))
        series["speed_xy_m_s"][sl] = sp_xy.max(axis=0)
        series["speed_z_m_s"][sl] = sp_z.max(axis=0)
        series["accel_m_s2"][sl] = np.linalg.norm(acc, axis=-1).max(axis=0)
        if n < 2:
            continue
        radius = env.min_distance_m + 2 * float(np.max(np.linalg.norm(vel, axis=-1))) * half + a_rel * half**2
        cand_pairs, cand_t = [], []
        for k in range(len(t)):
            p = pos[:, k, :]
            tree = cKDTree(p)
            d, idx = tree.query(p, k=2)
            # a drone's nearest other drone: with two at one spot the tree may list the other first
            other = np.where(idx[:, 0] == np.arange(n), idx[:, 1], idx[:, 0])
            d1 = np.where(_exempt(p[:, 2], p[other, 2], env), np.inf, d[:, 1])
            series["nn_distance_m"][start + k] = float(d[:, 1].min())
            a = int(np.argmin(d1))
            if d1[a] < best.distance_m:
                lo_id, hi_id = sorted((a, int(other[a])))
                best = ClosestPair(float(d1[a]), lo_id, hi_id, float(t[k]))
            pr = tree.query_pairs(radius, output_type="ndarray")
            if not len(pr):
                continue
            pa, pb = p[pr[:, 0]], p[pr[:, 1]]
            dist = np.linalg.norm(pa - pb, axis=1)
            v_rel = np.linalg.norm(vel[pr[:, 0], k] - vel[pr[:, 1], k], axis=1)
            # distance can drop at most this much within half a step of the sample
            reach = v_rel * half + a_rel * half**2 / 2
            # exempt only if both stay below min nav altitude for the whole half step around the sample
            rise = np.abs(vel[:, k, 2]) * half + a_rel * half**2 / 4
            z_top = p[:, 2] + rise
            keep = (dist - reach < env.min_distance_m - TOLERANCE) & ~_exempt(z_top[pr[:, 0]], z_top[pr[:, 1]], env)
            if np.any(keep):
                cand_pairs.append(pr[keep])
                cand_t.append(np.full(int(keep.sum()), t[k]))
        if cand_pairs:
            pairs = np.concatenate(cand_pairs)
            tk = np.concatenate(cand_t)
            for lo in range(0, len(pairs), 20000):
                dmin, tmin = _refine_pairs(show, pairs[lo : lo + 20000], tk[lo : lo + 20000], half)
                j = int(np.argmin(dmin))
                if dmin[j] < best.distance_m:
                    lo_id, hi_id = sorted((int(pairs[lo + j, 0]), int(pairs[lo + j, 1])))
                    best = ClosestPair(float(dmin[j]), lo_id, hi_id, float(tmin[j]))
    report_parts = dict(
        max_altitude=alt.extreme(), max_speed_xy=vxy.extreme(), max_speed_z=vz.extreme(),
        max_accel=_max_segment_accel(show), max_sideways_low=side.extreme(),
    )
    violations = []
    if n >= 2 and best.distance_m < env.min_distance_m - TOLERANCE:
        violations.append(Violation("min_distance", best.distance_m, env.min_distance_m,
                                    (best.drone_a, best.drone_b), best.t_s))
    for kind, ex, limit in (
        ("max_altitude", report_parts["max_altitude"], env.max_altitude_m),
        ("max_speed_xy", report_parts["max_speed_xy"], env.max_speed_xy_m_s),
        ("max_speed_z", report_parts["max_speed_z"], env.max_speed_z_m_s),
        ("max_accel", report_parts["max_accel"], env.max_accel_m_s2),
        ("sideways_below_min_nav_altitude", report_parts["max_sideways_low"], SIDEWAYS_SPEED_TOLERANCE_M_S),
    ):
        if ex.value > limit * (1 + TOLERANCE) + TOLERANCE:
            violations.append(Violation(kind, ex.value, limit, (ex.drone,), ex.t_s))
    series["t_s"] = t_all
    series["drone_ids"] = np.arange(n)
    if best.drone_a < 0:
        best = ClosestPair(float("inf"), -1, -1, 0.0)
    return SafetyReport(
        envelope=env, duration_s=show.duration_s, closest=best, violations=tuple(violations),
        series=series, **report_parts,
    )
