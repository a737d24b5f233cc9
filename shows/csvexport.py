"""Per-drone CSV export in the column layout of Drone Show Software (DSS / mavsdk_drone_show).

One file per drone, ``Drone <id+1>.csv`` (1-based like MAVLink system ids), sampled every 50 ms
(20 Hz) from t = 0 to the end of the show, columns ``t,px,py,pz,vx,vy,vz,ax,ay,az,yaw,mode,ledr,ledg,ledb``:
positions/velocities/accelerations in **NED** (north, east, down) metres relative to the show origin,
yaw in degrees (0: the show keeps yaw fixed), mode a DSS-style phase code (0 ground, 10 takeoff,
70 show, 90 landing) and LED colour as 0..255 integers.
"""

from __future__ import annotations

import io
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .io import replace_dir
from .model import Drone, Show

CSV_COLUMNS = ("t", "px", "py", "pz", "vx", "vy", "vz", "ax", "ay", "az", "yaw", "mode", "ledr", "ledg", "ledb")
#: DSS sampling step.
CSV_DT_S = 0.05
MODE_GROUND, MODE_TAKEOFF, MODE_SHOW, MODE_LANDING = 0, 10, 70, 90
#: The files an export writes into its folder (and the only ones it will replace there).
CSV_NAME = re.compile(r"Drone [1-9][0-9]*\.csv")


def enu_to_ned(a: np.ndarray) -> np.ndarray:
    """(…, 3) ENU vectors to NED."""
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


def _modes(show: Show, t: np.ndarray, pos_enu: np.ndarray) -> np.ndarray:
    mode = np.full(len(t), MODE_SHOW, dtype=int)
    seg = show.meta.get("segments_s", {}) if isinstance(show.meta.get("segments_s"), dict) else {}
    if "takeoff" in seg:
        mode[t < seg["takeoff"][1]] = MODE_TAKEOFF
    if "landing" in seg:
        mode[t >= seg["landing"][0]] = MODE_LANDING
    mode[pos_enu[:, 2] < 0.05] = MODE_GROUND
    return mode


def drone_csv_text(show: Show, drone: Drone, dt_s: float = CSV_DT_S) -> str:
    """The CSV text of one drone."""
    n = int(np.floor(show.duration_s / dt_s + 1e-9)) + 1
    t = np.arange(n) * dt_s
    pos, vel, acc = drone.trajectory.sample(t)
    rgb = np.clip(np.round(drone.lights.sample(t)), 0, 255).astype(int)
    mode = _modes(show, t, pos)
    p, v, a = enu_to_ned(pos) + 0.0, enu_to_ned(vel) + 0.0, enu_to_ned(acc) + 0.0  # + 0.0: no "-0.0000"
    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    for k in range(n):
        buf.write(
            f"{t[k]:.2f},{p[k, 0]:.4f},{p[k, 1]:.4f},{p[k, 2]:.4f},"
            f"{v[k, 0]:.4f},{v[k, 1]:.4f},{v[k, 2]:.4f},{a[k, 0]:.4f},{a[k, 1]:.4f},{a[k, 2]:.4f},"
            f"0.0,{mode[k]},{rgb[k, 0]},{rgb[k, 1]},{rgb[k, 2]}\n"
        )
    return buf.getvalue()


def csv_files(show: Show, dt_s: float = CSV_DT_S) -> Iterator[tuple[str, bytes]]:
    """(file name, CSV bytes) of every drone, made one at a time."""
    for drone in show.drones:
        yield f"Drone {drone.id + 1}.csv", drone_csv_text(show, drone, dt_s).encode("ascii")


def write_csv_dir(show: Show, folder: str | Path, dt_s: float = CSV_DT_S) -> list[Path]:
    """Make folder hold one CSV per drone and nothing else, all at once (written beside it, then swapped
    in; a folder holding files other than ``Drone <n>.csv`` is refused); returns the paths."""
    folder = Path(folder)
    replace_dir(folder, csv_files(show, dt_s), CSV_NAME)
    return [folder / f"Drone {d.id + 1}.csv" for d in show.drones]
