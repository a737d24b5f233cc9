"""The search's whole-population paths give the numbers of the one-formation functions they replace
(issue 18): contours, simplicity, triangulations, α_f, gap ratios, masks, embeddings and scores."""

from __future__ import annotations

import numpy as np
import pytest

from planner.alpha import (
    ContourMemo,
    _alpha_limit,
    _alpha_limits,
    _simple_polygon,
    _simple_polygons,
    alpha_limit,
    boundary_loops,
    contour_ring,
    contour_rings,
    is_simple_ring,
    kept_triangles,
    simple_rings,
    triangulate,
    triangulate_many,
)
from planner.contour import gap_ratio, gap_ratios, resample_closed, resample_many
from planner.library import library_formations
from planner.render import contour_masks, masks_to_images, normalised_mask, normalised_masks, render_polygon
from planner.search import SearchConfig, initial_pool


def same_ring(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    """Equal vertices in equal order, allowing another first vertex."""
    if a is None or b is None:
        return a is None and b is None
    if a.shape != b.shape:
        return False
    return any(np.array_equal(np.roll(a, -int(s), axis=0), b) for s in np.flatnonzero((a == b[0]).all(axis=1)))


def chained_polygon(tri, simplices: np.ndarray) -> np.ndarray | None:
    """The simple polygon as it was defined before issue 18: the loops chained by boundary_loops."""
    if len(simplices) == 0:
        return None
    covered = np.zeros(len(tri.points), dtype=bool)
    covered[simplices.ravel()] = True
    loops = boundary_loops(simplices)
    if not covered[tri.vertex_of].all() or len(loops) != 1 or len(np.unique(loops[0])) != len(loops[0]):
        return None
    return loops[0]


def populations() -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(11)
    pool, pool_alphas, _ = initial_pool(np.random.default_rng(0), SearchConfig(library=0, population=300))
    lib_p, lib_a = library_formations(30, ordered=True)
    grid = np.round(rng.uniform(size=(60, 12, 2)) * 6) / 6  # collinear and coincident points
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0], [0.5, 0.5], [0.5, 0.5], [0.2, 0.2]], float)
    return [
        (rng.uniform(size=(600, 30, 2)), np.zeros(600)),
        (rng.uniform(size=(300, 30, 2)), rng.choice([-1.0, 0.0, 2.0, 5.0, 1e6], size=300)),
        (pool, pool_alphas),
        (np.array(lib_p[:300]), np.array(lib_a[:300])),
        (np.array(lib_p[:150]), np.zeros(150)),
        (grid, rng.choice([-1.0, 0.0, 3.0], size=60)),
        (np.stack([square, square[::-1]]), np.array([0.0, -1.0])),
    ]


def test_contour_rings_are_contour_ring_for_every_kind_of_formation() -> None:
    for points, alphas in populations():
        rings = contour_rings(points, alphas)
        assert all(same_ring(r, contour_ring(p, float(a))) for p, a, r in zip(points, alphas, rings, strict=True))


def test_simple_rings_and_triangulations_match_the_single_ones() -> None:
    for points, _ in populations():
        assert (simple_rings(points) == np.array([is_simple_ring(p) for p in points])).all()
        for p, t in zip(points, triangulate_many(list(points)), strict=True):
            r = triangulate(p)
            assert (r is None) == (t is None)
            if r is not None and t is not None:
                assert np.array_equal(r.simplices, t.simplices) and np.array_equal(r.radii, t.radii)
                assert np.array_equal(r.vertex_of, t.vertex_of) and _alpha_limit(r) == _alpha_limit(t)
        tris = [t for t in triangulate_many(list(points)) if t is not None]
        for alpha in (0.0, 3.0, 8.0, 1e6):
            kept = [kept_triangles(t, alpha) for t in tris]
            for t, k, loop in zip(tris, kept, _simple_polygons(tris, kept), strict=True):
                want = chained_polygon(t, k)
                assert (want is None) == (loop is None) and (want is None or np.array_equal(want, loop))
                got = _simple_polygon(t, k)
                assert (want is None) == (got is None) and (want is None or np.array_equal(want, got))


def test_batched_alpha_f_is_the_single_one() -> None:
    """α_f counted for a whole population at once (mixed point counts, ties, duplicates, formations
    past their α_f) equals the one-formation count, to the bit."""
    tris = [t for points, _ in populations() for t in triangulate_many(list(points)) if t is not None]
    tris += [t for t in triangulate_many([np.random.default_rng(9).uniform(size=(m, 2)) for m in (3, 4, 7, 30, 31)]) if t is not None]
    want = np.array([_alpha_limit(t) for t in tris])
    assert len({len(t.points) for t in tris}) > 2 and len(np.unique(want)) > len(want) // 4
    assert np.array_equal(_alpha_limits(tris), want)


