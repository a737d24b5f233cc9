"""The safety checker: a clean show passes; each planted violation is caught and located."""

from __future__ import annotations

import numpy as np

from shows.model import Show, Trajectory
from shows.safety import check_show

from .showfactory import crossing_show, drone, golden_show


def _kinds(report) -> set[str]:
    return {v.kind for v in report.violations}


def test_golden_show_is_safe() -> None:
    report = check_show(golden_show())
    assert report.ok, report.summary_lines()
    assert abs(report.closest.distance_m - 3.0) < 1e-9  # they fly in parallel, 3 m apart
    assert abs(report.max_altitude.value - 12.0) < 0.05


def test_close_pass_between_samples_is_caught_and_located() -> None:
    # closest approach 1.0 m at t = 10.0 s, between the 3 s keyframes; with 0.8 s sampling the
    # nearest samples are 9.6 / 10.4 s (1.56 m apart), so only the refinement can find ~1.0 m
    from shows.safety import CheckConfig

    report = check_show(crossing_show(offset_m=1.0), CheckConfig(dt_s=0.8))
    assert _kinds(report) == {"min_distance"}
    assert abs(report.closest.distance_m - 1.0) < 0.02
    assert abs(report.closest.t_s - 10.0) < 0.1
    assert {report.closest.drone_a, report.closest.drone_b} == {0, 1}


def test_wide_pass_is_fine() -> None:
    report = check_show(crossing_show(offset_m=3.5))
    assert report.ok
    assert abs(report.closest.distance_m - 3.5) < 1e-6


def test_pairs_on_the_ground_are_exempt() -> None:
    report = check_show(crossing_show(offset_m=1.0, altitude_m=1.0, speed_m_s=0.0))
    assert "min_distance" not in _kinds(report)


def test_too_fast_too_high_and_too_hard_are_caught() -> None:
    # one drone: 0 -> 200 m up in 10 s (vertical speed, altitude), then sideways 100 m in 5 s
    times = [0.0, 10.0, 15.0]
    pos = [[0, 0, 0], [0, 0, 200], [100, 0, 200]]
    vel = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
    show = Show(drones=(drone(0, times, pos, vel),))
    report = check_show(show)
    kinds = _kinds(report)
    assert {"max_altitude", "max_speed_z", "max_speed_xy", "max_accel"} <= kinds
    assert abs(report.max_altitude.value - 200.0) < 1e-6
    assert abs(report.max_speed_z.value - 1.5 * 200 / 10) < 0.05  # cubic rest-to-rest: 1.5 x mean speed
    assert abs(report.max_accel.value - 6 * 100 / 25) < 1e-6  # exact: 6 D / T² at the segment end


def test_sideways_motion_below_min_nav_altitude_is_caught() -> None:
    times = [0.0, 10.0, 20.0]
    pos = [[0, 0, 0], [5, 0, 2.0], [5, 0, 10.0]]  # moves 5 m sideways while climbing to 2 m
    vel = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
    report = check_show(Show(drones=(drone(0, times, pos, vel),)))
    assert _kinds(report) == {"sideways_below_min_nav_altitude"}
    assert report.max_sideways_low.t_s < 10.0


def test_planted_violation_in_a_composed_show_is_caught() -> None:
    """Take a safe composed show and move one drone's hold point next to a neighbour's."""
    from planner.compose import FormationInput, compose_show
    from planner.compose.synthetic import synthetic_points

    result = compose_show([FormationInput("circle", synthetic_points("circle", 12))], 12)
    show = result.show
    f = show.formations[0]
    t_mid = (f.t_start_s + f.t_end_s) / 2
    pos, _, _ = show.sample_positions(np.array([t_mid]))
    victim, target = 3, pos[5, 0] + np.array([0.0, 1.0, 0.0])  # 1 m from drone 5, mid-hold
    tr = show.drones[victim].trajectory
    k = int(np.argmin(np.abs(tr.t_s - f.t_start_s)))
    p = np.array(tr.pos_m)
    p[k] = target
    planted = Trajectory(tr.t_s, p, tr.vel_m_s)
    drones = list(show.drones)
    drones[victim] = type(drones[victim])(victim, drones[victim].home_m, planted, drones[victim].lights)
    report = check_show(Show(drones=tuple(drones), formations=show.formations, safety=show.safety))
    assert "min_distance" in _kinds(report)
    assert {report.closest.drone_a, report.closest.drone_b} == {victim, 5}
    assert report.closest.distance_m <= 1.0 + 1e-6
