"""Transitions: exact straight-line conflict checks, and conflicting transitions made safe by staggering
and by ORCA 3D — verified by the whole-show checker."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planner.compose import ComposeConfig
from planner.compose.motion import Track, add_move, move_knots, segment_min_distance, synchronized_conflicts
from planner.compose.transitions import apply_transition, plan_transition
from shows.model import Drone, LightProgram, Show, Trajectory
from shows.safety import check_show

CFG = ComposeConfig()
H = 20.0  # altitude of the test transitions


def _show_from(starts: np.ndarray, fill) -> Show:
    """A show: each drone holds at its start for 1 s, then `fill(tracks, t0)` writes a transition."""
    tracks = [Track() for _ in starts]
    for tr, p in zip(tracks, starts, strict=True):
        tr.add(0.0, p, np.zeros(3))
    end = fill(tracks, 1.0)
    for tr in tracks:
        tr.add(end + 1.0, tr.last_pos, np.zeros(3))
    lights = LightProgram([0.0], [[255, 255, 255]], [False])
    drones = tuple(Drone(i, (float(p[0]), float(p[1]), 0.0), Trajectory(tr.t_s, tr.pos_m, tr.vel_m_s), lights)
                   for i, (tr, p) in enumerate(zip(tracks, starts, strict=True)))
    return Show(drones=drones)


def _converging_case() -> tuple[np.ndarray, np.ndarray]:
    """Two drones 3.2 m apart swapping onto a perpendicular pair 4 m apart: optimal (either way) and
    3.2 m / 4 m separated, yet flown straight and synchronized they pass 2.5 m apart. Each goal is
    within 3 m of the other's start, so neither can go first in place: a staggered detour (via the goals
    shifted back in depth) or ORCA must."""
    starts = np.array([[0.0, 0.0, H], [3.2, 0.0, H]])
    goals = np.array([[1.6, 0.0, H + 2.0], [1.6, 0.0, H - 2.0]])
    return starts, goals


def _crossing_case() -> tuple[np.ndarray, np.ndarray]:
    """Two drones whose straight synchronized paths meet at (5, 0) half-way; one after the other is fine."""
    starts = np.array([[0.0, 0.0, H], [5.0, -4.0, H]])
    goals = np.array([[10.0, 0.0, H], [5.0, 4.0, H]])
    return starts, goals


def test_segment_min_distance_matches_dense_sampling() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 5, (200, 3)), rng.normal(0, 5, (200, 3))
    u = np.linspace(0, 1, 20001)
    dense = np.linalg.norm(a[:, None, :] + u[None, :, None] * (b - a)[:, None, :], axis=-1).min(axis=1)
    np.testing.assert_allclose(segment_min_distance(a, b), dense, atol=1e-6)


def test_converging_case_collides_if_flown_straight() -> None:
    starts, goals = _converging_case()
    assert len(synchronized_conflicts(starts, goals, 3.0)) == 1
    knots = move_knots(starts, goals, CFG.safety, CFG.speed_margin)
    straight = _show_from(starts, lambda tracks, t0: add_move(tracks, np.arange(2), t0, starts, goals, knots))
    report = check_show(straight)
    assert [v.kind for v in report.violations] == ["min_distance"]
    assert report.closest.distance_m == pytest.approx(2.499, abs=0.01)


@pytest.mark.parametrize("case, method, expected", [
    (_crossing_case, "auto", "stagger"),
    (_crossing_case, "orca", "orca"),
    (_converging_case, "auto", "detour"),
    (_converging_case, "orca", "orca"),
])
def test_conflicting_transition_is_safe_in_the_show(case, method: str, expected: str) -> None:
    starts, goals = case()
    cfg = replace(CFG, transition=method)
    plan = plan_transition(starts, goals, cfg)
    assert plan.method == expected and plan.straight_conflicts == 1
    show = _show_from(starts, lambda tracks, t0: apply_transition(tracks, plan, t0, starts, goals))
    report = check_show(show)
    assert report.ok, report.summary_lines()
    assert report.closest.distance_m >= 3.0
    end, _, _ = show.sample_positions(np.array([show.duration_s]))
    np.testing.assert_allclose(end[:, 0], goals, atol=1e-9)


def test_crossing_case_collides_if_flown_straight() -> None:
    starts, goals = _crossing_case()
    knots = move_knots(starts, goals, CFG.safety, CFG.speed_margin)
    straight = _show_from(starts, lambda tracks, t0: add_move(tracks, np.arange(2), t0, starts, goals, knots))
    assert check_show(straight).closest.distance_m < 0.5


def test_restricted_methods_refuse_what_they_cannot_do() -> None:
    from planner.compose import ComposeError

    starts, goals = _converging_case()
    with pytest.raises(ComposeError, match="conflicting pairs"):
        plan_transition(starts, goals, replace(CFG, transition="straight"))
    # staggering in place cannot order the pair; "stagger" then detours (never falls back to ORCA)
    assert plan_transition(starts, goals, replace(CFG, transition="stagger")).method == "detour"


@pytest.mark.parametrize("seed, method", [(0, "auto"), (1, "auto"), (2, "auto"), (3, "auto"), (1, "orca")])
def test_crowded_random_swaps_are_made_safe(seed: int, method: str) -> None:
    """Dense random starts and goals (>= 3.05 m apart, far below the CAPT bound) in a small box: the
    optimal assignment flown straight conflicts, the planned transition does not."""
    from planner.compose import hungarian

    rng = np.random.default_rng(seed)

    def spaced(n: int) -> np.ndarray:
        pts: list[np.ndarray] = []
        while len(pts) < n:
            p = rng.uniform([-7, -7, H - 3], [7, 7, H + 3])
            if all(np.linalg.norm(p - q) >= 3.05 for q in pts):
                pts.append(p)
        return np.array(pts)

    starts, goals = spaced(16), spaced(16)
    goals = goals[hungarian(starts, goals)]
    plan = plan_transition(starts, goals, replace(CFG, transition=method))
    assert plan.straight_conflicts > 0 and plan.method in (("stagger", "detour") if method == "auto" else ("orca",))
    show = _show_from(starts, lambda tracks, t0: apply_transition(tracks, plan, t0, starts, goals))
    report = check_show(show)
    assert report.ok, (plan.method, report.summary_lines())
