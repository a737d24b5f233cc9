"""Per-drone CSV exports: Drone Show Software's processed layout (``dss``) and Skybrush Studio's CSV
layout (``skybrush-csv``, which DSS's standard import and other tools read).

Both write one file per drone, ``Drone <id+1>.csv`` (1-based like MAVLink system ids and DSS's
position ids), into a folder that is written whole beside its target and swapped in.

**dss** (DSS ``shapes/swarm/processed``), sampled every 50 ms (20 Hz) from t = 0 up to and including the
end of the show, columns ``t,px,py,pz,vx,vy,vz,ax,ay,az,yaw,mode,ledr,ledg,ledb``: positions, velocities
and accelerations in **NED** metres relative to the show origin, north and east true (the show frame's
heading applied), yaw 0 (the show keeps yaw fixed), ``mode`` DSS's trajectory state codes
(:data:`DSS_MODES`), LED colour as 0..255 integers.

**skybrush-csv** (as Skybrush Studio's CSV export writes each file): the header
``Time [msec],x [m],y [m],z [m],Red,Green,Blue``, then one line per sample ``t_ms,x,y,z,R,G,B`` (integer
milliseconds, metres rounded to 1 mm, colour 0..255), lines joined by ``\\n`` with no newline after the
last. Coordinates: Skybrush's local show frame at orientation 0° — x north, y west, z up, metres from
the show origin — the frame DSS's import assumes (it turns x, y, z into NED as x, -y, -z).
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .io import replace_dir
from .model import Drone, Show

CSV_COLUMNS = ("t", "px", "py", "pz", "vx", "vy", "vz", "ax", "ay", "az", "yaw", "mode", "ledr", "ledg", "ledb")
#: DSS sampling step.
CSV_DT_S = 0.05
#: DSS trajectory state codes (``src/constants.py``, ``TrajectoryState``) used per phase of the show.
MODE_TAKEOFF, MODE_SHOW, MODE_RETURN, MODE_LANDING = 10, 70, 90, 100
DSS_MODES = {"takeoff": MODE_TAKEOFF, "show": MODE_SHOW, "return": MODE_RETURN, "landing": MODE_LANDING}
#: The files an export writes into its folder (and the only ones it will replace there).
CSV_NAME = re.compile(r"Drone [1-9][0-9]*\.csv")
#: Skybrush Studio's CSV header.
SKYBRUSH_CSV_HEADER = ("Time [msec]", "x [m]", "y [m]", "z [m]", "Red", "Green", "Blue")
#: Default sample rate of the Skybrush CSV (Studio's own default is 4 per second; 10 keeps a DSS
#: re-interpolation within centimetres of the show).
SKYBRUSH_CSV_FPS = 10.0


def enu_to_ned(a: np.ndarray) -> np.ndarray:
    """(…, 3) ENU vectors to NED."""
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


def show_to_true_enu(a: np.ndarray, heading_deg: float) -> np.ndarray:
    """(…, 3) show-frame vectors (x right, y at ``heading_deg`` from true north, z up) to true ENU."""
    h = math.radians(heading_deg)
    c, s = math.cos(h), math.sin(h)
    x, y = a[..., 0], a[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y, a[..., 2]], axis=-1)


def sample_times(duration_s: float, dt_s: float) -> np.ndarray:
    """0, dt, 2 dt, … and the end of the show itself (the last sample is always the end)."""
    n = int(np.floor(duration_s / dt_s + 1e-9)) + 1
    t = np.arange(n) * dt_s
    if duration_s - t[-1] > 1e-9:
        t = np.append(t, duration_s)
    return t


def _phases(show: Show) -> tuple[float, float, float]:
    """End of takeoff, start of the return over the landing grid, start of the final descent (s)."""
    raw = show.meta.get("segments_s")
    seg: dict = raw if isinstance(raw, dict) else {}
    takeoff_end = float(seg["takeoff"][1]) if "takeoff" in seg else 0.0
    ret = float(seg["landing"][0]) if "landing" in seg else show.duration_s
    descent = ret
    trans = show.meta.get("transitions")
    if isinstance(trans, list) and trans and isinstance(trans[-1], dict) and trans[-1].get("to") == "landing grid":
        descent = ret + float(trans[-1].get("duration_s", 0.0))
    return takeoff_end, ret, descent


def dss_modes(show: Show, t: np.ndarray) -> np.ndarray:
    """(T,) DSS trajectory state of each sample: takeoff 10, show 70, return over the grid 90, landing 100."""
    takeoff_end, ret, descent = _phases(show)
    mode = np.full(len(t), MODE_SHOW, dtype=int)
    mode[t < takeoff_end] = MODE_TAKEOFF
    mode[t >= ret] = MODE_RETURN
    mode[t >= descent] = MODE_LANDING
    return mode


def drone_csv_text(show: Show, drone: Drone, dt_s: float = CSV_DT_S) -> str:
    """The DSS processed CSV text of one drone."""
    t = sample_times(show.duration_s, dt_s)
    pos, vel, acc = drone.trajectory.sample(t)
    rgb = np.clip(np.round(drone.lights.sample(t)), 0, 255).astype(int)
    mode = dss_modes(show, t)
    h = show.frame.heading_deg
    p, v, a = (enu_to_ned(show_to_true_enu(x, h)) + 0.0 for x in (pos, vel, acc))  # + 0.0: no "-0.0000"
    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    for k in range(len(t)):
        buf.write(
            f"{t[k]:.3f},{p[k, 0]:.4f},{p[k, 1]:.4f},{p[k, 2]:.4f},"
            f"{v[k, 0]:.4f},{v[k, 1]:.4f},{v[k, 2]:.4f},{a[k, 0]:.4f},{a[k, 1]:.4f},{a[k, 2]:.4f},"
            f"0.0,{mode[k]},{rgb[k, 0]},{rgb[k, 1]},{rgb[k, 2]}\n"
        )
    return buf.getvalue()


def skybrush_csv_text(show: Show, drone: Drone, fps: float = SKYBRUSH_CSV_FPS) -> str:
    """The Skybrush Studio CSV text of one drone (x north, y west, z up; see the module docstring)."""
    t = sample_times(show.duration_s, 1.0 / fps)
    pos, _, _ = drone.trajectory.sample(t)
    enu = show_to_true_enu(pos, show.frame.heading_deg)
    nwu = np.stack([enu[:, 1], -enu[:, 0], enu[:, 2]], axis=1)
    rgb = np.clip(np.round(drone.lights.sample(t)), 0, 255).astype(int)
    ms = np.round(t * 1000).astype(np.int64)
    lines = [",".join(SKYBRUSH_CSV_HEADER)]
    for k in range(len(t)):
        x, y, z = (round(float(c), 3) + 0.0 for c in nwu[k])  # + 0.0: no "-0.0"
        lines.append(f"{ms[k]},{x},{y},{z},{rgb[k, 0]},{rgb[k, 1]},{rgb[k, 2]}")
    return "\n".join(lines)


def csv_files(show: Show, dt_s: float = CSV_DT_S) -> Iterator[tuple[str, bytes]]:
    """(file name, DSS CSV bytes) of every drone, made one at a time."""
    for drone in show.drones:
        yield f"Drone {drone.id + 1}.csv", drone_csv_text(show, drone, dt_s).encode("ascii")


def skybrush_csv_files(show: Show, fps: float = SKYBRUSH_CSV_FPS) -> Iterator[tuple[str, bytes]]:
    """(file name, Skybrush CSV bytes) of every drone, made one at a time."""
    for drone in show.drones:
        yield f"Drone {drone.id + 1}.csv", skybrush_csv_text(show, drone, fps).encode("ascii")


def write_csv_dir(show: Show, folder: str | Path, dt_s: float = CSV_DT_S) -> list[Path]:
    """Make folder hold one DSS CSV per drone and nothing else, all at once (written beside it, then
    swapped in; a folder holding files other than ``Drone <n>.csv`` is refused); returns the paths."""
    folder = Path(folder)
    replace_dir(folder, csv_files(show, dt_s), CSV_NAME)
    return [folder / f"Drone {d.id + 1}.csv" for d in show.drones]


def write_skybrush_csv_dir(show: Show, folder: str | Path, fps: float = SKYBRUSH_CSV_FPS) -> list[Path]:
    """Make folder hold one Skybrush Studio CSV per drone and nothing else, all at once (as
    :func:`write_csv_dir`); returns the paths."""
    folder = Path(folder)
    replace_dir(folder, skybrush_csv_files(show, fps), CSV_NAME)
    return [folder / f"Drone {d.id + 1}.csv" for d in show.drones]
