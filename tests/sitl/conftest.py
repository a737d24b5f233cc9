"""Fixtures for the SITL tests: real UDP sockets on 127.0.0.1 and real JSBSim vehicles, stepped in lock step."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.world import VehicleSpec, World
from tests.ports import free_udp_base

free_port = free_udp_base  # the name the SITL tests import


class _Writer:
    def __init__(self, sock: socket.socket, addr: tuple[str, int]) -> None:
        self.sock, self.addr = sock, addr
        self.sent_to: set[tuple[str, int]] = set()  # every vehicle address written to

    def write(self, buf: bytes) -> None:
        self.sock.sendto(buf, self.addr)
        self.sent_to.add(self.addr)


class Gcs:
    """A minimal ground station: a UDP socket that talks MAVLink 2 to one vehicle port."""

    def __init__(self, port: int, key: bytes | None = None, sysid: int = 255) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.addr = ("127.0.0.1", port)
        self.mav = mavlink.MAVLink(_Writer(self.sock, self.addr), srcSystem=sysid, srcComponent=190)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            # a current timestamp: the vehicle refuses signed streams more than a minute old
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
        self.log: list[Any] = []
        self.raw_frames: list[bytes] = []
        #: datagrams from an address this GCS never talked to, not read: a vehicle of a test in another
        #: pytest-xdist worker may still stream to a port that closed and that the OS gave this socket
        self.strays = 0

    def drain(self) -> list[Any]:
        """Read every waiting datagram from a vehicle this GCS talks to (its ``addr``, or any it has
        written to); returns the new messages (also appended to ``log``)."""
        new = []
        while True:
            try:
                data, src = self.sock.recvfrom(65535)
            except BlockingIOError:
                return new
            if src != self.addr and src not in self.mav.file.sent_to:
                self.strays += 1
                continue
            self.raw_frames.append(data)
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA":
                    new.append(m)
        # unreachable

    def hello(self) -> None:
        """Send a GCS heartbeat (the vehicle learns where to answer)."""
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def ask_streams(self, hz: float = 10.0, target: int = 1) -> None:
        """SET_MESSAGE_INTERVAL for what these tests read, as a GCS must ask ArduPilot (it streams nothing unasked)."""
        fast = (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                mavlink.MAVLINK_MSG_ID_ATTITUDE)
        slow = (mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
                mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
        for msg_id in fast:
            self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz, target=target)
        for msg_id in slow:
            self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6, target=target)

    def command(self, cmd: int, *params: float, target: int = 1) -> None:
        """COMMAND_LONG to ``target``."""
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(target, 1, cmd, 0, *p)

    def of_type(self, name: str) -> list[Any]:
        """Every logged message of one type."""
        return [m for m in self.log if m.get_type() == name]

    def last(self, name: str) -> Any:
        """The newest logged message of one type (None if none)."""
        found = self.of_type(name)
        return found[-1] if found else None

    def acks(self, cmd: int) -> list[int]:
        """Results of the COMMAND_ACKs logged for ``cmd``."""
        return [m.result for m in self.of_type("COMMAND_ACK") if m.command == cmd]

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


def fly(world: World, gcs: Gcs | list[Gcs], seconds: float, each: Callable[[], None] | None = None,
        chunk_s: float = 0.1) -> None:
    """Run the world for ``seconds``, draining the GCS socket(s) (and calling ``each``) every ``chunk_s``."""
    gcss = gcs if isinstance(gcs, list) else [gcs]
    n = int(round(seconds / chunk_s))
    for _ in range(n):
        if each is not None:
            each()
        world.run_for(chunk_s)
        for g in gcss:
            g.log.extend(g.drain())


def airborne(world: World, gcs: Gcs, alt_m: float = 5.0, sysid: int = 1) -> None:
    """GUIDED, arm, take off to ``alt_m`` and wait until the takeoff is complete."""
    gcs.hello()
    gcs.ask_streams(target=sysid)
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, target=sysid)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=sysid)
    gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m, target=sysid)
    fly(world, gcs, 0.2)
    v = world.vehicles[sysid]
    for _ in range(200):
        if v.phase.name == "IN_AIR":
            break
        fly(world, gcs, 0.1)
    assert v.phase.name == "IN_AIR", f"takeoff did not complete: {v.phase}, z={v.est_pos_ned_m()}"


@pytest.fixture
def world_factory() -> Iterator[Callable[..., tuple[World, int]]]:
    """Build a World of ``n`` vehicles on free ports; returns (world, base_port). Closed after the test."""
    made: list[World] = []

    def make(n: int = 1, **kw: Any) -> tuple[World, int]:
        base = free_port(n)
        specs = [VehicleSpec(i, i + 1, base + i, (0.0, 3.0 * i)) for i in range(n)]
        w = World(specs, **kw)
        made.append(w)
        return w, base

    yield make
    for w in made:
        w.close()


@pytest.fixture
def make_gcs() -> Iterator[Callable[..., Gcs]]:
    """Gcs(port, key=None) factory; every socket is closed after the test, pass or fail."""
    made: list[Gcs] = []

    def make(port: int, key: bytes | None = None) -> Gcs:
        g = Gcs(port, key)
        made.append(g)
        return g

    yield make
    for g in made:
        g.close()


@pytest.fixture
def one(world_factory: Callable[..., tuple[World, int]]) -> Iterator[tuple[World, Gcs]]:
    """One vehicle and a GCS that has said hello."""
    world, port = world_factory(1)
    gcs = Gcs(port)
    gcs.hello()
    gcs.ask_streams()
    fly(world, gcs, 0.2)
    yield world, gcs
    gcs.close()
