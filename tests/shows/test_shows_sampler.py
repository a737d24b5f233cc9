"""FleetSampler (all drones at one instant) agrees with per-drone sampling everywhere."""

from __future__ import annotations

import numpy as np

from shows.model import Drone, LightProgram, Show, Trajectory
from shows.sampler import FleetSampler

from .showfactory import golden_show


def _mixed_show() -> Show:
    """Drones with different keyframe counts and spans, one with a single keyframe."""
    rng = np.random.default_rng(4)
    drones = []
    for i, k in enumerate((1, 2, 5, 9)):
        t = np.sort(rng.uniform(0, 30, k)) + np.arange(k) * 0.1
        pos, vel = rng.normal(0, 10, (k, 3)), rng.normal(0, 1, (k, 3))
        kl = max(1, k - 1)
        lt = np.sort(rng.uniform(0, 30, kl)) + np.arange(kl) * 0.1
        lights = LightProgram(lt, rng.integers(0, 256, (kl, 3)), rng.random(kl) < 0.5)
        drones.append(Drone(i, (0.0, 0.0, 0.0), Trajectory(t, pos, vel), lights))
    return Show(drones=tuple(drones))


def test_fleet_sampler_matches_per_drone_sampling() -> None:
    for show in (golden_show(), _mixed_show()):
        sampler = FleetSampler(show)
        for t in np.concatenate([[-1.0, 0.0], np.linspace(0, 35, 301), [1e6]]):
            pos, vel, acc = sampler.state(float(t))
            colours = sampler.colours(float(t))
            for i, d in enumerate(show.drones):
                p, v, a = d.trajectory.sample(t)
                np.testing.assert_allclose(pos[i], p[0], atol=1e-9)
                np.testing.assert_allclose(vel[i], v[0], atol=1e-9)
                np.testing.assert_allclose(acc[i], a[0], atol=1e-7)
                np.testing.assert_allclose(colours[i], d.lights.sample(t)[0], atol=1e-9)


def test_positions_at_each_drones_own_time_match_per_drone_sampling() -> None:
    """positions(rows, times): every drone at its own time (keyframe times, before, after, repeats)."""
    rng = np.random.default_rng(11)
    for show in (golden_show(), _mixed_show()):
        sampler = FleetSampler(show)
        n = len(show.drones)
        keys = np.concatenate([d.trajectory.t_s for d in show.drones])
        for _ in range(40):
            rows = rng.integers(0, n, rng.integers(1, 2 * n + 1))
            times = np.where(rng.random(len(rows)) < 0.3, rng.choice(keys, len(rows)), rng.uniform(-5, 40, len(rows)))
            got = sampler.positions(rows, times)
            want = np.array([show.drones[r].trajectory.sample(t)[0][0] for r, t in zip(rows, times, strict=True)])
            np.testing.assert_allclose(got, want, atol=1e-9)
