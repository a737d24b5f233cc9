"""Each drone's takeoff, hand-over and landing times in a show (Skybrush's rule: landing starts
when the trajectory crosses the takeoff altitude downwards for the last time). Sampling every
drone at one time is :class:`shows.sampler.FleetSampler`'s job."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shows.model import Show

#: a plan has left the ground once it is this high, m (``Timeline.liftoff_s``)
LIFTOFF_LEVEL_M = 0.2


@dataclass(frozen=True, eq=False)
class Timeline:
    """Per-drone event times in show seconds (N,) each; NaN where a drone never does it."""

    liftoff_s: np.ndarray
    """First time the plan leaves the ground (z > ``LIFTOFF_LEVEL_M``): the takeoff command goes out then."""
    handover_s: np.ndarray
    """First time the plan reaches the takeoff altitude: setpoint streaming may begin."""
    land_s: np.ndarray
    """Last time the plan crosses the landing altitude downwards: LAND is commanded then."""
    slot_enu_m: np.ndarray
    """(N, 3) the landing spot (last planned position)."""
    end_s: float
    """End of the show."""


def timeline(show: Show, takeoff_alt_m: float, landing_alt_m: float, step_s: float = 0.05) -> Timeline:
    """Event times of every drone, found on a ``step_s`` grid and refined by linear interpolation."""
    end = show.duration_s
    t = np.arange(0.0, end + step_s, step_s)
    pos, _, _ = show.sample_positions(t)  # (N, T, 3)
    z = pos[:, :, 2]
    n = show.drone_count
    lift, hand, land = (np.full(n, np.nan) for _ in range(3))

    def cross(zi: np.ndarray, level: float, first: bool, up: bool) -> float:
        above = zi >= level if up else zi < level
        idx = np.flatnonzero(above[1:] & ~above[:-1]) + 1
        if zi[0] >= level and up:
            idx = np.concatenate([[0], idx])
        if len(idx) == 0:
            return float("nan")
        k = int(idx[0] if first else idx[-1])
        if k == 0:
            return float(t[0])
        z0, z1 = zi[k - 1], zi[k]
        f = (level - z0) / (z1 - z0) if z1 != z0 else 1.0
        return float(t[k - 1] + f * (t[k] - t[k - 1]))

    for i in range(n):
        lift[i] = cross(z[i], LIFTOFF_LEVEL_M, True, True)
        hand[i] = cross(z[i], takeoff_alt_m, True, True)
        land[i] = cross(z[i], landing_alt_m, False, False)
    slots = np.array([d.trajectory.pos_m[-1] for d in show.drones])
    return Timeline(lift, hand, land, slots, float(end))