def test_the_memo_returns_the_same_contours_and_alpha_f() -> None:
    memo = ContourMemo()
    points, alphas = populations()[1]
    first = memo.rings(points, alphas)
    again = memo.rings(points[::-1], alphas[::-1])[::-1]
    assert all(a is b for a, b in zip(first, again, strict=True))  # from the memo, not worked out again
    assert all(memo.alpha_limit(p) == alpha_limit(p) for p in points[:80])
    assert np.array_equal(ContourMemo().alpha_limits(points[:120]), [alpha_limit(p) for p in points[:120]])


def test_gap_ratios_and_masks_match_the_single_ones() -> None:
    rings: list[np.ndarray | None] = []
    for points, alphas in populations():
        rings += contour_rings(points, alphas)
    rings += [None, np.array([[0.2, 0.2], [0.2, 0.2], [0.2, 0.2]])]
    for m in (30, 8, 6):
        ref = np.array([gap_ratio(r, m) if r is not None else 0.0 for r in rings])
        assert np.array_equal(gap_ratios(rings, m), ref)
        moved = resample_many(rings, m)
        assert all((q is None) == (r is None) for q, r in zip(moved, rings, strict=True))
        assert all(np.array_equal(q, resample_closed(r, m)) for q, r in zip(moved, rings, strict=True) if r is not None)
    white = np.full((64, 64, 3), 255, np.uint8)
    ref_img = np.stack([render_polygon(r, (0, 128, 255), 64) if r is not None else white for r in rings])
    assert np.array_equal(masks_to_images(contour_masks(rings, 64), (0, 128, 255)), ref_img)
    blank = np.zeros(64 * 64, dtype=bool)
    ref_mask = np.stack([normalised_mask(r, 64).reshape(-1) if r is not None else blank for r in rings])
    assert np.array_equal(normalised_masks(rings, 64), ref_mask)


@pytest.fixture(scope="module")
def embedded():
    from planner.scorers import create_scorer

    return create_scorer("embedded")


def test_masks_encode_as_their_images_bit_for_bit(embedded) -> None:
    points = np.random.default_rng(2).uniform(size=(40, 30, 2))
    masks = contour_masks(contour_rings(points, np.zeros(40)), embedded.image_size)
    for rgb in [(255, 0, 0), (0, 128, 255)]:
        assert np.array_equal(embedded.encode_masks(masks, rgb), embedded.encode_images(masks_to_images(masks, rgb)))


def test_cached_scores_equal_scoring_every_formation(embedded) -> None:
    """The objective with its cache (repeats, small chunks padded) against encoding every image."""
    from planner.shape import clip_objective

    rng = np.random.default_rng(4)
    fresh = rng.uniform(size=(300, 30, 2))
    points = np.concatenate([fresh, fresh[:100], fresh[5:8]])  # repeats, then a chunk of 3
    alphas = np.concatenate([np.zeros(300), np.zeros(100), np.zeros(3)])
    text = embedded.encode_texts(["A red cat shape"])[0]
    step = embedded.batch_size
    objective = clip_objective(embedded, "A red cat shape", (255, 0, 0))
    for lo, hi in ((0, 300), (300, 400), (400, 403)):  # then all from the cache, then a chunk of 3 (alone)
        got = objective(points[lo:hi], alphas[lo:hi])
        want = []
        for i in range(lo, hi, step):
            j = min(i + step, hi)
            imgs = np.stack([render_polygon(contour_ring(p, 0.0), (255, 0, 0), embedded.image_size) for p in points[i:j]])
            want.append((embedded.encode_images(imgs) @ text).astype(np.float64))
        assert np.array_equal(got, np.concatenate(want))


def test_the_shipped_library_formations_are_the_computed_ones() -> None:
    from planner.library import LIBRARY_PATH, compute_formations, load_library, stored_formations_path

    assert stored_formations_path(LIBRARY_PATH).is_file()
    outlines, _ = load_library()
    for ordered in (True, False):
        stored = library_formations(30, ordered=ordered)
        computed = compute_formations(outlines, 30, ordered)
        assert np.array_equal(stored[0], computed[0]) and np.array_equal(stored[1], computed[1])


def test_stored_formations_of_another_library_are_not_used(tmp_path) -> None:
    from planner.library import compute_formations, load_library, save_library, save_stored_formations

    outlines, words = load_library()
    lib = tmp_path / "lib.npz"
    save_library(outlines[:40], list(words[:40]), lib)
    save_stored_formations(lib, drones=(12,))
    got = library_formations(12, lib, ordered=True)
    want = compute_formations(load_library(lib)[0], 12, True)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    save_library(outlines[1:41], list(words[1:41]), lib)  # rebuilt: the stored file is stale
    got = library_formations(12, lib, ordered=True)
    want = compute_formations(load_library(lib)[0], 12, True)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
