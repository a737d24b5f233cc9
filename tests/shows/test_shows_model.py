"""Trajectory and light sampling: Hermite keyframes, derivatives, holds, fades."""

from __future__ import annotations

import numpy as np
import pytest

from shows.model import LightProgram, Trajectory


def test_trajectory_passes_keyframes_with_their_velocities() -> None:
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.5, 3.0, 8))
    pos, vel = rng.normal(size=(8, 3)) * 10, rng.normal(size=(8, 3))
    tr = Trajectory(t, pos, vel)
    p, v, _ = tr.sample(t)
    np.testing.assert_allclose(p, pos, atol=1e-9)
    np.testing.assert_allclose(v[1:-1], vel[1:-1], atol=1e-9)


def test_velocity_and_acceleration_are_derivatives() -> None:
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(1.0, 2.0, 5))
    tr = Trajectory(t, rng.normal(size=(5, 3)) * 5, rng.normal(size=(5, 3)))
    ts = np.linspace(t[0] + 0.01, t[-1] - 0.01, 300)
    h = 1e-5
    p1, v1, a1 = tr.sample(ts)
    pp, vp, _ = tr.sample(ts + h)
    pm, vm, _ = tr.sample(ts - h)
    away = np.min(np.abs(ts[:, None] - t[None, :]), axis=1) > 2 * h  # derivatives jump at keyframes
    np.testing.assert_allclose(((pp - pm) / (2 * h))[away], v1[away], atol=1e-5)
    np.testing.assert_allclose(((vp - vm) / (2 * h))[away], a1[away], atol=1e-4)


def test_trajectory_holds_outside_its_keyframes() -> None:
    tr = Trajectory([1.0, 3.0], [[0, 0, 0], [4, 0, 2]], [[0, 0, 0], [0, 0, 0]])
    p, v, a = tr.sample([0.0, 10.0])
    np.testing.assert_allclose(p, [[0, 0, 0], [4, 0, 2]])
    assert not v.any() and not a.any()


def test_segment_end_accelerations_bound_sampled_ones() -> None:
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(1.0, 2.0, 6))
    tr = Trajectory(t, rng.normal(size=(6, 3)) * 5, rng.normal(size=(6, 3)))
    a0, a1 = tr.segment_end_accelerations()
    bound = max(np.linalg.norm(a0, axis=1).max(), np.linalg.norm(a1, axis=1).max())
    _, _, a = tr.sample(np.linspace(t[0], t[-1], 2000))
    assert np.linalg.norm(a, axis=1).max() <= bound + 1e-9


def test_bezier_control_points_reproduce_the_hermite_segment() -> None:
    tr = Trajectory([0.0, 2.0], [[0, 0, 0], [4, 2, 6]], [[1, 0, 0], [0, 1, -1]])
    c1, c2 = tr.bezier_control_points()[0]
    p0, p3 = tr.pos_m
    for s in (0.1, 0.5, 0.8):
        bez = (1 - s) ** 3 * p0 + 3 * (1 - s) ** 2 * s * c1 + 3 * (1 - s) * s**2 * c2 + s**3 * p3
        np.testing.assert_allclose(tr.sample(2.0 * s)[0][0], bez, atol=1e-12)


def test_lights_fade_and_jump() -> None:
    lp = LightProgram([0.0, 10.0, 20.0], [[0, 0, 0], [200, 100, 0], [0, 0, 255]], [False, True, False])
    c = lp.sample([0.0, 5.0, 10.0, 15.0, 19.99, 20.0, 30.0])
    np.testing.assert_allclose(c[1], [100, 50, 0])  # half-way through the fade
    np.testing.assert_allclose(c[2], [200, 100, 0])
    np.testing.assert_allclose(c[3], [200, 100, 0])  # no fade into keyframe 2: hold, then jump
    np.testing.assert_allclose(c[5], [0, 0, 255])
    np.testing.assert_allclose(c[6], [0, 0, 255])


def test_a_frame_origin_is_all_three_coordinates_or_none() -> None:
    from shows.errors import SettingError
    from shows.model import Frame

    assert Frame().origin_lat_deg is None
    assert Frame(origin_lat_deg=47.0, origin_lon_deg=8.0, origin_alt_m=400.0).origin_alt_m == 400.0
    for partial in ({"origin_lat_deg": 47.0}, {"origin_lat_deg": 47.0, "origin_lon_deg": 8.0}, {"origin_alt_m": 1.0}):
        with pytest.raises(SettingError, match="frame.origin"):
            Frame(**partial)
