"""Collision-free transitions between two assigned point sets: straight, staggered or ORCA 3D.

- straight: one synchronized straight move (CAPT: collision-free when starts and goals are each
  separated by more than 2*sqrt(2)*R; checked exactly in closed form either way);
- stagger: drones move in successive groups; a drone whose straight path conflicts waits for a later
  group; every phase is checked exactly (moving pairs in closed form, moving vs parked by point-to-
  segment distance);
- detour: when staggering in place cannot order the drones, stagger to the goals shifted back in
  depth (steep paths, clear of the starts), then translate everyone forward together;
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
MAX_STAGGER_GROUPS = 64
#: Preferred-velocity jitter of successive ORCA attempts.
ORCA_JITTERS_M_S = (0.05, 0.3, 0.8)


@dataclass(frozen=True, eq=False)
class TransitionPlan:
    """How drones get from starts to goals: phases of synchronized moves, or ORCA keyframes."""

    method: str
    duration_s: float
    groups: tuple[np.ndarray, ...] = ()
    """Drone indices moving in each phase (straight: one phase)."""
    knots: tuple[list, ...] = ()
    """Profile knots of each phase."""
    legs: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
    """(from, to) positions (len(members), 3) of each phase's movers."""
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


def _drone_conflicts(i: int, starts: np.ndarray, goals: np.ndarray, group: np.ndarray,
                     min_d: float) -> list[tuple[int, int, str]]:
    """Conflicts of drone i with everyone, over every phase, as (mover, other, kind) like _phase_conflicts."""
    out: list[tuple[int, int, str]] = []
    gi = group[i]
    others = np.arange(len(starts)) != i
    # i moving in its phase: against the other movers (closed form) and the parked drones
    same = np.nonzero(others & (group == gi))[0]
    if len(same):
        a = starts[i] - starts[same]
        b = goals[i] - goals[same]
        for j in same[segment_min_distance(a, b) < min_d]:
            out.append((i, int(j), "moving"))
    parked = np.nonzero(others & (group != gi))[0]
    if len(parked):
        where = np.where((group[parked] < gi)[:, None], goals[parked], starts[parked])
        d = segment_min_distance(starts[i] - where, goals[i] - where)
        for j in parked[d < min_d]:
            out.append((i, int(j), "parked_goal" if group[j] < gi else "parked_start"))
    # i parked while others move: at its start before its phase, at its goal after
    movers = np.nonzero(others & (group != gi))[0]
    if len(movers):
        spot = np.where((group[movers] < gi)[:, None], starts[i], goals[i])
        d = segment_min_distance(starts[movers] - spot, goals[movers] - spot)
        for j in movers[d < min_d]:
            out.append((int(j), i, "parked_start" if group[j] < gi else "parked_goal"))
    return out


def plan_stagger(starts: np.ndarray, goals: np.ndarray, cfg: ComposeConfig) -> np.ndarray | None:
    """Group (N,) of every drone such that each phase is conflict-free, or None if none was found.

    Conflicts are resolved one at a time by delaying a drone to a later phase (a mover that meets
    another mover, or a mover crossing where someone waits, goes later; someone parked on a mover's
    path arrives later); then every delayed drone is pulled back to the earliest phase where it has no
    conflict, and empty phases are dropped.
    """
    min_d = cfg.safety.min_distance_m * PLAN_CUSHION
    n = len(starts)
    group = np.zeros(n, dtype=int)
    queue = [c for g in (0,) for c in _phase_conflicts(starts, goals, group, g, min_d)]
    budget = 20 * n + 100
    while queue:
        budget -= 1
        if budget < 0:
            return None
        i, j, kind = queue.pop()
        live = {(a, b) for a, b, _ in _drone_conflicts(i, starts, goals, group, min_d)}
        if (i, j) not in live and (j, i) not in live:
            continue  # already resolved
        if kind == "moving":  # the drone with the shorter path waits (the long one keeps the show short)
            li, lj = (np.linalg.norm(goals[k] - starts[k]) for k in (i, j))
            late = j if lj <= li else i
            group[late] += 1
        elif kind == "parked_start":  # i's path crosses where j waits: i goes after j has left
            late = i
            group[i] = group[j] + 1
        else:  # i's path crosses where j has parked: j arrives after i has passed
            late = j
            group[j] = group[i] + 1
        if group.max() >= MAX_STAGGER_GROUPS:
            return None
        queue.extend(_drone_conflicts(late, starts, goals, group, min_d))
    # compaction: pull each delayed drone back to the earliest phase that is conflict-free for it
    for i in np.argsort(-group, kind="stable"):
        if group[i] == 0:
            continue
        current = group[i]
        for g in range(current):
            group[i] = g
            if not _drone_conflicts(int(i), starts, goals, group, min_d):
                break
        else:
            group[i] = current
    used = np.unique(group)
    group = np.searchsorted(used, group)
    for g in range(int(group.max()) + 1):  # final exact verification of every phase
        if _phase_conflicts(starts, goals, group, g, min_d):
            return None
    return group


