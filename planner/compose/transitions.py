"""Collision-free transitions between two assigned point sets: straight, staggered or ORCA 3D.

- straight: one synchronized straight move (CAPT: collision-free when starts and goals are each
  separated by more than 2*sqrt(2)*R; checked exactly in closed form either way);
- stagger: drones move in successive groups; a drone whose straight path conflicts waits for a later
  group; every phase is checked exactly (moving pairs in closed form, moving vs parked by point-to-
  segment distance);
- orca: reciprocal velocity obstacles in 3D (``rvo23d``) with a padded radius, integrated with the
  envelope's speed and acceleration limits (trapezoidal integration, so the Hermite keyframes it
  leaves have exactly the clamped accelerations), then checked on its keyframes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .config import ComposeConfig
from .errors import ComposeError
from .motion import (
    Track,
    add_move,
    move_knots,
    point_segment_conflicts,
    segment_min_distance,
    synchronized_conflicts,
)

#: Plans keep this much more than the minimum distance (the checker then has slack).
PLAN_CUSHION = 1.01
MAX_STAGGER_GROUPS = 12


@dataclass(frozen=True, eq=False)
class TransitionPlan:
    """How drones get from starts to goals: phases of synchronized moves, or ORCA keyframes."""

    method: str
    duration_s: float
    groups: tuple[np.ndarray, ...] = ()
    """Drone indices moving in each phase (straight: one phase)."""
    knots: tuple[list, ...] = ()
    """Profile knots of each phase."""
    orca_t_s: np.ndarray | None = None
    orca_pos_m: np.ndarray | None = None
    orca_vel_m_s: np.ndarray | None = None
    straight_conflicts: int = 0
    """Conflicting pairs had the drones flown one synchronized straight move."""


def _phase_conflicts(starts: np.ndarray, goals: np.ndarray, group: np.ndarray, g: int,
                     min_d: float) -> list[tuple[int, int, str]]:
    moving = np.nonzero(group == g)[0]
    if len(moving) == 0:
        return []
    out = [(int(moving[i]), int(moving[j]), "moving")
           for i, j in synchronized_conflicts(starts[moving], goals[moving], min_d)]
    parked = np.nonzero(group != g)[0]
    parked_pos = np.where((group[parked] < g)[:, None], goals[parked], starts[parked])
    for i, j in point_segment_conflicts(starts[moving], goals[moving], parked_pos, min_d):
        kind = "parked_goal" if group[parked[j]] < g else "parked_start"
        out.append((int(moving[i]), int(parked[j]), kind))
    return out


def plan_stagger(starts: np.ndarray, goals: np.ndarray, cfg: ComposeConfig) -> np.ndarray | None:
    """Group (N,) of every drone such that each phase is conflict-free, or None if none was found."""
    min_d = cfg.safety.min_distance_m * PLAN_CUSHION
    group = np.zeros(len(starts), dtype=int)
    for _ in range(4 * len(starts) + 10):
        conflicts = []
        for g in range(int(group.max()) + 1):
            conflicts = _phase_conflicts(starts, goals, group, g, min_d)
            if conflicts:
                break
        if not conflicts:
            return group
        i, j, kind = conflicts[0]
        if kind == "moving":
            # the drone with the shorter path waits (the long one keeps the show short)
            li, lj = (np.linalg.norm(goals[k] - starts[k]) for k in (i, j))
            group[j if lj <= li else i] += 1
        elif kind == "parked_start":  # i's path crosses where j waits: i goes after j has left
            group[i] = group[j] + 1
        else:  # i's path crosses where j has parked: j arrives after i has passed
            group[j] = group[i] + 1
        if group.max() >= MAX_STAGGER_GROUPS:
            return None
    return None


def _orca(starts: np.ndarray, goals: np.ndarray, cfg: ComposeConfig) -> tuple[np.ndarray, ...]:
    import rvo23d

    env, dt = cfg.safety, cfg.orca_dt_s
    v_xy, v_z = env.max_speed_xy_m_s * cfg.speed_margin, env.max_speed_z_m_s * cfg.speed_margin
    a_max = env.max_accel_m_s2 * cfg.speed_margin
    radius = env.min_distance_m / 2 * (1 + cfg.orca_padding)
    sim = rvo23d.PyRVOSimulator(dt, 6 * radius + 2 * v_xy, 16, 4.0, radius, float(np.hypot(v_xy, v_z)))
    n = len(starts)
    for p in starts:
        sim.addAgent(tuple(float(x) for x in p))
    pos, vel = starts.copy(), np.zeros_like(starts)
    ts, ps, vs = [0.0], [pos.copy()], [vel.copy()]
    dist0 = float(np.max(np.linalg.norm(goals - starts, axis=1)))
    max_steps = int((dist0 / min(v_xy, v_z) * 4 + 120) / dt)
    for step in range(1, max_steps + 1):
        d = goals - pos
        dn = np.linalg.norm(d, axis=1)
        if np.all(dn < 0.02) and np.all(np.linalg.norm(vel, axis=1) < 0.05):
            break
        speed = np.minimum(np.sqrt(2 * a_max * 0.7 * dn), dn / dt)
        pref = d / np.maximum(dn, 1e-9)[:, None] * speed[:, None]
        # the padding fades out over the last metres, so goals only min distance apart stay reachable
        r_i = env.min_distance_m / 2 * (1 + cfg.orca_padding * np.clip(dn / 5.0, 0.0, 1.0))
        for i in range(n):
            sim.setAgentPrefVelocity(i, tuple(float(x) for x in pref[i]))
            sim.setAgentRadius(i, float(r_i[i]))
        sim.doStep()
        new_v = np.array([sim.getAgentVelocity(i) for i in range(n)])
        dv = new_v - vel
        dvn = np.linalg.norm(dv, axis=1)
        new_v = vel + dv * np.minimum(1.0, a_max * dt / np.maximum(dvn, 1e-12))[:, None]
        hxy = np.linalg.norm(new_v[:, :2], axis=1)
        new_v[:, :2] *= np.minimum(1.0, v_xy / np.maximum(hxy, 1e-12))[:, None]
        new_v[:, 2] = np.clip(new_v[:, 2], -v_z, v_z)
        pos = pos + (vel + new_v) / 2 * dt  # trapezoidal: Hermite keyframes then hold dv/dt exactly
        vel = new_v
        for i in range(n):
            sim.setAgentPosition(i, tuple(float(x) for x in pos[i]))
            sim.setAgentVelocity(i, tuple(float(x) for x in vel[i]))
        ts.append(step * dt)
        ps.append(pos.copy())
        vs.append(vel.copy())
    else:
        raise ComposeError(f"ORCA did not reach the goals within {max_steps * dt:.0f} s")
    # settle onto the exact goals at rest over a slow final segment
    settle = max(1.0, float(np.max(np.linalg.norm(vel, axis=1))) * 4 / a_max)
    ts.append(ts[-1] + settle)
    ps.append(goals.copy())
    vs.append(np.zeros_like(goals))
    return np.array(ts), np.stack(ps, axis=1), np.stack(vs, axis=1)


def orca_min_distance(pos_m: np.ndarray) -> float:
    """Closest approach (m) over ORCA keyframes pos_m (N, K, 3), including segment midpoints."""
    mids = (pos_m[:, 1:] + pos_m[:, :-1]) / 2
    best = np.inf
    for frames in (pos_m, mids):
        for k in range(frames.shape[1]):
            d, _ = cKDTree(frames[:, k]).query(frames[:, k], k=2)
            best = min(best, float(d[:, 1].min()))
    return best


def plan_transition(starts: np.ndarray, goals: np.ndarray, cfg: ComposeConfig) -> TransitionPlan:
    """Plan a collision-free transition of drone i from starts[i] to goals[i] (N, 3) with cfg.transition."""
    env, method = cfg.safety, cfg.transition
    min_d = env.min_distance_m * PLAN_CUSHION
    n_conf = len(synchronized_conflicts(starts, goals, min_d)) if len(starts) > 1 else 0
    everyone = np.arange(len(starts))
    if method in ("auto", "straight") and n_conf == 0:
        knots = move_knots(starts, goals, env, cfg.speed_margin)
        return TransitionPlan("straight", knots[-1][0], (everyone,), (knots,), straight_conflicts=0)
    if method == "straight":
        raise ComposeError(f"straight transition has {n_conf} conflicting pairs; use --transition auto")
    if method in ("auto", "stagger"):
        group = plan_stagger(starts, goals, cfg)
        if group is not None:
            groups, knots, total = [], [], 0.0
            for g in range(int(group.max()) + 1):
                members = np.nonzero(group == g)[0]
                if len(members) == 0:
                    continue
                k = move_knots(starts[members], goals[members], env, cfg.speed_margin)
                groups.append(members)
                knots.append(k)
                total += k[-1][0]
            return TransitionPlan("stagger", total, tuple(groups), tuple(knots), straight_conflicts=n_conf)
        if method == "stagger":
            raise ComposeError("no staggered schedule found; use --transition auto or orca")
    t, pos, vel = _orca(starts, goals, cfg)
    closest = orca_min_distance(pos)
    if closest < env.min_distance_m:
        raise ComposeError(f"ORCA transition comes {closest:.2f} m close (< {env.min_distance_m:g} m)")
    return TransitionPlan("orca", float(t[-1]), orca_t_s=t, orca_pos_m=pos, orca_vel_m_s=vel,
                          straight_conflicts=n_conf)


def apply_transition(tracks: list[Track], plan: TransitionPlan, t0_s: float,
                     starts: np.ndarray, goals: np.ndarray) -> float:
    """Write a planned transition into the drones' tracks from t0_s; returns its end time."""
    if plan.method == "orca":
        for i, tr in enumerate(tracks):
            for k, t in enumerate(plan.orca_t_s):
                tr.add(t0_s + float(t), plan.orca_pos_m[i, k], plan.orca_vel_m_s[i, k])
        return t0_s + plan.duration_s
    t = t0_s
    for members, knots in zip(plan.groups, plan.knots, strict=True):
        for i in members:
            tracks[i].add(t, starts[i], np.zeros(3))  # wait at the start until this phase
        t = add_move(tracks, members, t, starts[members], goals[members], knots)
    for tr in tracks:
        tr.add(t, tr.last_pos, np.zeros(3))
    return t


__all__ = ["TransitionPlan", "plan_transition", "apply_transition", "plan_stagger", "segment_min_distance"]
