"""Vehicles simulated together in one process and advanced in lock step (one physics step for all).

Used by each worker process of the fleet and, directly, by tests: ``World.run_for`` advances simulated
time as fast as the CPU allows, handling whatever UDP traffic arrived before each step, so a test that
sends a message and then runs the world is deterministic.
"""

from __future__ import annotations

import math
import selectors
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field

from sitl.config import Origin, SimConfig, VehicleConfig
from sitl.dynamics import QuadDynamics
from sitl.endpoint import Endpoint
from sitl.errors import ConfigError
from sitl.faults import Fault
from sitl.vehicle import Vehicle


@dataclass(frozen=True)
class VehicleSpec:
    """Where one vehicle lives: fleet index, MAVLink system id, UDP port, home (north, east) in metres."""

    index: int
    sysid: int
    port: int
    home_ne_m: tuple[float, float]
    #: True: ``port`` is the GCS's, sent to from the start (ArduPilot's ``--serial0 udpclient:127.0.0.1:PORT``)
    udp_client: bool = False
    #: True: a TCP server on ``port`` for one GCS (ArduPilot SITL's ``--serial0 tcp:PORT``; a GCS's ``tcp:``)
    tcp_server: bool = False
    #: True: connect to a GCS listening on ``port`` (``--serial0 tcpclient:127.0.0.1:PORT``; a GCS's ``tcpin:``)
    tcp_client: bool = False
    #: the fleet's number of the vehicle, unique across its MAVLink networks (index + 1; faults, notices,
    #: snapshots and recordings name it); 0: ``sysid`` (one network, where the two are the same)
    number: int = 0

    @property
    def key(self) -> int:
        """The vehicle's number in the fleet (``number``, else ``sysid``)."""
        return self.number or self.sysid


class SimulatedCrash(RuntimeError):
    """Raised inside a vehicle's step by the ``crash`` fault."""


@dataclass
class _Active:
    fault: Fault
    sysid: int
    start_s: float
    end_s: float


@dataclass
class Notice:
    """Something a person running the fleet should see (failsafes, crashes)."""

    t_s: float
    sysid: int
    severity: int
    text: str