def _orca(starts: np.ndarray, goals: np.ndarray, cfg: ComposeConfig, jitter_m_s: float = 0.05,
          seed: int = 0) -> tuple[np.ndarray, ...]:
    import rvo23d

    env, dt = cfg.safety, cfg.orca_dt_s
    v_xy, v_z = env.max_speed_xy_m_s * cfg.speed_margin, env.max_speed_z_m_s * cfg.speed_margin
    a_max = env.max_accel_m_s2 * cfg.speed_margin
    radius = r_far = env.min_distance_m / 2 * (1 + cfg.orca_padding)
    # near its goal an agent keeps as much padding as the goal spacing allows
    goal_gap = float(cKDTree(goals).query(goals, k=2)[0][:, 1].min()) if len(goals) > 1 else np.inf
    r_near = max(env.min_distance_m / 2, min(r_far, 0.499 * goal_gap))
    sim = rvo23d.PyRVOSimulator(dt, 6 * radius + 2 * v_xy, 16, 4.0, radius, float(np.hypot(v_xy, v_z)))
    n = len(starts)
    for p in starts:
        sim.addAgent(tuple(float(x) for x in p))
    pos, vel = starts.copy(), np.zeros_like(starts)
    ts, ps, vs = [0.0], [pos.copy()], [vel.copy()]
    rng = np.random.default_rng(seed)  # small deterministic jitter breaks symmetric ORCA deadlocks
    dist0 = float(np.max(np.linalg.norm(goals - starts, axis=1)))
    max_steps = int((dist0 / min(v_xy, v_z) * 4 + 120) / dt)
    for step in range(1, max_steps + 1):
        d = goals - pos
        dn = np.linalg.norm(d, axis=1)
        if np.all(dn < 0.02) and np.all(np.linalg.norm(vel, axis=1) < 0.05):
            break
        speed = np.minimum(np.sqrt(2 * a_max * 0.7 * dn), dn / dt)
        pref = d / np.maximum(dn, 1e-9)[:, None] * speed[:, None]
        pref += rng.normal(0.0, jitter_m_s, pref.shape) * (dn > 0.5)[:, None]
        # the padding fades out over the last metres, so goals only min distance apart stay reachable
        r_i = r_near + (r_far - r_near) * np.clip(dn / 5.0, 0.0, 1.0)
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
        stuck = int(np.sum(np.linalg.norm(goals - pos, axis=1) >= 0.02))
        raise ComposeError(f"ORCA did not bring {stuck} of {n} drones to their goals within {max_steps * dt:.0f} s")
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


def _phased(starts: np.ndarray, goals: np.ndarray, group: np.ndarray, cfg: ComposeConfig):
    groups, knots, legs = [], [], []
    for g in range(int(group.max()) + 1):
        members = np.nonzero(group == g)[0]
        if len(members) == 0:
            continue
        groups.append(members)
        knots.append(move_knots(starts[members], goals[members], cfg.safety, cfg.speed_margin))
        legs.append((starts[members], goals[members]))
    return groups, knots, legs


