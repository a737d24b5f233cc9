"""Ground-station setpoint loop: achieved rate and period for 30 / 100 / 250 vehicles with online ORCA.

Each run starts ``bench/gcs_echo.py`` (a light MAVLink 2 echo: N kinematic vehicles in one process,
real UDP on 127.0.0.1), then flies a grid show with the real ``gcs`` flight loop on the wall clock:
pre-flight, GUIDED, arm, takeoff, SET_POSITION_TARGET_LOCAL_NED + LED_CONTROL to every vehicle each
tick with one ORCA 3D step over the whole fleet, landing. Prints one line per fleet size.

    nice .venv/bin/python bench/gcs_loop.py --drones 30 100 250 --rate-hz 10
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.flightdata import FlightConfig  # noqa: E402
from gcs.links import LinkConfig  # noqa: E402
from gcs.preflight import PreflightConfig  # noqa: E402
from gcs.session import Outputs, fly_show  # noqa: E402
from shows.model import Drone, LightProgram, Show, Trajectory  # noqa: E402


def grid_show(n: int, move_m: float = 5.0) -> Show:
    """N drones on the echo's 3 m grid: up to 6 m (checkerboard +3.5 m), slide +y and back, land."""
    cols = math.ceil(math.sqrt(n))
    drones = []
    for i in range(n):
        north, east = (i // cols) * 3.0, (i % cols) * 3.0
        home = np.array([east, north, 0.0])
        up = home + [0, 0, 6.0 + 3.5 * (((i // cols) + (i % cols)) % 2)]
        out = up + [0, move_m, 0]
        t = np.array([0.0, 8.0, 14.0, 16.0, 22.0, 30.0])  # vertical peak 1.78 m/s (envelope 2)
        pos = np.array([home, up, out, out, up, home])
        lights = LightProgram(np.array([0.0, 8.0, 16.0]), np.array([[0, 0, 255], [255, 0, 0], [0, 255, 0]]),
                              np.array([False, True, False]))
        drones.append(Drone(i, (east, north, 0.0), Trajectory(t, pos, np.zeros((6, 3))), lights))
    return Show(tuple(drones), title=f"bench grid {n}")


def run(n: int, rate_hz: float, base_port: int) -> dict:
    """One measured flight of n echo vehicles."""
    echo = subprocess.Popen([sys.executable, str(ROOT / "bench" / "gcs_echo.py"), "--drones", str(n),
                             "--base-port", str(base_port)], stdout=subprocess.PIPE, text=True)
    try:
        assert echo.stdout is not None
        echo.stdout.readline()
        show = grid_show(n)
        t0 = time.monotonic()
        out = fly_show(show, [("127.0.0.1", base_port + i) for i in range(n)], None,
                       FlightConfig(rate_hz=rate_hz), PreflightConfig(connect_timeout_s=20.0), LinkConfig(), Outputs())
        rep = out.report or {}
        rep["wall_s"] = time.monotonic() - t0
        return rep
    finally:
        echo.terminate()
        echo.wait(10)
        if echo.stdout is not None:
            echo.stdout.close()


def main() -> int:
    """Print achieved setpoint rate and period per fleet size."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--drones", type=int, nargs="+", default=[30, 100, 250])
    p.add_argument("--rate-hz", type=float, default=FlightConfig.rate_hz)
    p.add_argument("--base-port", type=int, default=24550)
    args = p.parse_args()
    print(f"# gcs setpoint loop vs bench/gcs_echo.py, wall clock, target {args.rate_hz:g} Hz, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}")
    print(f"{'N':>4} {'achieved Hz':>11} {'period mean ms':>14} {'p99 ms':>7} {'max ms':>7} {'tick mean ms':>12} "
          f"{'tick p99 ms':>11} {'setpoints/s':>11} {'overruns':>8} {'landed':>6}")
    for n in args.drones:
        r = run(n, args.rate_hz, args.base_port)
        lp = r.get("loop", {})
        sps = lp.get("setpoints_sent", 0) / max(r.get("duration_s", 1.0), 1e-9)
        print(f"{n:>4} {lp.get('rate_hz_show', 0):>11.2f} {lp.get('period_ms_wall_mean', 0):>14.2f} "
              f"{lp.get('period_ms_wall_p99', 0):>7.2f} {lp.get('period_ms_wall_max', 0):>7.2f} "
              f"{lp.get('tick_ms_mean', 0):>12.2f} {lp.get('tick_ms_p99', 0):>11.2f} {sps:>11.0f} "
              f"{lp.get('overruns', 0):>8} {str(r.get('landed')):>6}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
