"""Tracking of one SITL vehicle, flown over real MAVLink/UDP: 10 m step, 3 m/s ramp, 60 s hover drift.

Each test runs without wind and with a 5 m/s wind from the west plus JSBSim's Dryden turbulence
(severity 3) scaled to that wind. Errors are of the TRUE position (JSBSim) against the continuous
setpoint, which the GCS side samples at 20 Hz (position + velocity feed-forward). Run:

    nice .venv/bin/python bench/sitl_tracking.py [--png docs/sitl_tracking.png]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import socket
import sys
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from shows.io import write_atomic  # noqa: E402
from shows.plots import figure_png  # noqa: E402
from sitl.config import SimConfig, VehicleConfig  # noqa: E402
from sitl.world import VehicleSpec, World  # noqa: E402

ALT_M = 10.0
#: Dryden severity used with the 5 m/s wind (3: light to moderate)
TURBULENCE = 3
POS_ONLY = 0b110111111000
POS_VEL = 0b110111000000


class _W:
    def __init__(self, sock: socket.socket, addr: tuple[str, int]) -> None:
        self.sock, self.addr = sock, addr

    def write(self, b: bytes) -> None:
        self.sock.sendto(b, self.addr)


class Rig:
    """One vehicle in a World and a GCS socket streaming setpoints at 20 Hz."""

    def __init__(self, wind_m_s: float, port: int, control_hz: float = 100.0, gps_noise_m: float = 0.0) -> None:
        cfg = dataclasses.replace(VehicleConfig(), wind_speed_m_s=wind_m_s, wind_dir_deg=270.0,
                                  turbulence_severity=TURBULENCE if wind_m_s > 0 else 0, gps_noise_m=gps_noise_m)
        self.world = World([VehicleSpec(0, 1, port, (0.0, 0.0))], vehicle_cfg=cfg,
                           sim=dataclasses.replace(SimConfig(), control_hz=control_hz))
        self.v = self.world.vehicles[1]
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(_W(self.sock, ("127.0.0.1", port)), 255, 190)

    def drain(self) -> None:
        while True:
            try:
                self.sock.recvfrom(65535)
            except BlockingIOError:
                return

    def takeoff(self) -> None:
        m = self.mav
        m.heartbeat_send(6, 8, 0, 0, 0)
        m.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
        m.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        m.command_long_send(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, ALT_M)
        self.run(lambda t: ((0.0, 0.0, -ALT_M), (0.0, 0.0, 0.0)), 20.0)

    def run(self, setpoint, seconds: float) -> np.ndarray:
        """Stream setpoint(t) -> (pos, vel) at 20 Hz; returns rows (t, target xyz, true xyz)."""
        rows = []
        t0 = self.world.time_s
        for _ in range(int(round(seconds / 0.05))):
            t = self.world.time_s - t0
            pos, vel = setpoint(t)
            self.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_VEL,
                                                        *pos, *vel, 0, 0, 0, 0, 0)
            for _ in range(max(1, int(round(0.05 / self.world.dt_s)))):
                self.world.step()
                ts = self.world.time_s - t0
                ideal, _ = setpoint(ts)  # error against the continuous setpoint, not the 20 Hz samples
                rows.append((ts, *ideal, *self.v.true_pos_ned_m()))
            self.drain()
        return np.array(rows)

    def close(self) -> None:
        self.sock.close()
        self.world.close()


def step_test(rig: Rig) -> tuple[dict, np.ndarray]:
    """10 m step north (position only, no feed-forward)."""
    target = (10.0, 0.0, -ALT_M)
    rows = rig.run(lambda t: (target, (0.0, 0.0, 0.0)), 15.0)
    t, x = rows[:, 0], rows[:, 4]
    rise = t[np.argmax(x >= 9.0)] - t[np.argmax(x >= 1.0)]
    err = np.linalg.norm(rows[:, 4:7] - np.array(target), axis=1)
    outside = np.nonzero(err > 0.2)[0]
    settle = t[outside[-1] + 1] if len(outside) and outside[-1] + 1 < len(t) else math.nan
    return {"rise_10_90_s": rise, "overshoot_m": max(0.0, x.max() - 10.0), "settle_0.2m_s": settle,
            "final_err_m": float(err[-100:].mean())}, rows


def ramp_test(rig: Rig) -> tuple[dict, np.ndarray]:
    """3 m/s ramp east with velocity feed-forward, after a 10 m step settled (starts at x = 10)."""
    speed, length_s = 3.0, 10.0

    def sp(t: float):
        s = min(t, length_s)
        return (10.0, speed * s, -ALT_M), (0.0, speed if t < length_s else 0.0, 0.0)

    rows = rig.run(sp, length_s + 6.0)
    t = rows[:, 0]
    err = np.linalg.norm(rows[:, 1:4] - rows[:, 4:7], axis=1)
    steady = (t > 3.0) & (t < length_s)
    return {"ramp_start_peak_m": float(err[t < 3.0].max()),
            "ramp_max_err_m": float(err[steady].max()), "ramp_rms_err_m": float(np.sqrt((err[steady] ** 2).mean())),
            "stop_overshoot_m": float(max(0.0, rows[:, 5].max() - speed * length_s))}, rows


def hover_test(rig: Rig) -> tuple[dict, np.ndarray]:
    """60 s hover at a fixed setpoint."""
    target = (10.0, 30.0, -ALT_M)
    rig.run(lambda t: (target, (0.0, 0.0, 0.0)), 5.0)
    rows = rig.run(lambda t: (target, (0.0, 0.0, 0.0)), 60.0)
    d = rows[:, 4:7] - np.array(target)
    horiz = np.hypot(d[:, 0], d[:, 1])
    return {"hover_max_xy_m": float(horiz.max()), "hover_rms_xy_m": float(np.sqrt((horiz**2).mean())),
            "hover_max_z_m": float(np.abs(d[:, 2]).max()),
            "hover_mean_offset_m": float(np.hypot(d[:, 0].mean(), d[:, 1].mean()))}, rows


def main(argv: list[str] | None = None) -> int:
    """Run the three tests with and without wind; print a table (and a PNG with --png)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--png", type=Path, help="write step/ramp/hover plots here")
    ap.add_argument("--control-hz", type=float, default=100.0, help="flight-controller rate (JSBSim: 100 Hz)")
    ap.add_argument("--gps-noise", type=float, default=0.0, help="GPS noise, 1 sigma metres (0: perfect estimate)")
    args = ap.parse_args(argv)
    results, traces = {}, {}
    for wind in (0.0, 5.0):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        rig = Rig(wind, port, args.control_hz, args.gps_noise)
        try:
            rig.takeoff()
            r1, s_rows = step_test(rig)
            r2, r_rows = ramp_test(rig)
            r3, h_rows = hover_test(rig)
        finally:
            rig.close()
        results[wind] = {**r1, **r2, **r3}
        traces[wind] = (s_rows, r_rows, h_rows)
    keys = list(results[0.0])
    print(f"controller {args.control_hz:g} Hz, JSBSim 100 Hz, GPS noise {args.gps_noise:g} m")
    print(f"{'metric':<22}{'no wind':>12}{'5 m/s wind':>14}")
    for k in keys:
        print(f"{k:<22}{results[0.0][k]:>12.3f}{results[5.0][k]:>14.3f}")
    if args.png:
        _plot(traces, args.png)
        print(f"wrote {args.png}")
    return 0