def _detour(starts: np.ndarray, goals: np.ndarray, cfg: ComposeConfig, n_conf: int) -> TransitionPlan | None:
    """Stagger to the goals shifted in depth (away from the audience, clear of the starts), then
    translate everyone forward together (a pure translation keeps every distance)."""
    clear = float(starts[:, 1].max() - goals[:, 1].min()) + 2 * cfg.formation_spacing_m()
    # steep paths (depth >= 2 x the in-plane move) rarely pass next to a waiting or parked drone
    in_plane = float(np.linalg.norm((goals - starts)[:, [0, 2]], axis=1).max(initial=0.0))
    offset = np.array([0.0, max(clear, 2.0 * in_plane), 0.0])
    parked = goals + offset
    group = plan_stagger(starts, parked, cfg)
    if group is None:
        return None
    groups, knots, legs = _phased(starts, parked, group, cfg)
    everyone = np.arange(len(starts))
    groups.append(everyone)
    knots.append(move_knots(parked, goals, cfg.safety, cfg.speed_margin))
    legs.append((parked, goals))
    total = sum(k[-1][0] for k in knots)
    return TransitionPlan("detour", total, tuple(groups), tuple(knots), tuple(legs), straight_conflicts=n_conf)


def plan_transition(starts: np.ndarray, goals: np.ndarray, cfg: ComposeConfig) -> TransitionPlan:
    """Plan a collision-free transition of drone i from starts[i] to goals[i] (N, 3) with cfg.transition
    (auto: straight, else stagger, else a staggered detour behind the formation, else ORCA)."""
    env, method = cfg.safety, cfg.transition
    min_d = env.min_distance_m * PLAN_CUSHION
    n_conf = len(synchronized_conflicts(starts, goals, min_d)) if len(starts) > 1 else 0
    everyone = np.arange(len(starts))
    if method in ("auto", "straight") and n_conf == 0:
        knots = move_knots(starts, goals, env, cfg.speed_margin)
        return TransitionPlan("straight", knots[-1][0], (everyone,), (knots,), ((starts, goals),), straight_conflicts=0)
    if method == "straight":
        raise ComposeError(f"straight transition has {n_conf} conflicting pairs; use --transition auto")
    if method in ("auto", "stagger"):
        group = plan_stagger(starts, goals, cfg)
        if group is not None:
            groups, knots, legs = _phased(starts, goals, group, cfg)
            total = sum(k[-1][0] for k in knots)
            return TransitionPlan("stagger", total, tuple(groups), tuple(knots), tuple(legs), straight_conflicts=n_conf)
        plan = _detour(starts, goals, cfg, n_conf)
        if plan is not None:
            return plan
        if method == "stagger":
            raise ComposeError("no staggered schedule found; use --transition auto or orca")
    failure = ""
    for attempt, jitter in enumerate(ORCA_JITTERS_M_S):  # a deadlock or a close call: retry with more jitter
        try:
            t, pos, vel = _orca(starts, goals, cfg, jitter, seed=attempt)
        except ComposeError as exc:
            failure = str(exc)
            continue
        closest = orca_min_distance(pos)
        if closest >= env.min_distance_m:
            break
        failure = f"ORCA transition comes {closest:.2f} m close (< {env.min_distance_m:g} m)"
    else:
        raise ComposeError(f"{failure} (after {len(ORCA_JITTERS_M_S)} tries)")
    return TransitionPlan("orca", float(t[-1]), orca_t_s=t, orca_pos_m=pos, orca_vel_m_s=vel,
                          straight_conflicts=n_conf)


def apply_transition(tracks: list[Track], plan: TransitionPlan, t0_s: float,
                     starts: np.ndarray, goals: np.ndarray) -> float:
    """Write a planned transition into the drones' tracks from t0_s; returns its end time."""
    if plan.method == "orca":
        times, pos, vel = plan.orca_t_s, plan.orca_pos_m, plan.orca_vel_m_s
        if times is None or pos is None or vel is None:
            raise ValueError("an ORCA transition plan without its ORCA tracks")
        for i, tr in enumerate(tracks):
            for k, t in enumerate(times):
                tr.add(t0_s + float(t), pos[i, k], vel[i, k])
        return t0_s + plan.duration_s
    t = t0_s
    for members, knots, (a, b) in zip(plan.groups, plan.knots, plan.legs, strict=True):
        for row, i in enumerate(members):
            tracks[i].add(t, a[row], np.zeros(3))  # wait where the previous phase left it
        t = add_move(tracks, members, t, a, b, knots)
    for tr in tracks:
        tr.add(t, tr.last_pos, np.zeros(3))
    return t


__all__ = ["TransitionPlan", "plan_transition", "apply_transition", "plan_stagger", "segment_min_distance"]
