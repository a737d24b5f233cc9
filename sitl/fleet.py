"""The fleet runner: N vehicles spread over worker processes (to use every core), paced to real time x K.

The parent process starts the workers, forwards faults, records to Rerun, reports crashed vehicles or
workers, and shuts everything down on SIGINT/SIGTERM. Each worker runs a ``World`` of its vehicles.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

from sitl.config import Origin, SimConfig, VehicleConfig
from sitl.errors import ConfigError
from sitl.faults import Fault
from sitl.world import VehicleSpec

#: MAVLink's 1-byte system id (255 is the usual GCS) caps one network at 250 vehicles
MAX_PER_NETWORK = 250
#: a fleet larger than one network is several (FleetConfig.network_size); this many vehicles at most
MAX_VEHICLES = 10_000


@dataclass(frozen=True)
class FleetConfig:
    """How the fleet runs."""

    drones: int = 1
    base_port: int = 14550
    host: str = "127.0.0.1"
    #: vehicle i sends to host:(base_port + i) from boot, where a GCS listens (``udpin:``), as ArduPilot
    #: SITL's ``--serial0 udpclient:127.0.0.1:PORT``; False: it listens there (a GCS's ``udpout:``)
    udp_client: bool = False
    #: vehicle i connects to host:(base_port + i), where a GCS listens (``tcpin:``), as ArduPilot SITL's
    #: ``--serial0 tcpclient:127.0.0.1:PORT`` (trying again every second until it does, and after it closed)
    tcp_client: bool = False
    #: simulated seconds per wall second; 0 = as fast as the CPU allows
    speedup: float = 1.0
    #: workers wait for each other every SimConfig.frame_s, so every vehicle shares one simulated clock
    lockstep: bool = False
    #: worker processes; 0 = one per CPU core (never more than vehicles)
    workers: int = 0
    #: vehicles per MAVLink network: vehicle i is on network i // N with system id i % N + 1 (a fleet of
    #: up to N is one network, sysid i + 1); each vehicle has its own port either way, so a ground station
    #: knows a vehicle by its link and system id (Skybrush's practice: networks of at most 250)
    network_size: int = MAX_PER_NETWORK
    #: spacing of the default home grid, metres
    spacing_m: float = 3.0
    #: stop after this much simulated time, seconds; 0 = run until interrupted
    duration_s: float = 0.0
    #: state reports from the workers (Rerun recording), Hz of simulated time
    report_hz: float = 10.0
    #: folder where each vehicle keeps its signing stream timestamps across restarts; None: not kept
    signing_state_dir: str | None = None
    origin: Origin = field(default_factory=Origin)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    sim: SimConfig = field(default_factory=SimConfig)


def grid_homes(n: int, spacing_m: float) -> list[tuple[float, float]]:
    """Homes (north, east) on a square ground grid, row by row eastwards, ``spacing_m`` apart."""
    cols = max(1, math.ceil(math.sqrt(n)))
    return [(float((i // cols) * spacing_m), float((i % cols) * spacing_m)) for i in range(n)]


def make_specs(cfg: FleetConfig, homes: list[tuple[float, float]] | None) -> list[VehicleSpec]:
    """Vehicle i: port base + i, number i + 1, sysid i % network_size + 1 (network i // network_size),
    home from ``homes`` or the grid."""
    if not 1 <= cfg.drones <= MAX_VEHICLES:
        raise ConfigError(f"--drones must be 1..{MAX_VEHICLES}, got {cfg.drones}")
    if not 1 <= cfg.network_size <= MAX_PER_NETWORK:
        raise ConfigError(f"--network-size must be 1..{MAX_PER_NETWORK}, got {cfg.network_size}")
    if cfg.udp_client and cfg.tcp_client:
        raise ConfigError("--udp-client and --tcp-client: choose one")
    if cfg.base_port < 1024 or cfg.base_port + cfg.drones - 1 > 65535:
        raise ConfigError(f"ports {cfg.base_port}..{cfg.base_port + cfg.drones - 1} are out of range")
    if homes is not None and len(homes) < cfg.drones:
        raise ConfigError(f"{len(homes)} homes for {cfg.drones} drones")
    homes = homes or grid_homes(cfg.drones, cfg.spacing_m)
    size = cfg.network_size
    return [VehicleSpec(i, i % size + 1, cfg.base_port + i, homes[i], cfg.udp_client, number=i + 1,
                        tcp_client=cfg.tcp_client)
            for i in range(cfg.drones)]


# ---------------------------------------------------------------------- worker process
def _worker(wid: int, conn: Connection, specs: list[VehicleSpec], cfg: FleetConfig, key: bytes | None,
            faults: list[Fault], barrier: Any, stop_evt: Any, record: bool) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    signal.signal(signal.SIGTERM, lambda *_: stop_evt.set())
    from sitl.lifetime import die_with_parent
    from sitl.world import World

    die_with_parent(signal.SIGTERM)  # a runner killed by -9 takes its workers with it (they save and go)
    runner_pid = os.getppid()

    try:
        world = World(specs, cfg.origin, cfg.vehicle, cfg.sim, key, cfg.host, cfg.signing_state_dir)
    except ConfigError as exc:
        conn.send(("error", wid, str(exc)))
        return
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which decides
        conn.send(("error", wid, f"{type(exc).__name__}: {exc}"))
        return
    for f in faults:
        world.inject(f)
    conn.send(("ready", wid, [s.key for s in specs]))
    try:
        epoch = _wait_for_go(conn, stop_evt)
        if epoch is not None:
            world.set_gps_epoch(epoch)
            _worker_loop(wid, conn, world, cfg, barrier, stop_evt, record)
    except (BrokenPipeError, EOFError, ConnectionResetError):
        pass  # the fleet runner is gone; close the sockets and go
    finally:
        # stopping (or orphaned): release a worker still waiting for this one at the lock-step
        # barrier at once, instead of after its 10 s timeout (a runner killed by -9 sends every
        # worker SIGTERM; the one that stops first must not hold the other back)
        if barrier is not None and (stop_evt.is_set() or os.getppid() != runner_pid):
            barrier.abort()
        world.close()


def _worker_loop(wid: int, conn: Connection, world: Any, cfg: FleetConfig, barrier: Any, stop_evt: Any,
                 record: bool) -> None:
    dt = world.dt_s
    steps_per_frame = max(1, int(round(cfg.sim.frame_s / dt)))
    report_every = max(1, int(round(1.0 / (cfg.report_hz * dt))))
    wall0 = time.monotonic()
    # pace from the fleet's GPS epoch (the wall clock when every worker was ready, unless one was chosen):
    # every worker's simulated time 0 is that instant, so at --speedup 1 the vehicles' GPS clocks read the
    # wall clock whichever worker they are in
    lag = time.time() - world.gps_epoch_unix_s
    pace0 = wall0 - lag if not cfg.sim.gps_epoch_unix_s and 0.0 <= lag < 60.0 else wall0
    next_report_wall = wall0 + 1.0
    parent_pid = os.getppid()
    lockstep = barrier is not None
    while not stop_evt.is_set():
        world.step()
        if cfg.speedup > 0:
            ahead = pace0 + world.time_s / cfg.speedup - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
        if world.steps % steps_per_frame == 0:
            if lockstep:
                try:
                    barrier.wait(timeout=10.0)
                except threading.BrokenBarrierError:
                    if stop_evt.is_set():
                        break
                    lockstep = False
                    conn.send(("notice", wid, world.time_s, 0, 0, "lock-step broken: a worker is gone"))
            if os.getppid() != parent_pid:
                return  # the fleet runner died: never linger as an orphan
            try:
                while conn.poll():
                    cmd = conn.recv()
                    if cmd[0] == "fault":
                        world.inject(cmd[1])
            except (EOFError, OSError):
                return
        if world.notices:
            for n in world.notices:
                conn.send(("notice", wid, n.t_s, n.sysid, n.severity, n.text))
            world.notices.clear()
        # states at report_hz of simulated time when recording, else once per wall second
        if (world.steps % report_every == 0) if record else (time.monotonic() >= next_report_wall):
            next_report_wall += 1.0
            conn.send(("state", wid, world.time_s, time.monotonic() - wall0, world.snapshot(), dict(world.failed)))
        if cfg.duration_s and world.time_s >= cfg.duration_s:
            break
    conn.send(("done", wid, world.time_s, time.monotonic() - wall0, dict(world.failed), world.snapshot()))


def _wait_for_go(conn: Connection, stop_evt: Any) -> float | None:
    """Block until the parent says go, with the fleet's GPS epoch (None: stopping instead)."""
    while not stop_evt.is_set():
        if conn.poll(0.1):
            msg = conn.recv()
            if msg[0] == "go":
                return float(msg[1])
    return None


# ---------------------------------------------------------------------- parent
@dataclass
class WorkerInfo:
    """The parent's view of one worker."""

    wid: int
    process: Any
    conn: Connection
    sysids: list[int]
    sim_time_s: float = 0.0
    wall_s: float = 0.0
    done: bool = False
    dead: bool = False


class Fleet:
    """Runs the workers; ``run`` blocks until duration, ``stop()``, or a signal."""

    def __init__(self, cfg: FleetConfig, homes: list[tuple[float, float]] | None = None,
                 signing_key: bytes | None = None, faults: list[Fault] | None = None,
                 on_state: Callable[[float, list[tuple]], None] | None = None,
                 say: Callable[[str], None] | None = None) -> None:
        self.cfg = cfg
        self.specs = make_specs(cfg, homes)
        self.key = signing_key
        self.faults = faults or []
        self.on_state = on_state
        self.say = say or (lambda s: None)
        self.ctx = mp.get_context("spawn")
        self.stop_evt = self.ctx.Event()
        self.workers: list[WorkerInfo] = []
        self.barrier: Any = None
        self.failed: dict[int, str] = {}
        self._latest: dict[int, list[tuple]] = {}

    def start(self, timeout_s: float = 60.0) -> None:
        """Start the worker processes and wait until every vehicle is listening."""
        n_workers = self.cfg.workers or (os.cpu_count() or 1)
        n_workers = max(1, min(n_workers, len(self.specs)))
        groups = [self.specs[i::n_workers] for i in range(n_workers)]
        barrier = self.ctx.Barrier(n_workers) if self.cfg.lockstep and n_workers > 1 else None
        self.barrier = barrier
        for wid, group in enumerate(groups):
            parent, child = self.ctx.Pipe()
            sysids = [s.key for s in group]
            mine = [f for f in self.faults if f.sysid is None or f.sysid in sysids]
            p = self.ctx.Process(target=_worker, args=(wid, child, group, self.cfg, self.key, mine, barrier,
                                                       self.stop_evt, self.on_state is not None), name=f"sitl-worker-{wid}", daemon=True)
            p.start()
            child.close()
            self.workers.append(WorkerInfo(wid, p, parent, sysids))
        deadline = time.monotonic() + timeout_s
        for w in self.workers:
            while not w.conn.poll(0.1):
                if time.monotonic() > deadline or not w.process.is_alive():
                    self.shutdown()
                    raise ConfigError(f"worker {w.wid} did not start (vehicles {w.sysids[:5]}...)")
            try:
                msg = w.conn.recv()
            except (EOFError, OSError):
                msg = ("error", w.wid, f"worker exited with code {w.process.exitcode}")
            if msg[0] != "ready":
                self.shutdown()
                raise ConfigError(f"worker {w.wid} failed to start: {msg[2]}")
        #: the vehicles' GPS clock reads this UNIX time at simulated time 0 (one clock for every worker)
        self.gps_epoch_unix_s = self.cfg.sim.gps_epoch_unix_s or time.time()
        for w in self.workers:
            w.conn.send(("go", self.gps_epoch_unix_s))

    def name(self, number: int) -> str:
        """'vehicle sysid 7' on a fleet of one network; 'vehicle 257 (network 1 sysid 7)' on several."""
        if self.cfg.drones <= self.cfg.network_size:
            return f"vehicle sysid {number}"
        size = self.cfg.network_size
        return f"vehicle {number} (network {(number - 1) // size} sysid {(number - 1) % size + 1})"

    def inject(self, fault: Fault) -> None:
        """Send a fault to the workers that own the vehicles it targets."""
        for w in self.workers:
            if not w.done and not w.dead and (fault.sysid is None or fault.sysid in w.sysids):
                try:
                    w.conn.send(("fault", fault))
                except OSError:
                    pass

    def stop(self) -> None:
        """Ask every worker to stop (safe from a signal handler)."""
        self.stop_evt.set()

    def poll(self, timeout_s: float = 0.05) -> bool:
        """Handle worker reports for up to ``timeout_s``; False once every worker is done or dead."""
        from multiprocessing.connection import wait

        live = [w for w in self.workers if not w.done and not w.dead]
        if not live:
            return False
        ready = wait([w.conn for w in live], timeout=timeout_s)
        for w in live:
            if w.conn in ready:
                try:
                    while w.conn.poll():
                        self._handle(w, w.conn.recv())
                except (EOFError, OSError):
                    self._worker_died(w)
            elif not w.process.is_alive():
                self._worker_died(w)
        return any(not w.done and not w.dead for w in self.workers)

    def _handle(self, w: WorkerInfo, msg: tuple) -> None:
        kind = msg[0]
        if kind == "state":
            _, _, t, wall, snap, failed = msg
            w.sim_time_s, w.wall_s = t, wall
            self._latest[w.wid] = snap
            self._note_failed(failed)
            # one record per report period: when the first live worker reports, with every worker's
            # latest rows (workers may be up to one period apart unless they run in lock step)
            first = min((x.wid for x in self.workers if not x.done and not x.dead), default=w.wid)
            if self.on_state is not None and w.wid == first:
                self.on_state(t, self.latest_states())
        elif kind == "notice":
            _, _, t, sysid, severity, text = msg
            who = self.name(sysid) if sysid else f"worker {w.wid}"
            self.say(f"t={t:7.2f}s {who}: {text}")
        elif kind == "done":
            _, _, t, wall, failed, snap = msg
            w.sim_time_s, w.wall_s, w.done = t, wall, True
            self._latest[w.wid] = snap
            self._note_failed(failed)

    def _note_failed(self, failed: dict[int, str]) -> None:
        for sysid, reason in failed.items():
            if sysid not in self.failed:
                self.failed[sysid] = reason
                self.say(f"{self.name(sysid)} crashed and is out: {reason} (the others fly on)")

    def _worker_died(self, w: WorkerInfo) -> None:
        if w.done or w.dead:
            return
        w.process.join(0.5)
        try:  # what it sent before it exited is still in the pipe: a worker that finished said so there
            while w.conn.poll():
                self._handle(w, w.conn.recv())
        except (EOFError, OSError):
            pass
        if w.done:
            return
        if self.stop_evt.is_set() and w.process.exitcode == 0:
            w.done = True
            return
        w.dead = True
        for sysid in w.sysids:
            self.failed.setdefault(sysid, f"worker {w.wid} exited with code {w.process.exitcode}")
        self.say(f"worker {w.wid} died (exit code {w.process.exitcode}); vehicles {w.sysids} are out, the others fly on")

    def shutdown(self, timeout_s: float = 5.0) -> None:
        """Stop the workers, wait for them, and kill any that do not exit."""
        self.stop_evt.set()
        if self.barrier is not None:
            self.barrier.abort()  # release workers waiting for a frame
        deadline = time.monotonic() + timeout_s
        for w in self.workers:
            while w.process.is_alive() and time.monotonic() < deadline:
                try:
                    while w.conn.poll(0.05):
                        self._handle(w, w.conn.recv())
                except (EOFError, OSError):
                    break
            w.process.join(max(0.0, deadline - time.monotonic()))
            if w.process.is_alive():
                w.process.terminate()
                w.process.join(2.0)
            w.conn.close()

    def latest_states(self) -> list[tuple]:
        """The workers' latest snapshots: (sysid, (e, n, u), rgb, armed, mode, crashed) per vehicle."""
        return sorted(row for rows in self._latest.values() for row in rows)

    def realtime_factor(self) -> float:
        """Simulated seconds per wall second of the slowest worker so far."""
        rates = [w.sim_time_s / w.wall_s for w in self.workers if w.wall_s > 0]
        return min(rates) if rates else 0.0
