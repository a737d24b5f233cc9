from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from planner.contour import resample_closed

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_square_resampled_into_equal_joined_segments() -> None:
    pts = resample_closed(SQUARE, 8)
    assert pts.shape == (8, 2)
    gaps = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
    assert gaps == pytest.approx(np.full(8, 0.5))  # perimeter 4 / 8, each segment along one side


def test_points_lie_on_the_ring_in_its_order_from_the_top() -> None:
    ang = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    ring = np.column_stack([np.cos(ang), 0.5 * np.sin(ang)])
    pts = resample_closed(ring, 30)
    outline = LineString(np.vstack([ring, ring[:1]]))
    assert max(outline.distance(Point(p)) for p in pts) < 1e-9
    assert pts[0, 1] == pytest.approx(ring[:, 1].max())  # starts at the topmost vertex
    theta = np.unwrap(np.arctan2(pts[:, 1] / 0.5, pts[:, 0]))
    assert np.all(np.diff(theta) > 0)  # same (counter-clockwise) direction as the ring


def test_explicit_start_and_bad_arguments() -> None:
    assert resample_closed(SQUARE, 4, start=2)[0] == pytest.approx([1.0, 1.0])
    with pytest.raises(ValueError):
        resample_closed(SQUARE, 0)


def test_gap_ratio_flags_outlines_that_run_close_together() -> None:
    from planner.contour import gap_ratio

    ang = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    circle = np.column_stack([np.cos(ang), np.sin(ang)])
    assert gap_ratio(circle, 30) == pytest.approx(2 * np.sin(3 * np.pi / 30) / (2 * np.sin(np.pi / 30)), rel=1e-3)
    outer = circle[3:-3]
    slit_ring = np.vstack([outer, 0.85 * outer[::-1]])  # a ring that almost closes: two walls 0.15 apart
    assert gap_ratio(slit_ring, 30) < 0.5
