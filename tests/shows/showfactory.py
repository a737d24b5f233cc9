"""Small hand-built shows for the show tests (no planner involved)."""

from __future__ import annotations

import numpy as np

from shows.model import Drone, Formation, Frame, LightProgram, SafetyEnvelope, Show, Trajectory


def rest_move(t0: float, t1: float, p0, p1) -> tuple[list, list, list]:
    """Keyframes of a smooth rest-to-rest move (cubic, zero end velocities) from p0 at t0 to p1 at t1."""
    return [t0, t1], [list(p0), list(p1)], [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]


def drone(i: int, times: list, pos: list, vel: list, lights: LightProgram | None = None) -> Drone:
    """A drone from keyframe lists; default lights: black, fade to red at the end."""
    lights = lights or LightProgram([0.0, times[-1]], [[0, 0, 0], [255, 0, 0]], [False, True])
    return Drone(id=i, home_m=tuple(pos[0][:2]) + (0.0,), trajectory=Trajectory(times, pos, vel), lights=lights)


def golden_show() -> Show:
    """The version-1 golden show: 3 drones, one formation, a geodetic origin, lights with a fade and a jump."""
    drones = []
    for i in range(3):
        x = 3.0 * i
        times = [0.0, 7.0, 14.5, 22.0, 30.0]
        pos = [[x, 0.0, 0.0], [x, 0.0, 8.0], [x + 1.5, 2.0, 12.0], [x, 0.0, 8.0], [x, 0.0, 0.0]]
        vel = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        lights = LightProgram([0.0, 7.0, 14.5, 22.0, 30.0],
                              [[0, 0, 0], [60, 60, 60], [255, 0, 0], [255, 0, 0], [0, 0, 0]],
                              [False, True, True, False, True])
        drones.append(Drone(id=i, home_m=(x, 0.0, 0.0), trajectory=Trajectory(times, pos, vel), lights=lights))
    formation = Formation(word="heart", prompt="A red heart shape", colour="red", colour_rgb=(255, 0, 0),
                          scorer="openclip:local-dir:tiny", score=0.3125,
                          contour=np.array([[0.1, 0.2], [0.5, 0.9], [0.9, 0.2]]), t_start_s=14.5, t_end_s=22.0)
    return Show(drones=tuple(drones), formations=(formation,), safety=SafetyEnvelope(),
                frame=Frame(origin_lat_deg=47.3977, origin_lon_deg=8.5456, origin_alt_m=488.0, heading_deg=15.0),
                title="golden v1", meta={"note": "hand-built golden file", "segments_s": {"takeoff": [0.0, 7.0],
                                         "show": [7.0, 22.0], "landing": [22.0, 30.0]}})


def crossing_show(offset_m: float = 1.0, speed_m_s: float = 1.5, altitude_m: float = 10.0) -> Show:
    """Two drones flying head-on along x at a constant speed, offset_m apart in y and z = altitude_m;
    closest approach offset_m at t = 10 s, which is between keyframes (every 3 s) and samples."""
    half = speed_m_s * 10.0
    times = np.arange(0.0, 20.01, 3.0).tolist() + [20.0]
    times = sorted(set(times))
    drones = []
    for i, (sx, sy) in enumerate(((-half, 0.0), (half, offset_m))):
        vx = speed_m_s if sx < 0 else -speed_m_s
        pos = [[sx + vx * t, sy, altitude_m] for t in times]
        vel = [[vx, 0.0, 0.0] for _ in times]
        drones.append(drone(i, times, pos, vel))
    return Show(drones=tuple(drones))


if __name__ == "__main__":
    # Rewrites the tracked golden file from golden_show(): only for a deliberate format change, reviewed in the diff
    from pathlib import Path

    from shows.io import show_to_json

    golden = Path(__file__).parent / "golden" / "show_v1.json"
    golden.write_text(show_to_json(golden_show()), encoding="utf-8")
    print(f"wrote {golden}")
