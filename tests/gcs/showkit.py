"""Small shows built in code for the ground-station tests (plain shows.model data, no planner)."""

from __future__ import annotations

import numpy as np

from shows.model import Drone, LightProgram, SafetyEnvelope, Show, Trajectory


def line_show(n: int = 3, spacing_m: float = 4.0, alt_m: float = 6.0, move_m: float = 4.0,
              hold_s: float = 2.0, origin: tuple[float, float] = (0.0, 0.0)) -> Show:
    """n drones in a row along x: take off to ``alt_m``, all slide +y by ``move_m``, hold, come back, land.

    Keyframes have zero velocity (smooth steps), so speeds stay under the envelope.
    Lights: blue on the ground, red after the takeoff, green on the way back (hard switches).
    """
    drones = []
    for i in range(n):
        home = np.array([origin[0] + i * spacing_m, origin[1], 0.0])
        up = home + [0, 0, alt_m]
        out = up + [0, move_m, 0]
        t = [0.0, 5.0, 10.0, 10.0 + hold_s, 16.0 + hold_s, 21.0 + hold_s]
        pos = [home, up, out, out, up, home]
        traj = Trajectory(np.array(t), np.array(pos), np.zeros((len(t), 3)))
        lights = LightProgram(np.array([0.0, 5.0, 10.0 + hold_s]),
                              np.array([[0, 0, 255], [255, 0, 0], [0, 255, 0]]), np.array([False, False, False]))
        drones.append(Drone(i, (float(home[0]), float(home[1]), 0.0), traj, lights))
    return Show(tuple(drones), safety=SafetyEnvelope(), title=f"line of {n}")
