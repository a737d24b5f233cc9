from __future__ import annotations

import numpy as np
import pytest

from planner.alpha import alpha_shape
from planner.render import Canvas, render_formation, render_formations, solid_colour_images


def _filled(img: np.ndarray) -> np.ndarray:
    return (img != 255).any(axis=-1)


def test_filled_area_matches_the_alpha_shape() -> None:
    pts = np.random.default_rng(2).uniform(size=(30, 2))
    for alpha in (0.0, 3.0):
        img = render_formation(pts, alpha, (255, 0, 0), 224)
        span = 1 - 2 * Canvas(224).margin
        expected = alpha_shape(pts, alpha).area * span**2
        assert _filled(img).mean() == pytest.approx(expected, rel=0.03)
        assert (img[_filled(img)] == [255, 0, 0]).all()


def test_orientation_y_up() -> None:
    top_triangle = np.array([[0.2, 0.8], [0.8, 0.8], [0.5, 1.0]])
    mask = _filled(render_formation(top_triangle, 0.0, (0, 0, 255), 64))
    assert mask[:32].sum() > 0 and mask[32:].sum() == 0


def test_batch_shapes_colours_and_degenerates() -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(size=(5, 12, 2))
    pts[4] = np.column_stack([np.linspace(0, 1, 12)] * 2)  # collinear: nothing to fill
    rgb = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 20, 30], [1, 2, 3]], dtype=np.uint8)
    imgs = render_formations(pts, np.zeros(5), rgb, 32)
    assert imgs.shape == (5, 32, 32, 3) and imgs.dtype == np.uint8
    for img, c in zip(imgs[:4], rgb[:4], strict=False):
        assert (img[_filled(img)] == c).all() and _filled(img).any()
    assert not _filled(imgs[4]).any()


def test_solid_colour_images() -> None:
    imgs = solid_colour_images(np.array([[1, 2, 3], [4, 5, 6]]), 8)
    assert imgs.shape == (2, 8, 8, 3) and (imgs[1] == [4, 5, 6]).all()


def test_one_polygon_draws_the_contour_the_drones_fly() -> None:
    from scipy import ndimage
    from shapely.geometry import Polygon

    from planner.alpha import alpha_limit, contour_ring, effective_alpha

    pts = np.random.default_rng(5).uniform(size=(30, 2))
    too_far = 3 * alpha_limit(pts)
    raw = _filled(render_formation(pts, too_far, (0, 0, 0), 128))
    one = _filled(render_formation(pts, too_far, (0, 0, 0), 128, one_polygon=True))
    assert ndimage.label(raw)[1] > 1  # past alpha_f the raw alpha-shape splits
    assert ndimage.label(one)[1] == 1
    span = 1 - 2 * Canvas(128).margin
    assert one.mean() == pytest.approx(Polygon(contour_ring(pts, too_far)).area * span**2, rel=0.04)
    assert effective_alpha(pts, too_far) == pytest.approx(alpha_limit(pts))
    assert effective_alpha(pts, 0.0) == 0.0
