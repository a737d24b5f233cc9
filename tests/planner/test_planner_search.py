from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from planner.alpha import alpha_limit, contour_ring
from planner.errors import InvalidInput
from planner.render import render_formations
from planner.search import (
    PREDEFINED_SHAPES,
    SearchConfig,
    initial_pool,
    next_population,
    run_search,
    vary_contour,
    vary_one,
    vary_subd,
)


def test_initial_pool_holds_the_five_shapes_and_random_formations() -> None:
    cfg = SearchConfig(population=100, shape_variants=3, drones=12, init_alpha=1.5, library=0)
    pts, alphas, n_shapes = initial_pool(np.random.default_rng(0), cfg)
    assert pts.shape == (100, 12, 2) and n_shapes == 5 * 4
    assert (alphas == 1.5).all()
    assert pts.min() >= 0 and pts.max() <= 1
    square_clean = pts[4 * 4]  # the 5th family starts with its clean shape
    outline = LineString(np.vstack([PREDEFINED_SHAPES["square"], PREDEFINED_SHAPES["square"][:1]]))
    assert max(outline.distance(Point(p)) for p in square_clean) < 1e-9
    # the rest is uniform random: spread over the whole square
    rnd = pts[n_shapes:].reshape(-1, 2)
    assert rnd.min() < 0.02 and rnd.max() > 0.98 and abs(rnd.mean() - 0.5) < 0.03


def test_subd_moves_only_robots_of_one_half() -> None:
    f = np.random.default_rng(1).uniform(0.1, 0.9, size=(30, 2))
    out = vary_subd(np.random.default_rng(2), f, 0.05)
    assert out.shape == (4, 30, 2)
    masks = [f[:, 1] >= 0.5, f[:, 1] < 0.5, f[:, 0] < 0.5, f[:, 0] >= 0.5]
    for variant, inside in zip(out, masks, strict=True):
        moved = np.any(variant != f, axis=1)
        assert moved[inside].all() and not moved[~inside].any()
        assert np.abs(variant - f).max() <= 0.05


def test_one_moves_exactly_one_robot() -> None:
    f = np.random.default_rng(1).uniform(0.2, 0.8, size=(30, 2))
    out = vary_one(np.random.default_rng(3), f, 6, 0.1)
    assert [int(np.any(v != f, axis=1).sum()) for v in out] == [1] * 6


def test_contour_moves_robots_evenly_onto_the_outline() -> None:
    f = np.random.default_rng(4).uniform(size=(30, 2))
    ring = contour_ring(f, 0.0)
    out = vary_contour(np.random.default_rng(5), f, 0.0, 0.0)
    outline = LineString(np.vstack([ring, ring[:1]]))
    assert max(outline.distance(Point(p)) for p in out) < 1e-9
    gaps = np.linalg.norm(np.diff(np.vstack([out, out[:1]]), axis=0), axis=1)
    assert gaps.max() - gaps.min() < 0.5 * gaps.mean()  # chords of equal arcs: nearly equal
    noisy = vary_contour(np.random.default_rng(5), f, 0.0, 0.01)
    assert 0 < np.abs(noisy - out).max() < 0.06


def test_next_population_keeps_the_best_and_adds_each_variation() -> None:
    cfg = SearchConfig(population=60, n_best=4, drones=10, one_variants=2, library=0)
    rng = np.random.default_rng(0)
    pts, alphas, _ = initial_pool(rng, cfg)
    scores = np.arange(60, dtype=float)
    new_p, new_a, kept = next_population(rng, pts, alphas, scores, cfg)
    assert kept == 4 and new_p.shape == (60, 10, 2) and new_a.shape == (60,)
    assert np.array_equal(new_p[:4], pts[[59, 58, 57, 56]])
    # per best: 4 subd + 2 one + 1 contour + 1 alpha variant (wherever they stand in the population);
    # the alpha one is the best itself, unmoved, drawn at its alpha_f
    rest_p, rest_a = new_p[4:], new_a[4:]
    for b in (59, 58, 57, 56):
        copies = [k for k in range(len(rest_p)) if np.array_equal(rest_p[k], pts[b])]
        assert any(rest_a[k] == pytest.approx(alpha_limit(pts[b])) for k in copies), (b, copies)
        near = [k for k in range(len(rest_p)) if np.isclose(rest_p[k], pts[b]).all(axis=1).sum() >= 1]
        # the alpha copy, the 2 one variants (all robots but one in place) and the subd variants (one
        # half in place; a half may hold every robot, so at least 3 of the 4)
        assert len(near) >= 1 + 2 + 3, (b, near)
    fresh = 60 - 4 - 4 * 8
    assert (new_a == cfg.init_alpha).sum() >= fresh  # the random formations come at init_alpha


def test_config_validation_names_the_setting() -> None:
    with pytest.raises(InvalidInput, match="--drones"):
        SearchConfig(drones=2).validate()
    with pytest.raises(InvalidInput, match="--n-best"):
        SearchConfig(population=10, n_best=20).validate()
    with pytest.raises(InvalidInput, match="--subd-noise"):
        SearchConfig(subd_noise=-1).validate()
    with pytest.raises(InvalidInput, match="--library"):
        SearchConfig(library=2).validate()


