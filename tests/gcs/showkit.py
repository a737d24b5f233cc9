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


def crossing_show() -> Show:
    """Two drones: B (id 0) leaves the spot P = (0, 0, 6) at 8-13 s; A (id 1) flies into P at 10-15 s.

    Planned, they never come closer than about 4 m; if B stays at P (a lost link), A must avoid it.
    """
    z = 6.0
    p = np.array([0.0, 0.0, z])
    b_out = np.array([0.0, 8.0, z])
    a_home = np.array([6.0, 0.0, 0.0])
    a_up = a_home + [0, 0, z]
    b_home = np.zeros(3)
    tb = [0.0, 5.0, 8.0, 13.0, 19.0, 24.0, 29.0]
    pb = [b_home, p, p, b_out, b_out, p, b_home]
    ta = [0.0, 5.0, 10.0, 15.0, 17.0, 22.0, 27.0]
    pa = [a_home, a_up, a_up, p, p, a_up, a_home]
    white = LightProgram(np.array([0.0]), np.array([[255, 255, 255]]), np.array([False]))
    drones = (
        Drone(0, (0.0, 0.0, 0.0), Trajectory(np.array(tb), np.array(pb), np.zeros((7, 3))), white),
        Drone(1, (6.0, 0.0, 0.0), Trajectory(np.array(ta), np.array(pa), np.zeros((7, 3))), white),
    )
    return Show(drones, title="crossing")
