"""A fleet of a user's own ArduPilot Copter SITL binaries for ``clipswarm rehearse --autopilot
arducopter:PATH``: one process per drone (``-I i``, system id as :func:`gcs.links.network_of` gives it:
``i+1`` up to 250 drones), homes from the show, stock
``copter.parm`` defaults, serial0 connected out to loopback only (``udpclient:127.0.0.1:PORT``; the
ground station listens there, ``udpin:``), SERIAL1/2 off (``none:``; by default they are TCP servers on
every interface). Nothing is added at boot: what a show needs is set by the
pre-flight over MAVLink, as on a real vehicle.

Each instance runs in its own session and working folder and asks the kernel for SIGTERM when we
die (PR_SET_PDEATHSIG), so none outlives the rehearsal, whatever ends it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import signal
import subprocess
import tempfile
from pathlib import Path

from gcs.errors import ConfigError
from gcs.frames import show_xy_to_ne
from gcs.links import network_of
from shows.model import Show

#: ArduPilot SITL's CMAC field, where a show without a geodetic origin is placed (as clipswarm sitl)
DEFAULT_ORIGIN = (-35.363262, 149.165237, 584.0)
EARTH_RADIUS_M = 6378137.0
#: ArduPilot SITL's SERIAL1 and SERIAL2 are TCP servers bound to 0.0.0.0 by default, and its ``tcp:``
#: device takes only a port (no address): ``none:`` turns them off (UARTDriver.cpp "Skipping port").
#: Its RC input (UDP 5501 + 10 i) stays bound to 0.0.0.0: SITL_State.cpp binds it so, --rc-in-port moves it.
SERIALS_OFF = ("--serial1", "none:1", "--serial2", "none:2")


def parse_autopilot(spec: str) -> Path:
    """``arducopter:PATH`` -> the binary's path; ConfigError naming the flag otherwise."""
    kind, sep, path = spec.partition(":")
    if kind != "arducopter" or not sep or not path:
        raise ConfigError(f"--autopilot must be arducopter:PATH (an ArduPilot Copter SITL binary), got {spec!r}")
    p = Path(path).expanduser()
    if not p.is_file() or not os.access(p, os.X_OK):
        raise ConfigError(f"--autopilot: {p} is not an executable file")
    return p


def defaults_file(binary: Path) -> Path | None:
    """Tools/autotest/default_params/copter.parm of the source tree the binary was built in (build/sitl/bin/)."""
    for up in binary.resolve().parents:
        cand = up / "Tools" / "autotest" / "default_params" / "copter.parm"
        if cand.is_file():
            return cand
    return None


def show_homes(show: Show) -> list[tuple[float, float, float, float]]:
    """(lat, lon, alt AMSL, heading) of every drone's home: the show's origin (or CMAC) + its home."""
    f = show.frame
    lat0 = f.origin_lat_deg if f.origin_lat_deg is not None else DEFAULT_ORIGIN[0]
    lon0 = f.origin_lon_deg if f.origin_lon_deg is not None else DEFAULT_ORIGIN[1]
    alt0 = DEFAULT_ORIGIN[2]
    out = []
    for d in show.drones:
        import numpy as np

        n, e = show_xy_to_ne(np.array(d.home_m[:2], dtype=float), f.heading_deg)
        lat = lat0 + math.degrees(n / EARTH_RADIUS_M)
        lon = lon0 + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
        out.append((lat, lon, alt0, 0.0))
    return out


def _die_with_us() -> None:
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class ArduPilotFleet:
    """N ArduPilot SITL processes; ``with`` starts them, stops them at the end (SIGTERM, then kill)."""

    def __init__(self, binary: Path, show: Show, base_port: int, speedup: float = 1.0) -> None:
        self.binary, self.show, self.base_port, self.speedup = binary, show, base_port, speedup
        self.defaults = defaults_file(binary)
        self.procs: list[subprocess.Popen] = []
        self._tmp: tempfile.TemporaryDirectory | None = None

    def addresses(self) -> list[tuple[str, str, int]]:
        """The ground station's side: ``udpin:127.0.0.1:base+i`` per drone."""
        return [("udpin", "127.0.0.1", self.base_port + i) for i in range(self.show.drone_count)]

    def command(self, i: int, home: tuple[float, float, float, float]) -> list[str]:
        """The command line of instance ``i``."""
        cmd = [str(self.binary), "--model", "quad", "--speedup", f"{self.speedup:g}", "-I", str(i),
               "--sysid", str(network_of(i)[1]), "-w", "--home", ",".join(f"{x:.8f}" for x in home),
               "--serial0", f"udpclient:127.0.0.1:{self.base_port + i}",
               # SERIAL1/2 default to TCP servers on every interface (tcp:2, tcp:3 = 5762/5763 + 10 i): off
               *SERIALS_OFF]
        if self.defaults is not None:
            cmd += ["--defaults", str(self.defaults)]
        return cmd

    def __enter__(self) -> ArduPilotFleet:
        self._tmp = tempfile.TemporaryDirectory(prefix="clipswarm-ardupilot-")
        try:
            for i, home in enumerate(show_homes(self.show)):
                wd = Path(self._tmp.name) / f"i{i}"
                wd.mkdir()
                log = open(wd / "out.log", "wb")  # noqa: SIM115 - closed with the process
                self.procs.append(subprocess.Popen(self.command(i, home), cwd=wd, stdout=log, stderr=subprocess.STDOUT,
                                                   stdin=subprocess.DEVNULL, start_new_session=True,
                                                   preexec_fn=_die_with_us))
                log.close()
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        """Stop every instance (its whole process group)."""
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for p in self.procs:
            try:
                p.wait(5.0)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(5.0)
        self.procs = []
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __exit__(self, *exc: object) -> None:
        self.stop()


def wait_armable(addresses: list, timeout_s: float) -> None:
    """Listen on the fleet's addresses until every vehicle can be armed in GUIDED: its pre-arm checks
    pass (SYS_STATUS), it has a 3D fix (GPS_RAW_INT) and its EKF has a position (LOCAL_POSITION_NED,
    which ArduPilot sends only once the EKF uses GPS, some 20 s after its pre-arm bit is first set:
    STABILIZE arms without a position, GUIDED does not). Each is asked for by SET_MESSAGE_INTERVAL.
    GcsError naming who is not ready, at ``timeout_s``."""
    import time

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from gcs.errors import GcsError
    from gcs.links import Fleet

    def ready(st) -> bool:
        return bool(st.prearm_ok and st.gps_fix >= 3 and st.pos_ned_m is not None)

    with Fleet(addresses) as fleet:
        end = time.monotonic() + timeout_s
        asked: set[int] = set()
        while time.monotonic() < end:
            for link in fleet.links:
                if link.sysid not in asked and link.state.heartbeat_wall_s > -math.inf:
                    asked.add(link.sysid)
                    for msg_id in (mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
                                   mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED):
                        fleet.send_command(link.sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, 1e6))
            if all(ready(lk.state) for lk in fleet.links):
                return
            fleet.poll(0.1)
        late = [lk for lk in fleet.links if not ready(lk.state)]
        st = late[0].state
        why = ("no heartbeat" if st.heartbeat_wall_s == -math.inf
               else st.last_text(prefix="PreArm") or ("no position estimate (LOCAL_POSITION_NED) yet"
                                                       if st.prearm_ok and st.gps_fix >= 3 else "no PreArm text heard"))
        raise GcsError(f"ArduPilot SITL vehicle(s) {[lk.sysid for lk in late]} not armable after {timeout_s:g} s: {why}")
