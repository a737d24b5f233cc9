from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from shapely.geometry import MultiPoint, Polygon

from planner.alpha import alpha_limit, alpha_shape, contour_ring, signed_area, triangulate


def _c_shape(n: int = 40) -> np.ndarray:
    """Points on a thick C (an annulus missing its right quarter): strongly concave."""
    rng = np.random.default_rng(3)
    ang = rng.uniform(0.35 * np.pi, 1.65 * np.pi, n)
    rad = rng.uniform(0.3, 0.45, n)
    return np.column_stack([0.5 + rad * np.cos(ang), 0.5 + rad * np.sin(ang)])


def test_alpha_zero_is_the_convex_hull() -> None:
    pts = np.random.default_rng(0).uniform(size=(30, 2))
    shape = alpha_shape(pts, 0.0)
    assert shape.geom_type == "Polygon"
    assert shape.area == pytest.approx(ConvexHull(pts).volume, rel=1e-9)


def test_larger_alpha_never_grows_the_shape() -> None:
    pts = _c_shape()
    areas = [alpha_shape(pts, a).area for a in (0.0, 1.0, 2.0, 3.0, 4.0, 6.0)]
    assert all(b <= a + 1e-12 for a, b in zip(areas, areas[1:], strict=False))
    assert areas[-1] < 0.8 * areas[0]  # the C's mouth is carved out


def test_alpha_limit_is_the_largest_single_polygon_holding_every_point() -> None:
    for seed in range(20):
        pts = np.random.default_rng(seed).uniform(size=(30, 2))
        af = alpha_limit(pts)
        shape = alpha_shape(pts, af)
        assert shape.geom_type == "Polygon" and shape.is_valid and len(shape.interiors) == 0
        assert shape.buffer(1e-9).covers(MultiPoint(pts))
        # past alpha_f, no α up to 3 alpha_f yields a simple (valid, hole-free) polygon holding every point
        for a in np.linspace(af * 1.0001, af * 3, 25):
            s = alpha_shape(pts, a)
            simple = s.geom_type == "Polygon" and s.is_valid and not s.interiors
            assert not (simple and s.buffer(1e-9).covers(MultiPoint(pts)))


def test_alpha_limit_is_concave_for_a_c_shape() -> None:
    pts = _c_shape()
    assert alpha_shape(pts, alpha_limit(pts)).area < 0.75 * ConvexHull(pts).volume


def test_degenerate_formations_have_no_shape() -> None:
    line = np.column_stack([np.linspace(0, 1, 10), np.linspace(0, 1, 10)])
    assert triangulate(line) is None
    assert alpha_shape(line, 0.0).is_empty
    assert alpha_limit(line) == 0.0
    assert contour_ring(line, 0.0) is None


def test_duplicated_robots_still_count_as_covered() -> None:
    pts = np.random.default_rng(1).uniform(size=(20, 2))
    pts = np.vstack([pts, pts[:5]])
    af = alpha_limit(pts)
    assert af > 0
    assert alpha_shape(pts, af).buffer(1e-9).covers(MultiPoint(pts))


def test_contour_ring_is_ccw_and_falls_back_to_alpha_f() -> None:
    pts = _c_shape()
    ring = contour_ring(pts, 1e6)  # far past alpha_f
    assert ring is not None and signed_area(ring) > 0
    poly = Polygon(ring)
    assert poly.is_valid and poly.buffer(1e-9).covers(MultiPoint(pts))


def test_the_crossing_test_in_chunks_is_the_whole_batch_at_once(monkeypatch) -> None:
    import planner.alpha as alpha

    rng = np.random.default_rng(4)
    rings = rng.uniform(size=(700, 12, 2))
    t = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    rings[::2] = 0.5 + 0.3 * np.c_[np.cos(t), np.sin(t)] + rng.normal(0.0, 0.01, (350, 12, 2))  # simple ones
    whole = alpha.simple_rings(rings)
    monkeypatch.setattr(alpha, "CROSSING_CHUNK", 144 * 9)  # 9 rings a chunk, the last one short
    chunked, area = alpha._simple_rings(rings)
    assert np.array_equal(chunked, whole) and 300 < whole.sum() < 700
    assert np.array_equal(area, alpha._simple_rings_chunk(rings)[1])
    assert [alpha.is_simple_ring(r) for r in rings[:40]] == chunked[:40].tolist()


def test_robots_along_a_straight_side_do_not_make_a_ring_cross_itself() -> None:
    from shapely.geometry import LinearRing

    from planner.alpha import is_simple_ring, simple_rings
    from planner.contour import resample_closed

    square = np.array([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]])
    ring = resample_closed(square, 30, start=0)  # 7 or 8 robots on each side, in a line up to rounding
    assert is_simple_ring(ring) and simple_rings(ring[None])[0]  # the old test called this crossing
    folded = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # folds back along its own side
    touching = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.5, 0.0], [0.0, 1.0]])  # a vertex on an edge
    for bad in (folded, touching):
        assert not is_simple_ring(bad) and not simple_rings(bad[None])[0]
    rng = np.random.default_rng(11)
    rings = np.concatenate([rng.uniform(size=(200, 9, 2)), np.round(rng.uniform(size=(200, 9, 2)) * 3) / 3])
    ours = simple_rings(rings)  # on a 3 x 3 grid many edges are collinear, overlapping or not
    assert ours.tolist() == [is_simple_ring(r) for r in rings]
    geos = [LinearRing(r).is_simple for r in rings]
    agree = np.mean(np.asarray(geos) == ours)
    assert agree > 0.97, agree  # GEOS, shapely's engine; it counts rings with no area as simple, ours does not