def test_library_outlines_join_the_initial_pool_as_outlined() -> None:
    from planner.library import library_formations, load_library

    outlines, words = load_library()
    assert len(outlines) == len(words) > 500 and len(set(words)) > 300
    cfg = SearchConfig(population=60, shape_variants=3, drones=24)
    pts, alphas, n_given = initial_pool(np.random.default_rng(0), cfg)
    assert len(pts) == 60 + len(outlines) and n_given == 5 * 4 + len(outlines)
    lib_p, lib_a = library_formations(24, ordered=True)  # the default search refines outlines as drawn
    assert np.array_equal(pts[20 : 20 + len(lib_p)], lib_p) and np.array_equal(alphas[20 : 20 + len(lib_p)], lib_a)
    assert (alphas[n_given:] == cfg.init_alpha).all()
    free_pts, free_alphas, _ = initial_pool(np.random.default_rng(0), SearchConfig(population=60, shape_variants=3,
                                                                                   drones=24, trust_iou=0.0))
    alpha_p, alpha_a = library_formations(24)  # without a trust region: each outline at its alpha_f
    assert np.array_equal(free_alphas[20 : 20 + len(alpha_p)], alpha_a) and (alpha_a > 0).all()
    # each outline is drawn as itself: its contour at its own alpha covers the outline's area, not its hull
    from shapely.geometry import Polygon

    concave = [k for k, o in enumerate(outlines) if Polygon(o).area < 0.8 * Polygon(o).convex_hull.area]
    assert len(concave) > 100
    drawn_err, alpha_err, hull_err = [], [], []
    for k in concave[:60]:
        truth = Polygon(outlines[k])
        drawn_err.append(Polygon(contour_ring(lib_p[k], float(lib_a[k]))).symmetric_difference(truth).area / truth.area)
        alpha_err.append(Polygon(contour_ring(alpha_p[k], float(alpha_a[k]))).symmetric_difference(truth).area / truth.area)
        hull_err.append(Polygon(contour_ring(lib_p[k], 0.0)).symmetric_difference(truth).area / truth.area)
    assert min(hull_err) > 0.15  # concave: its hull is clearly another shape
    assert np.mean(np.less(alpha_err, hull_err)) > 0.7 and np.median(alpha_err) < np.median(hull_err) - 0.05
    # ordered: the polygon through the robots in order, far closer to the outline (24 robots: 14 % against 27 %)
    assert np.median(drawn_err) < 0.6 * np.median(alpha_err)


def test_a_missing_library_is_a_one_line_error(tmp_path) -> None:
    from planner.library import library_formations

    with pytest.raises(InvalidInput, match="--library 0"):
        library_formations(30, tmp_path / "none.npz")


def _plus_mask(size: int) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size] / size
    return ((np.abs(xx - 0.5) < 0.13) & (np.abs(yy - 0.5) < 0.4)) | ((np.abs(yy - 0.5) < 0.13) & (np.abs(xx - 0.5) < 0.4))


def test_search_improves_a_known_objective_over_iterations() -> None:
    """Objective: IoU of the rendered alpha-shape with a plus-sign silhouette (optimum 1)."""
    size = 48
    target = _plus_mask(size)

    def iou(points: np.ndarray, alphas: np.ndarray) -> np.ndarray:
        masks = (render_formations(points, alphas, (0, 0, 0), size) == 0).all(axis=-1)
        inter = (masks & target).sum(axis=(1, 2))
        union = (masks | target).sum(axis=(1, 2))
        return inter / union

    cfg = SearchConfig(population=120, iterations=12, n_best=12, drones=30, library=0)
    out = run_search(iou, cfg, seed=0)
    best = [r.best for r in out.history]
    assert all(b >= a for a, b in zip(best, best[1:], strict=False))  # the best is kept
    assert best[-1] > best[0] + 0.1
    assert best[-1] > 0.7
    assert out.evaluations == 120 + 11 * (120 - 12)
    again = run_search(iou, cfg, seed=0)
    assert np.array_equal(again.points, out.points) and again.score == out.score
    other = run_search(iou, cfg, seed=1)
    assert not np.array_equal(other.points, out.points)


def test_ordered_formations_stay_ordered_through_every_variation() -> None:
    from planner.alpha import ORDERED

    cfg = SearchConfig(population=40, n_best=2, drones=12, one_variants=2, library=0)
    ring = np.column_stack([0.5 + 0.3 * np.cos(np.linspace(0, 2 * np.pi, 12, endpoint=False)),
                            0.5 + 0.3 * np.sin(np.linspace(0, 2 * np.pi, 12, endpoint=False))])
    pts = np.repeat(ring[None], 40, axis=0)
    alphas = np.zeros(40)
    alphas[:2] = ORDERED
    new_p, new_a, kept = next_population(np.random.default_rng(1), pts, alphas, np.arange(40.0)[::-1], cfg)
    per_best = 4 + 2 + 1 + 1
    assert (new_a[: 2 + 2 * per_best] == ORDERED).all()  # the kept two and all their variants
    assert (new_a[2 + 2 * per_best:] == cfg.init_alpha).all()  # fresh random formations: the paper's alpha
