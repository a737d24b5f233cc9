"""Real SITL vehicles (``sitl.world.World``: JSBSim + MAVLink over UDP) stepped in a background thread,
paced at ``speedup`` x real time, for the ground-station tests. The GCS talks to them only over UDP."""

from __future__ import annotations

import threading
import time

from sitl.config import VehicleConfig
from sitl.world import VehicleSpec, World


class SitlThread:
    """Vehicles sysid 1..n on ports base..base+n-1 with homes (north, east); ``with`` starts and stops them.
    ``udp_client``: the vehicles send to those ports (a GCS listens, ``udpin:``) as ArduPilot SITL's
    ``--serial0 udpclient:``; ``tcp_server``: each serves TCP on its port (``--serial0 tcp:``, a GCS's ``tcp:``);
    ``tcp_client``: each connects to its port, where a GCS listens (``--serial0 tcpclient:``, a GCS's ``tcpin:``)."""

    def __init__(self, homes_ne_m: list[tuple[float, float]], base_port: int, speedup: float = 4.0,
                 signing_key: bytes | None = None, vehicle: VehicleConfig | None = None,
                 first_sysid: int = 1, udp_client: bool = False, tcp_server: bool = False,
                 tcp_client: bool = False) -> None:
        specs = [VehicleSpec(i, first_sysid + i, base_port + i, h, udp_client, tcp_server, tcp_client)
                 for i, h in enumerate(homes_ne_m)]
        self._setup(World(specs, vehicle_cfg=vehicle or VehicleConfig(), signing_key=signing_key), speedup)

    @classmethod
    def of_specs(cls, specs: list[VehicleSpec], speedup: float = 4.0) -> SitlThread:
        """Vehicles made elsewhere (e.g. ``sitl.fleet.make_specs``: several networks), stepped the same way."""
        sitl = cls.__new__(cls)
        sitl._setup(World(specs), speedup)
        return sitl

    def _setup(self, world: World, speedup: float) -> None:
        self.world = world
        self.speedup = speedup
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="sitl", daemon=True)

    def _run(self) -> None:
        wall0 = time.monotonic()
        w = self.world
        while not self._stop.is_set():
            with self._lock:
                w.step()
            ahead = w.time_s / self.speedup - (time.monotonic() - wall0)
            if ahead > 0:
                time.sleep(ahead)

    def call(self, fn):
        """Run ``fn(world)`` between two physics steps (fault injection, inspection)."""
        with self._lock:
            return fn(self.world)

    def __enter__(self) -> SitlThread:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.world.close()
