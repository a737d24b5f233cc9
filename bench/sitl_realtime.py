"""Real-time factor of the SITL fleet: 30 / 100 / 200 hovering vehicles, telemetry at 10 and 20 Hz.

Each vehicle is taken off over MAVLink (GUIDED, arm, NAV_TAKEOFF 5 m) and hovers; physics and
controller run at 100 Hz; every vehicle streams its telemetry to one GCS socket in this process,
which receives and counts it (as a GCS would). The fleet runs as fast as it can (``--speedup 0``)
on 2 worker processes; the real-time factor is simulated time / wall time of the slowest worker
(>= 1 means the fleet can run in real time). Run:

    nice .venv/bin/python bench/sitl_realtime.py [--sizes 30 100 200] [--rates 10 20] [--sim-s 20]
        [--control-hz 100 50]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import socket
import sys
import threading
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sitl.config import SimConfig, VehicleConfig  # noqa: E402
from sitl.fleet import Fleet, FleetConfig  # noqa: E402
from tests.ports import free_udp_base  # noqa: E402


class _To:
    def __init__(self, sock: socket.socket) -> None:
        self.sock, self.addr = sock, ("127.0.0.1", 0)

    def write(self, b: bytes) -> None:
        self.sock.sendto(b, self.addr)


def _count_frames(data: bytes) -> int:
    """MAVLink 2 frames in one datagram (the vehicles pack several per datagram)."""
    i = n = 0
    while i + 3 <= len(data) and data[i] == 0xFD:
        i += 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        n += 1
    return n


def run_once(n: int, hz: float, sim_s: float, workers: int, control_hz: float = 100.0) -> dict:
    """Run one fleet; returns the real-time factor and what the GCS socket received."""
    base = free_udp_base(n)
    cfg = FleetConfig(drones=n, base_port=base, speedup=0.0, workers=workers, duration_s=sim_s,
                      vehicle=dataclasses.replace(VehicleConfig(), telemetry_hz=hz),
                      sim=dataclasses.replace(SimConfig(), control_hz=control_hz))
    fleet = Fleet(cfg)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:  # root may exceed net.core.rmem_max, so the GCS side drops nothing
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUFFORCE, 1 << 24)
    except (OSError, AttributeError):
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    out = _To(sock)
    gcs = mavlink.MAVLink(out, 255, 190)
    got = {"datagrams": 0, "bytes": 0, "frames": 0}
    stop = threading.Event()

    def receive() -> None:
        while not stop.is_set():
            try:
                data = sock.recv(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            got["datagrams"] += 1
            got["bytes"] += len(data)
            got["frames"] += _count_frames(data)

    rx = threading.Thread(target=receive, daemon=True)
    t_start = time.monotonic()
    fleet.start()
    rx.start()
    for i in range(n):
        out.addr = ("127.0.0.1", base + i)
        gcs.heartbeat_send(6, 8, 0, 0, 0)
        gcs.command_long_send(i + 1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
        gcs.command_long_send(i + 1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs.command_long_send(i + 1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 5.0)
    while fleet.poll(0.1):
        pass
    fleet.shutdown()
    stop.set()
    rx.join(1.0)
    sock.close()
    wall = max(w.wall_s for w in fleet.workers)
    rows = fleet.latest_states()
    airborne = sum(1 for r in rows if r[3] and r[1][2] > 4.0)
    return {"airborne": airborne, "n": n, "hz": hz, "rtf": fleet.realtime_factor(), "sim_s": min(w.sim_time_s for w in fleet.workers),
            "wall_s": wall, "msgs_per_sim_s": got["frames"] / max(sim_s, 1e-9),
            "datagrams_per_sim_s": got["datagrams"] / max(sim_s, 1e-9),
            "startup_s": time.monotonic() - t_start - wall, "failed": len(fleet.failed)}


def main(argv: list[str] | None = None) -> int:
    """Print the real-time factor for each fleet size and telemetry rate."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 200])
    ap.add_argument("--rates", type=float, nargs="+", default=[10.0, 20.0])
    ap.add_argument("--sim-s", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--control-hz", type=float, nargs="+", default=[100.0],
                    help="flight-controller rates to try (JSBSim stays at 100 Hz)")
    args = ap.parse_args(argv)
    print(f"cpu cores: {os.cpu_count()}, workers: {args.workers}, load average before: "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'vehicles':>8} {'ctrl Hz':>7} {'telem Hz':>8} {'RTF':>6} {'sim s':>6} {'wall s':>7} {'GCS msgs/sim s':>15} "
          f"{'per vehicle':>11} {'datagrams/sim s':>15} {'airborne':>8} {'failed':>6}")
    for n in args.sizes:
        for hz, ctrl in ((h, c) for c in args.control_hz for h in args.rates):
            r = run_once(n, hz, args.sim_s, args.workers, ctrl)
            print(f"{r['n']:>8} {ctrl:>7.0f} {r['hz']:>8.0f} {r['rtf']:>6.2f} {r['sim_s']:>6.1f} {r['wall_s']:>7.1f} "
                  f"{r['msgs_per_sim_s']:>15.0f} {r['msgs_per_sim_s'] / n:>11.1f} {r['datagrams_per_sim_s']:>15.0f} "
                  f"{r['airborne']:>8} {r['failed']:>6}",
                  flush=True)
    print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