@dataclass
class World:
    """A group of vehicles and their endpoints, stepped together."""

    specs: list[VehicleSpec]
    origin: Origin = field(default_factory=Origin)
    vehicle_cfg: VehicleConfig = field(default_factory=VehicleConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    signing_key: bytes | None = None
    host: str = "127.0.0.1"
    #: folder of the persisted signing state (stream timestamps survive a restart); None: memory only
    signing_state_dir: str | None = None

    def __post_init__(self) -> None:
        substeps = self.sim.physics_hz / self.sim.control_hz
        if substeps < 1 or abs(substeps - round(substeps)) > 1e-9:
            raise ConfigError(f"physics rate {self.sim.physics_hz} Hz must be a multiple of the control rate "
                              f"{self.sim.control_hz} Hz")
        self.substeps = int(round(substeps))
        self.dt_s = 1.0 / self.sim.control_hz
        self.time_s = 0.0
        #: UNIX time at simulated time 0: every vehicle's GPS clock reads this + time_s (SimConfig)
        self.gps_epoch_unix_s = self.sim.gps_epoch_unix_s or time.time()
        self.steps = 0
        #: by the vehicle's number (VehicleSpec.key: its sysid on a fleet of one MAVLink network); so are
        #: ``failed``, faults, notices and snapshots
        self.vehicles: dict[int, Vehicle] = {}
        self.endpoints: dict[int, Endpoint] = {}
        #: number -> reason, for vehicles whose simulation raised (they are out; the others go on)
        self.failed: dict[int, str] = {}
        self.notices: list[Notice] = []
        self._scheduled: list[Fault] = []
        self._active: list[_Active] = []
        self._kill: set[int] = set()
        self.sel = selectors.DefaultSelector()
        #: the TCP endpoints (their connections are read every step)
        self._tcp: list[Endpoint] = []
        try:
            for spec in self.specs:
                if spec.key in self.vehicles:
                    raise ConfigError(f"two vehicles numbered {spec.key} in one world (give each its own VehicleSpec.number)")
                dyn = QuadDynamics(self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_amsl_m,
                                   spec.home_ne_m, self.dt_s, self.vehicle_cfg.airframe, self.substeps)
                v = Vehicle(spec.sysid, self.vehicle_cfg, dyn, spec.home_ne_m, number=spec.key)
                v.gps_epoch_unix_s = self.gps_epoch_unix_s
                try:
                    ep = Endpoint(v, spec.port, self.host, self.signing_key, self.signing_state_dir, spec.udp_client,
                                  spec.tcp_server, spec.tcp_client)
                except OSError as exc:
                    raise ConfigError(f"vehicle {spec.key} (sysid {spec.sysid}) cannot listen on udp {self.host}:{spec.port}: "
                                      f"{exc.strerror or exc}") from exc
                self.vehicles[spec.key] = v
                self.endpoints[spec.key] = ep
                if ep.tcp:
                    self._tcp.append(ep)
                if not ep.tcp_client:  # a client's socket changes with every attempt: it is polled every step
                    self.sel.register(ep.sock, selectors.EVENT_READ, ep)
        except BaseException:
            self.close()
            raise

    def set_gps_epoch(self, unix_s: float) -> None:
        """Set every vehicle's GPS clock: it reads ``unix_s`` at simulated time 0 (the fleet's one clock)."""
        self.gps_epoch_unix_s = unix_s
        for v in self.vehicles.values():
            v.gps_epoch_unix_s = unix_s

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """Handle waiting datagrams, then advance every live vehicle by one physics step."""
        ready = [key.data for key, _ in self.sel.select(0)]
        # a TCP endpoint's selector entry is its listener: its connection is read on every step (a client's
        # too, connected or not: it is trying to connect)
        ready += [ep for ep in self._tcp if (ep.conn is not None or ep.tcp_client) and ep not in ready]
        for ep in ready:
            sysid = ep.vehicle.number
            try:
                ep.poll()
            except Exception as exc:  # noqa: BLE001 - one vehicle must never take the others down
                self._fail(sysid, exc)
        self.time_s += self.dt_s
        self.steps += 1
        if self._scheduled or self._active:
            self._update_faults()
        for sysid, v in list(self.vehicles.items()):
            try:
                if sysid in self._kill:
                    raise SimulatedCrash("injected software crash")
                v.step(self.dt_s)
                if v.events.pending:
                    for severity, text in v.events.pending:
                        if severity <= 4:
                            self.notices.append(Notice(self.time_s, sysid, severity, text))
                self.endpoints[sysid].tick()
            except Exception as exc:  # noqa: BLE001
                self._fail(sysid, exc)

    def run_for(self, duration_s: float) -> None:
        """Advance simulated time by ``duration_s`` (as fast as possible)."""
        n = int(round(duration_s / self.dt_s))
        for _ in range(n):
            self.step()

    def run_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Step until ``predicate()`` is true or ``timeout_s`` of simulated time passed; returns the predicate."""
        end = self.time_s + timeout_s
        while self.time_s < end:
            if predicate():
                return True
            self.step()
        return bool(predicate())

    def _fail(self, sysid: int, exc: BaseException) -> None:
        where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        at = f" at {where.filename.rsplit('/', 1)[-1]}:{where.lineno}" if where else ""
        self.failed[sysid] = f"{type(exc).__name__}: {exc}{at}"
        self.notices.append(Notice(self.time_s, sysid, 0, f"vehicle simulation failed: {self.failed[sysid]}"))
        ep = self.endpoints.pop(sysid, None)
        self.vehicles.pop(sysid, None)
        if ep is not None:
            try:
                self.sel.unregister(ep.sock)
            except (KeyError, ValueError):
                pass
            ep.close()

    # ------------------------------------------------------------------ faults
    def inject(self, fault: Fault) -> None:
        """Schedule a fault (at ``fault.at_s`` of simulated time, or at once when None)."""
        self._scheduled.append(fault)

    def _update_faults(self) -> None:
        t = self.time_s
        due = [f for f in self._scheduled if f.at_s is None or f.at_s <= t]
        if due:
            self._scheduled = [f for f in self._scheduled if not (f.at_s is None or f.at_s <= t)]
            for f in due:
                for sysid in ([f.sysid] if f.sysid is not None else list(self.vehicles)):
                    if sysid in self.vehicles:
                        self._start_fault(f, sysid)
        for a in list(self._active):
            v = self.vehicles.get(a.sysid)
            if v is None:
                self._active.remove(a)
                continue
            if a.fault.kind == "gust":
                x = min(max((t - a.start_s) / max(a.end_s - a.start_s, 1e-6), 0.0), 1.0)
                k = 0.5 * (1.0 - math.cos(2.0 * math.pi * x))
                v.faults.gust_ned_m_s = tuple(k * g for g in a.fault.gust_m_s)  # type: ignore[assignment]
                v.apply_wind()
            if t >= a.end_s:
                self._end_fault(a, v)
                self._active.remove(a)

    def _start_fault(self, f: Fault, sysid: int) -> None:
        v, ep = self.vehicles[sysid], self.endpoints[sysid]
        self.notices.append(Notice(self.time_s, sysid, 3, f"fault injected: {f.kind}"))
        if f.kind == "crash":
            self._kill.add(sysid)
            return
        if f.kind == "link_loss":
            ep.link_down = True
        elif f.kind == "packet_loss":
            ep.loss_rate = f.rate
        elif f.kind == "motor":
            v.dyn.rotor_health[f.motor] = 0.0
        elif f.kind == "gps_glitch":
            v.faults.gps_offset_ned_m = f.offset_m
        permanent = f.kind == "motor"  # a failed motor does not come back
        end = math.inf if permanent else self.time_s + (f.duration_s or 5.0)
        self._active.append(_Active(f, sysid, self.time_s, end))

    def _end_fault(self, a: _Active, v: Vehicle) -> None:
        kind = a.fault.kind
        if kind == "link_loss":
            self.endpoints[a.sysid].link_down = False
        elif kind == "packet_loss":
            self.endpoints[a.sysid].loss_rate = 0.0
        elif kind == "motor":
            v.dyn.rotor_health[a.fault.motor] = 1.0
        elif kind == "gps_glitch":
            v.faults.gps_offset_ned_m = (0.0, 0.0, 0.0)
        elif kind == "gust":
            v.faults.gust_ned_m_s = (0.0, 0.0, 0.0)
            v.apply_wind()

    # ------------------------------------------------------------------ output
    def snapshot(self) -> list[tuple]:
        """Per live vehicle: (sysid, true (east, north, up) m in the fleet frame, rgb, armed, mode, crashed,
        true velocity (east, north, up) m/s, (roll, pitch, yaw) degrees)."""
        out = []
        for sysid, v in self.vehicles.items():
            s = v.dyn.state
            n, e, d = s.pos_ned_m
            vn, ve, vd = s.vel_ned_m_s
            att = (math.degrees(s.roll_rad), math.degrees(s.pitch_rad), math.degrees(s.yaw_rad))
            out.append((sysid, (e, n, -d), v.led_rgb, v.armed, int(v.mode), v.crashed, (ve, vn, -vd), att))
        return out

    def close(self) -> None:
        """Close every socket (idempotent)."""
        for ep in self.endpoints.values():
            try:
                self.sel.unregister(ep.sock)
            except (KeyError, ValueError):
                pass
            ep.close()
        self.endpoints.clear()
        self.sel.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
