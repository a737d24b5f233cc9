"""Composed shows: grid, takeoff, formations facing the audience, holds, lights, landing, zero violations."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from planner.compose import ComposeConfig, ComposeInputError, FormationInput, compose_show
from planner.compose.geometry import ground_grid
from planner.compose.synthetic import SHAPE_RGB, synthetic_points
from shows.errors import SettingError
from shows.io import show_from_dict, show_to_dict

WORDS = ("circle", "heart", "star")


@pytest.fixture(scope="module")
def composed():
    forms = [FormationInput(w, synthetic_points(w, 30), w, SHAPE_RGB[w], prompt=f"A {w}", scorer="synthetic",
                            score=0.5) for w in WORDS]
    return compose_show(forms, 30, title="test")


def test_show_is_safe_and_round_trips(composed) -> None:
    assert composed.report.ok
    assert composed.report.closest.distance_m >= 3.0
    assert show_from_dict(show_to_dict(composed.show)) == composed.show


def test_takeoff_from_and_landing_on_the_3m_grid(composed) -> None:
    show = composed.show
    homes = np.array([d.home_m for d in show.drones])
    expected, _ = ground_grid(30, 3.0)
    np.testing.assert_allclose(homes, expected)
    d = np.linalg.norm(homes[:, None] - homes[None], axis=-1) + np.eye(30) * 99
    assert d.min() == pytest.approx(3.0)
    first = np.array([dr.trajectory.pos_m[0] for dr in show.drones])
    last = np.array([dr.trajectory.pos_m[-1] for dr in show.drones])
    np.testing.assert_allclose(first, homes)
    assert np.all(last[:, 2] == 0)
    # every drone lands on a grid slot, one per slot
    assert sorted(map(tuple, np.round(last, 9))) == sorted(map(tuple, np.round(homes, 9)))
    # takeoff is vertical: horizontal position constant until the takeoff segment ends
    t_end = show.meta["segments_s"]["takeoff"][1]
    pos, _, _ = show.sample_positions(np.linspace(0, t_end, 50))
    np.testing.assert_allclose(pos[:, :, :2], np.broadcast_to(homes[:, None, :2], pos[:, :, :2].shape), atol=1e-9)


def test_formations_face_the_audience_and_hold(composed) -> None:
    show = composed.show
    size = show.meta["formation_size_m"]
    bottom = ComposeConfig().bottom_altitude_m
    assert [f.word for f in show.formations] == list(WORDS)
    for f in show.formations:
        pos, vel, _ = show.sample_positions(np.linspace(f.t_start_s, f.t_end_s, 5))
        assert np.abs(vel).max() < 1e-9  # a hold
        seen = np.stack([pos[:, 0, 0] / size + 0.5, (pos[:, 0, 2] - bottom) / size], axis=1)  # (x, z) as seen
        dist, idx = cKDTree(seen).query(f.contour)
        assert dist.max() < 1e-9 and len(set(idx.tolist())) == len(f.contour)  # the same points, one drone each
    windows = [(f.t_start_s, f.t_end_s) for f in show.formations]
    assert all(a < b <= c for (a, b), (c, _) in zip(windows, windows[1:], strict=False))


def test_lights_show_each_formation_colour_during_its_hold(composed) -> None:
    show = composed.show
    for f in show.formations:
        rgb = show.sample_colours(np.array([f.t_start_s, (f.t_start_s + f.t_end_s) / 2]))
        assert np.all(rgb == np.array(f.colour_rgb))
    assert np.all(show.sample_colours(np.array([0.0, show.duration_s])) == 0)  # dark on the ground


def test_dense_formations_are_layered_in_depth() -> None:
    forms = [FormationInput("circle", synthetic_points("circle", 120))]
    cfg = replace(ComposeConfig(), size_m=40.0)
    result = compose_show(forms, 120, cfg)
    assert result.report.ok
    assert result.transitions[0].layers > 1
    f = result.show.formations[0]
    pos, _, _ = result.show.sample_positions(np.array([f.t_start_s]))
    assert np.ptp(pos[:, 0, 1]) > 0  # several depths


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ComposeInputError, match="expected"):
        compose_show([FormationInput("x", np.zeros((5, 2)))], 6)
    with pytest.raises(SettingError, match="^transition: must be one of auto, straight, stagger, orca; got 'x'$"):
        replace(ComposeConfig(), transition="x")  # refused where it is made, naming the field
    with pytest.raises(SettingError, match=r"^hold_s: must be > 0 and <= 3600 s, got nan$"):
        replace(ComposeConfig(), hold_s=float("nan"))
    with pytest.raises(ComposeInputError, match="ceiling"):
        compose_show([FormationInput("x", synthetic_points("circle", 6))], 6,
                     replace(ComposeConfig(), size_m=200.0))


def _random_star_formations(n: int, seed: int) -> list[FormationInput]:
    from planner.compose.synthetic import resample_closed

    rng = np.random.default_rng(seed)
    forms = []
    for k in range(2):
        angles = np.sort(rng.uniform(0, 2 * np.pi, 7))
        radii = rng.uniform(0.15, 0.45, 7)
        poly = np.stack([0.5 + radii * np.cos(angles), 0.5 + radii * np.sin(angles)], axis=1)
        forms.append(FormationInput(f"f{k}", resample_closed(poly, n)))
    return forms


@settings(max_examples=12, deadline=None)
@given(n=st.integers(min_value=3, max_value=14), seed=st.integers(min_value=0, max_value=10_000),
       spacing=st.sampled_from([0.0, 3.2]))
def test_random_formations_give_shows_that_a_finer_check_passes(n: int, seed: int, spacing: float) -> None:
    """Random star-shaped outlines of 3 to 14 drones always compose (144 of 144 seeds, sizes and
    spacings did when this was written), and an independent check at a finer time step passes the show."""
    from shows.safety import CheckConfig, check_show

    result = compose_show(_random_star_formations(n, seed), n, replace(ComposeConfig(), spacing_m=spacing))
    fine = check_show(result.show, CheckConfig(dt_s=0.02))
    assert fine.ok, fine.summary_lines()


def test_formations_of_two_drones_are_refused_naming_the_minimum() -> None:
    with pytest.raises(ComposeInputError, match=r"M >= 3"):
        compose_show(_random_star_formations(2, 0), 2, ComposeConfig())
