"""A light MAVLink 2 vehicle echo for ground-station benchmarks: N kinematic 'vehicles' in one process.

Not a simulator: each vehicle jumps to the last position setpoint it was sent, takes off and lands in
one second, ACKs every command, and streams HEARTBEAT, SYS_STATUS, HOME_POSITION, EXTENDED_SYS_STATE
and LOCAL_POSITION_NED like ArduPilot Copter, so ``gcs`` can fly hundreds of them where JSBSim cannot
run that many on two cores. Usage: ``python bench/gcs_echo.py --drones 250 --base-port 24550``.
"""

from __future__ import annotations

import argparse
import math
import selectors
import signal
import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink


class _Out:
    def __init__(self, v: EchoVehicle) -> None:
        self.v = v

    def write(self, buf: bytes) -> None:
        if self.v.peer is not None:
            try:
                self.v.sock.sendto(buf, self.v.peer)
            except OSError:
                pass


class EchoVehicle:
    """One echo vehicle on 127.0.0.1:port, system id sysid, home (north, east) on a 3 m grid."""

    def __init__(self, sysid: int, port: int, home_ne_m: tuple[float, float]) -> None:
        self.sysid = sysid
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.peer: tuple[str, int] | None = None
        self.mav = mavlink.MAVLink(_Out(self), srcSystem=sysid, srcComponent=1)
        self.mav.robust_parsing = True
        self.home = home_ne_m
        self.pos = [0.0, 0.0, 0.0]
        self.vel = [0.0, 0.0, 0.0]
        self.armed, self.mode, self.landed = False, 0, 1
        self.land_at = math.inf

    def handle(self, now: float) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, OSError):
                return
            self.peer = addr
            for m in self.mav.parse_buffer(data) or []:
                t = m.get_type()
                if t == "SET_POSITION_TARGET_LOCAL_NED" and self.armed and self.landed == 2:
                    self.pos, self.vel = [m.x, m.y, m.z], [m.vx, m.vy, m.vz]
                elif t == "COMMAND_LONG":
                    self.command(m, now)
                elif t == "LED_CONTROL":
                    pass

    def command(self, m: object, now: float) -> None:
        c = m.command  # type: ignore[attr-defined]
        ok = True
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = m.param1 > 0.5  # type: ignore[attr-defined]
        elif c == mavlink.MAV_CMD_DO_SET_MODE:
            self.mode = int(m.param2)  # type: ignore[attr-defined]
            if self.mode == 9 and self.landed != 1:
                self.landed, self.land_at = 4, now + 1.0
        elif c == mavlink.MAV_CMD_NAV_TAKEOFF:
            ok = self.armed and self.landed == 1
            if ok:
                self.pos, self.landed = [0.0, 0.0, -float(m.param7)], 2  # type: ignore[attr-defined]
        self.mav.command_ack_send(c, 0 if ok else 4, 0, 0, m.get_srcSystem(), m.get_srcComponent())  # type: ignore[attr-defined]

    def slow(self, now: float) -> None:
        if self.landed == 4 and now >= self.land_at:
            self.pos, self.vel, self.landed, self.armed = [self.pos[0], self.pos[1], 0.0], [0.0] * 3, 1, False
        base = 1 | (128 if self.armed else 0)
        self.mav.heartbeat_send(2, 3, base, self.mode, 4 if self.armed else 3)
        self.mav.sys_status_send(0, 1 << 28, 1 << 28, 0, 16000, 0, 95, 0, 0, 0, 0, 0, 0)
        lat = -35.363262 + math.degrees(self.home[0] / 6378137.0)
        lon = 149.165237 + math.degrees(self.home[1] / (6378137.0 * math.cos(math.radians(-35.363262))))
        self.mav.home_position_send(int(lat * 1e7), int(lon * 1e7), 584000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
        self.mav.extended_sys_state_send(0, self.landed)
        self.mav.gps_raw_int_send(0, 3, int(lat * 1e7), int(lon * 1e7), 584000, 80, 120, 0, 0, 12)

    def fast(self, now: float, boot: float) -> None:
        self.mav.local_position_ned_send(int((now - boot) * 1000), *self.pos, *self.vel)


def main(argv: list[str] | None = None) -> int:
    """Run the echo until SIGTERM/SIGINT."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--drones", type=int, default=30)
    p.add_argument("--base-port", type=int, default=24550)
    p.add_argument("--telemetry-hz", type=float, default=10.0)
    args = p.parse_args(argv)
    cols = math.ceil(math.sqrt(args.drones))
    vs = [EchoVehicle(i + 1, args.base_port + i, ((i // cols) * 3.0, (i % cols) * 3.0)) for i in range(args.drones)]
    sel = selectors.DefaultSelector()
    for v in vs:
        sel.register(v.sock, selectors.EVENT_READ, v)
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__("now", True))
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__("now", True))
    boot = time.monotonic()
    next_fast, next_slow = boot, boot
    print("echo ready", flush=True)
    while not stop["now"]:
        for key, _ in sel.select(0.01):
            key.data.handle(time.monotonic())
        now = time.monotonic()
        if now >= next_slow:
            next_slow += 1.0
            for v in vs:
                v.slow(now)
        if now >= next_fast:
            next_fast += 1.0 / args.telemetry_hz
            for v in vs:
                v.fast(now, boot)
    for v in vs:
        v.sock.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
