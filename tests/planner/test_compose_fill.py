"""Large shows: formations sized in metres within the frame, filled (outline + interior) when the fleet is
larger than the contour holds, searched on M = 30 robots whatever the fleet."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from planner.compose import ComposeConfig, ComposeInputError, FormationInput, compose_show
from planner.compose.fill import (
    _inside,
    fill_for,
    perimeter,
    place_solid,
    polygon_area,
    search_drones,
    solid_points,
)
from planner.compose.synthetic import SHAPES, synthetic_points

CFG = ComposeConfig()


def test_solid_points_are_outline_then_interior_exactly_n() -> None:
    poly = SHAPES["heart"]() * 100.0
    pts, step = solid_points(poly, 400)
    assert pts.shape == (400, 2)
    n_out = int(round(perimeter(poly) / step))
    # the outline comes first, evenly: consecutive outline points one step apart (to 5 %)
    gaps = np.linalg.norm(np.diff(pts[:n_out], axis=0), axis=1)
    assert abs(gaps.mean() / step - 1) < 0.05
    # the interior lies inside, a lattice step apart, and keeps 0.8 steps off the outline (outline points
    # themselves come closer only where the outline folds back, as at the heart's dip)
    inner = pts[n_out:]
    assert np.all(_inside(poly, inner))
    d, _ = cKDTree(inner).query(inner, k=2)
    assert d[:, 1].min() >= step * (1 - 1e-9)
    d, _ = cKDTree(pts[:n_out]).query(inner)
    assert d.min() >= 0.8 * step - 1e-9
    # the picture covers the shape: its density matches n over the area to 15 %
    assert abs(400 * step**2 * np.sqrt(3) / 2 / polygon_area(poly) - 1) < 0.15
    again, _ = solid_points(poly, 400)
    np.testing.assert_array_equal(pts, again)  # deterministic


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_a_filled_formation_keeps_the_spacing_in_3d_and_fits_the_frame(shape: str) -> None:
    placed = place_solid(synthetic_points(shape, 30), 1000, CFG)
    g = placed.goals_m
    assert g.shape == (1000, 3)
    d, _ = cKDTree(g).query(g, k=2)
    assert d[:, 1].min() >= CFG.formation_spacing_m() - 1e-9  # never closer than straight lines need
    assert np.ptp(g[:, 0]) <= CFG.frame_width_m + 1e-9 and np.ptp(g[:, 2]) <= CFG.frame_height_m + 1e-9
    assert g[:, 2].max() <= 0.9 * CFG.safety.max_altitude_m + 1e-9
    # the shape's lowest point sits on the bottom edge (the outline drones within one step of it)
    assert CFG.bottom_altitude_m - 1e-9 <= g[:, 2].min() <= CFG.bottom_altitude_m + placed.step_m
    # 1,000 drones in at most 150 x 120 m: denser than the spacing as seen, so depth layers, but few
    assert 1 < placed.layers <= 8 and placed.step_m < CFG.formation_spacing_m()
    # the picture is the drones as seen from the audience (x, z), in the unit square
    seen = np.stack([g[:, 0] / placed.size_m + 0.5, (g[:, 2] - CFG.bottom_altitude_m) / placed.size_m], axis=1)
    np.testing.assert_allclose(seen, placed.picture, atol=1e-9)


def test_auto_keeps_the_paper_contour_up_to_m_and_fills_above() -> None:
    circle30 = synthetic_points("circle", 30)
    assert fill_for(circle30, 30, CFG) == "contour"
    assert fill_for(synthetic_points("circle", 12), 12, CFG) == "contour"
    assert fill_for(circle30, 40, CFG) == "contour"  # 40 drones still fit the outline at the spacing
    assert fill_for(circle30, 300, CFG) == "solid"
    assert fill_for(circle30, 1000, replace(CFG, fill="contour")) == "contour"
    assert search_drones(1000, CFG) == 30 and search_drones(30, CFG) == 30 and search_drones(12, CFG) == 12
    assert search_drones(1000, replace(CFG, fill="contour")) == 1000
    assert search_drones(20, replace(CFG, fill="solid")) == 30


def test_a_200_drone_filled_show_is_safe_and_within_the_frame() -> None:
    forms = [FormationInput(w, synthetic_points(w, 30)) for w in ("heart", "star")]
    result = compose_show(forms, 200, replace(CFG, frame_width_m=80.0, frame_height_m=80.0))
    assert result.report.ok
    fills = result.show.meta["fill"]
    assert [f["fill"] for f in fills] == ["solid", "solid"]
    assert all(f["width_m"] <= 80.0 + 1e-9 and f["height_m"] <= 80.0 + 1e-9 for f in fills)
    for f in result.show.formations:
        assert f.contour.shape == (200, 2)
    assert all(t.method == "straight" for t in result.transitions)


def test_a_formation_larger_than_the_frame_is_refused() -> None:
    forms = [FormationInput("square", synthetic_points("square", 30))]
    with pytest.raises(ComposeInputError, match=r"wider than the frame \(50 m, --frame-width-m\)"):
        compose_show(forms, 100, replace(CFG, fill="solid", size_m=100.0, frame_width_m=50.0))
    with pytest.raises(ComposeInputError, match="encloses an area"):
        compose_show([FormationInput("flat", np.array([[0.1, 0.5], [0.5, 0.5], [0.9, 0.5]]))], 50,
                     replace(CFG, fill="solid"))


def test_plan_searches_30_robots_for_a_filled_fleet(tiny_scorer_spec: str, tmp_path: Path) -> None:
    from clipswarm.cli import main
    from shows.io import read_show

    out, cache = tmp_path / "big.json", tmp_path / "cache"
    budget = ["--population", "20", "--n-best", "5", "--iterations", "2", "--no-progress"]
    assert main(["plan", "heart", "--drones", "120", "--scorer", tiny_scorer_spec, "--cache", str(cache),
                 "--out", str(out), *budget]) == 0
    (cached,) = cache.iterdir()
    assert json.loads(cached.read_text())["settings"]["drones"] == 30
    assert len(json.loads(cached.read_text())["points"]) == 30
    show = read_show(out)
    assert show.drone_count == 120 and show.meta["fill"][0]["fill"] == "solid"


@pytest.mark.slow
def test_a_1000_drone_filled_show_of_six_shapes_is_safe() -> None:
    forms = [FormationInput(w, synthetic_points(w, 30)) for w in SHAPES]
    result = compose_show(forms, 1000, CFG)
    assert result.report.ok and not result.report.violations
    assert all(f["fill"] == "solid" and f["width_m"] <= 150 and f["height_m"] <= 150 for f in result.show.meta["fill"])