def _plot(traces: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for wind, (s_rows, r_rows, h_rows) in traces.items():
        ls = "-" if wind == 0 else "--"
        lab = "no wind" if wind == 0 else f"5 m/s wind + turbulence {TURBULENCE}"
        ax[0].plot(s_rows[:, 0], s_rows[:, 4], ls, label=f"north, {lab}")
        err = np.linalg.norm(r_rows[:, 1:4] - r_rows[:, 4:7], axis=1)
        ax[1].plot(r_rows[:, 0], err, ls, label=lab)
        ax[2].plot(h_rows[:, 5] - 30.0, h_rows[:, 4] - 10.0, ls, lw=0.8, label=lab)
    ax[0].plot(s_rows[:, 0], s_rows[:, 1], "k:", label="setpoint")
    ax[0].set(title="10 m step (position only)", xlabel="t [s]", ylabel="north [m]")
    ax[1].set(title="3 m/s ramp east, pos + vel feed-forward", xlabel="t [s]", ylabel="|error| [m]")
    ax[2].set(title="60 s hover: true position - setpoint", xlabel="east [m]", ylabel="north [m]")
    ax[2].set_aspect("equal", adjustable="datalim")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    write_atomic(path, figure_png(fig, dpi=90))


if __name__ == "__main__":
    raise SystemExit(main())
