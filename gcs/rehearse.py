"""Rehearsal: a ``clipswarm sitl`` fleet started as a subprocess with the show's homes, faults injected
at show times through the fleet's control file, the show flown, the fleet stopped."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from gcs.errors import ConfigError, GcsError
from shows.flags import bounded, validate

#: how long (simulated seconds) the rehearsal's packet loss lasts: the whole run
LOSS_FOR_S = 1e6


@dataclass(frozen=True)
class RehearsalConfig:
    """How the simulated fleet is run."""

    speedup: float = bounded(4.0, gt=0, le=100, unit="x")
    """Simulated seconds per wall second (the show clock follows the fleet's clock)."""
    base_port: int = bounded(14550, ge=1, le=65535)
    """UDP port of vehicle 0 (vehicle i listens on base + i)."""
    start_timeout_s: float = bounded(90.0, gt=0, le=3600, unit="s")
    """Wait this long for the fleet to report that every vehicle listens."""
    wind_m_s: float = bounded(0.0, ge=0, le=50, unit="m/s")
    """Steady wind speed for every vehicle, m/s."""
    wind_dir_deg: float = bounded(0.0, ge=-360, le=360, unit="deg")
    """Direction the steady wind blows from, degrees."""
    loss: float = bounded(0.0, ge=0, lt=1)
    """Packet loss on every vehicle's link, each datagram either way (the SITL's packet_loss fault, whole run)."""

    def __post_init__(self) -> None:
        validate(self)


def read_faults(path: Path) -> list[tuple[float, str]]:
    """Faults file -> (show time, line for the fleet's control file), sorted by time.

    Lines are JSON objects (``{"kind": "link_loss", "sysid": 2, "at_s": 40, "duration_s": 10}``) or
    specs (``link_loss:sysid=2,at=40,duration=10``) as ``clipswarm sitl`` reads them; ``at_s`` / ``at``
    is in SHOW seconds here (without it: at the show start). Blank and ``#`` lines are skipped.
    """
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read faults file {path}: {exc}") from exc
    out = []
    for k, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        at = 0.0
        try:
            if line.startswith("{"):
                obj = json.loads(line)
                if not isinstance(obj, dict) or "kind" not in obj:
                    raise ValueError("a fault object needs a kind")
                for key in ("at_s", "at", "t"):
                    if key in obj:
                        at = float(obj.pop(key))
                rest = json.dumps(obj)
            else:
                kind, _, spec = line.partition(":")
                items = [s.strip() for s in spec.split(",") if s.strip()]
                keep = []
                for item in items:
                    key, _, value = item.partition("=")
                    if key.strip() in ("at_s", "at", "t"):
                        at = float(value)
                    else:
                        keep.append(item)
                rest = kind.strip() + (":" + ",".join(keep) if keep else "")
        except (ValueError, json.JSONDecodeError) as exc:
            raise ConfigError(f"faults file {path} line {k}: {exc}") from exc
        out.append((at, rest))
    return sorted(out, key=lambda x: x[0])


class FaultFeeder:
    """Appends each fault to the fleet's control file when the show clock reaches its time."""

    def __init__(self, faults: list[tuple[float, str]], control: Path) -> None:
        self.faults = list(faults)
        self.control = control
        self.injected: list[dict] = []

    def __call__(self, t_s: float) -> None:
        """Inject every fault due at show time ``t_s``."""
        due = [f for f in self.faults if f[0] <= t_s]
        if not due:
            return
        self.faults = [f for f in self.faults if f[0] > t_s]
        with open(self.control, "a", encoding="utf-8") as fh:
            for at, line in due:
                fh.write(line + "\n")
                self.injected.append({"t_s": round(t_s, 3), "planned_t_s": at, "fault": line})


class SitlProcess:
    """``clipswarm sitl`` as a child process; ``with`` waits until it listens and stops it at the end.

    ``telemetry_hz`` is the stream rate the vehicles boot with: 0 (default) streams nothing unasked, as
    stock ArduPilot, so a rehearsal exercises the ground station's stream requests. ``network_size``: the
    vehicles per MAVLink network (``--network-size``; None: the fleet's default, 250, as the ground station's)."""

    def __init__(self, show_path: Path, drones: int, cfg: RehearsalConfig, control: Path,
                 signing_key_path: Path | None = None, telemetry_hz: float = 0.0,
                 network_size: int | None = None) -> None:
        self.cmd = [sys.executable, "-m", "clipswarm", "sitl", "--drones", str(drones), "--base-port",
                    str(cfg.base_port), "--show", str(show_path), "--speedup", str(cfg.speedup), "--lockstep",
                    "--faults", str(control), "--wind", str(cfg.wind_m_s), "--wind-dir", str(cfg.wind_dir_deg),
                    "--telemetry-hz", str(telemetry_hz)]
        if cfg.loss > 0.0:  # on the vehicles' side from their boot, pre-flight included, as a lossy radio
            self.cmd += ["--fault", f"packet_loss:rate={cfg.loss:g},duration={LOSS_FOR_S:g}"]
        if signing_key_path is not None:
            self.cmd += ["--signing-key", str(signing_key_path)]
        if network_size is not None:  # vehicles per MAVLink network: the ground station's LinkConfig.network_size
            self.cmd += ["--network-size", str(network_size)]
        self.cfg = cfg
        self.lines: deque[str] = deque(maxlen=200)
        self.proc: subprocess.Popen | None = None
        self._ready = threading.Event()
        self._reader: threading.Thread | None = None

    def _read(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())
            if "vehicles on udp" in line:
                self._ready.set()

    def __enter__(self) -> SitlProcess:
        # the fleet asks the kernel for SIGTERM when we die, even by kill -9 (PR_SET_PDEATHSIG): it
        # never outlives us holding the ports (the name of the variable is the fleet's contract)
        env = dict(os.environ, PYTHONUNBUFFERED="1", CLIPSWARM_PARENT_PID=str(os.getpid()))
        # its own session: a Ctrl-C in the terminal reaches only the ground station, which aborts and
        # lands the fleet before stopping it (SIGINT to the whole group would stop the fleet at once)
        self.proc = subprocess.Popen(self.cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                                     start_new_session=True)
        self._reader = threading.Thread(target=self._read, name="sitl-output", daemon=True)
        self._reader.start()
        end = time.monotonic() + self.cfg.start_timeout_s
        while not self._ready.wait(0.2):
            if self.proc.poll() is not None or time.monotonic() > end:
                self.stop()
                tail = " | ".join(list(self.lines)[-3:])
                raise GcsError(f"the SITL fleet did not start (exit {self.proc.returncode}): {tail}")
        return self

    def stop(self) -> int | None:
        """SIGTERM, then kill after 10 s; returns the exit code."""
        p = self.proc
        if p is None:
            return None
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(10.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5.0)
        if self._reader is not None:
            self._reader.join(5.0)
        if p.stdout is not None:
            p.stdout.close()
        return p.returncode

    def __exit__(self, *exc: object) -> None:
        self.stop()
