"""``clipswarm sitl``: run a fleet of simulated ArduPilot-Copter-like vehicles on UDP."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from sitl.config import Origin, SimConfig, VehicleConfig
from sitl.errors import ConfigError

if TYPE_CHECKING:
    from sitl.faults import Fault
    from sitl.fleet import FleetConfig


class _Parser(argparse.ArgumentParser):
    """Errors are one line on stderr and exit code 2 (as every clipswarm command; sitl imports no
    other package of ours, so it has its own copy of these three lines)."""

    def error(self, message: str) -> NoReturn:
        """Print one line and exit 2."""
        print(f"{self.prog}: {message} (see --help)", file=sys.stderr)
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    from sitl.faults import KINDS
    from sitl.fleet import FleetConfig

    f, v, o, s = FleetConfig(), VehicleConfig(), Origin(), SimConfig()
    p = _Parser(
        prog="clipswarm sitl",
        description="JSBSim quadcopters that speak MAVLink 2 like ArduPilot Copter. Vehicle i listens on "
        "udp HOST:(BASE_PORT + i) with system id i + 1 (past --network-size: i % N + 1 on network i // N) and "
        "answers whoever talks to it "
        "(pymavlink udpout:127.0.0.1:PORT, MAVSDK udpout://127.0.0.1:PORT). See docs/sitl.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--drones", type=int, default=f.drones,
                   help="number of vehicles; more than --network-size are several MAVLink networks (docs/sitl.md)")
    p.add_argument("--network-size", type=int, default=f.network_size,
                   help="vehicles per MAVLink network (1..250): vehicle i has sysid i %% N + 1 on network i // N, "
                   "its own port either way (a fleet of up to N: sysid i + 1)")
    p.add_argument("--base-port", type=int, default=f.base_port, help="UDP port of vehicle 0")
    p.add_argument("--host", default=f.host, help="address the vehicles listen on")
    p.add_argument("--udp-client", action="store_true",
                   help="vehicle i sends to HOST:(BASE_PORT + i) from boot instead of listening there, as ArduPilot "
                   "SITL's --serial0 udpclient: (fly it with --fleet udpin:HOST:BASE_PORT+N)")
    p.add_argument("--tcp-client", action="store_true",
                   help="vehicle i connects over TCP to HOST:(BASE_PORT + i) instead of listening there, as ArduPilot "
                   "SITL's --serial0 tcpclient: (fly it with --fleet tcpin:HOST:BASE_PORT+N); it tries again every "
                   "second until the GCS listens and after the GCS closed (ArduPilot connects once: docs/sitl.md)")
    p.add_argument("--speedup", type=float, default=f.speedup,
                   help="simulated seconds per wall second; 0 = as fast as possible")
    p.add_argument("--lockstep", action="store_true", help="all workers advance frame by frame together")
    p.add_argument("--workers", type=int, default=f.workers, help="worker processes; 0 = one per CPU core")
    p.add_argument("--spacing", type=float, default=f.spacing_m, help="home grid spacing, metres")
    p.add_argument("--show", type=Path, help="take homes (and origin) from a show file's drones[].home_m")
    p.add_argument("--homes", type=Path, help='take homes from a JSON list [[east, north], ...] or {"homes": [...]}')
    p.add_argument("--origin", default=f"{o.lat_deg},{o.lon_deg},{o.alt_amsl_m}",
                   help="fleet origin LAT,LON,GROUND_ALT_AMSL (overridden by a show file's origin)")
    p.add_argument("--signing-key", type=Path, help="MAVLink 2 signing key file: 64 hex characters")
    p.add_argument("--signing-state", type=Path, default=None,
                   help="folder where each vehicle keeps its signing stream timestamps, so that a restarted "
                   "vehicle refuses replays (default: $CLIPSWARM_STATE_DIR or $XDG_STATE_HOME/clipswarm, "
                   "then sitl-signing)")
    p.add_argument("--rerun", type=Path, help="record true state and light colours to this .rrd file")
    p.add_argument("--faults", type=Path, help="fault file, one JSON object or spec per line; read as it grows")
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help=f"a fault, e.g. link_loss:sysid=2,at=10,duration=5 (repeatable; kinds: {', '.join(KINDS)})")
    p.add_argument("--telemetry-hz", type=float, default=v.telemetry_hz,
                   help="boot rate of every stream group (SR0_POSITION, SR0_EXT_STAT, SR0_EXTRA1/2), Hz; "
                   "0 (as stock ArduPilot): nothing but HEARTBEAT until a GCS asks (SET_MESSAGE_INTERVAL)")
    p.add_argument("--skybrush-streams", action="store_true",
                   help="boot with the streams Skybrush's firmware sends unasked: DATA16 show status and "
                   "GLOBAL_POSITION_INT at 2 Hz, SYS_STATUS and GPS_RAW_INT at 1 Hz (the drone-show mode 127 "
                   "is there either way)")
    p.add_argument("--wind", type=float, default=v.wind_speed_m_s, help="steady wind speed, m/s")
    p.add_argument("--wind-dir", type=float, default=v.wind_dir_deg, help="direction the wind blows from, degrees")
    p.add_argument("--turbulence", type=int, default=v.turbulence_severity,
                   help="Dryden turbulence severity 0..7 (scaled by --wind; 0 = off)")
    p.add_argument("--gps-noise", type=float, default=v.gps_noise_m,
                   help="GPS position noise, 1 sigma metres (0 = a perfect estimate)")
    p.add_argument("--control-hz", type=float, default=s.control_hz, choices=(25.0, 50.0, 100.0),
                   help=f"flight-controller rate; JSBSim runs at {s.physics_hz:g} Hz (50 saves CPU for big fleets)")
    p.add_argument("--gps-epoch", type=float, default=s.gps_epoch_unix_s, metavar="UNIX_S",
                   help="the vehicles' GPS clock reads this UNIX time at simulated time 0 (GPS week and time of "
                   "week follow, leap seconds applied); 0 = the wall clock at start, kept in step with it when "
                   "--speedup is 1 (a drone-show start time is GPS time of week: docs/sitl.md)")
    p.add_argument("--duration", type=float, default=f.duration_s,
                   help="stop after this much simulated time, seconds; 0 = until Ctrl-C")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    return p


def _number(flag: str, value: float, lo: float, hi: float, unit: str = "") -> float:
    """``value`` when finite and in lo..hi, else ConfigError naming the flag."""
    if not (math.isfinite(value) and lo <= value <= hi):
        u = f" {unit}" if unit else ""
        raise ConfigError(f"{flag} must be a finite number in {lo:g}..{hi:g}{u}, got {value!r}")
    return value


#: flags that set a vehicle parameter: the parameter's own range applies (sitl.params)
_PARAM_FLAGS = {"--wind": "SIM_WIND_SPD", "--wind-dir": "SIM_WIND_DIR", "--turbulence": "SIM_WIND_TURB",
                "--gps-noise": "SIM_GPS_NOISE"}


def _check_flags(args: argparse.Namespace) -> None:
    from sitl.params import PARAMS

    _number("--speedup", args.speedup, 0.0, 1000.0, "x real time (0 = as fast as possible)")
    _number("--telemetry-hz", args.telemetry_hz, 0.0, 50.0, "Hz (0 = only what a GCS asks for, as ArduPilot)")
    _number("--spacing", args.spacing, 0.5, 1000.0, "m")
    _number("--duration", args.duration, 0.0, 1e7, "s (0 = until stopped)")
    _number("--gps-epoch", args.gps_epoch, 0.0, 4e9, "UNIX s (0 = the wall clock at start)")
    _number("--workers", args.workers, 0, 256)
    for flag, name in _PARAM_FLAGS.items():
        spec = PARAMS[name]
        _number(flag, getattr(args, flag[2:].replace("-", "_")), spec.lo, spec.hi, spec.unit)


def glue_negative(argv: list[str] | None, flags: tuple[str, ...]) -> list[str] | None:
    """``--origin -35.3,149.1`` -> ``--origin=-35.3,149.1``: argparse takes a value that starts with
    '-' and is not a plain number for an option, so a southern or western LAT,LON needed the '='."""
    if argv is None:
        return None
    out, i = [], 0
    while i < len(argv):
        if argv[i] in flags and i + 1 < len(argv) and argv[i + 1].startswith("-") and argv[i + 1][1:2].isdigit():
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def _origin_flag(text: str) -> Origin:
    from sitl.homes import check_origin

    try:
        lat, lon, alt = (float(x) for x in text.split(","))
    except ValueError as exc:
        raise ConfigError(f"--origin must be LAT,LON,ALT, got {text!r}") from exc
    return check_origin(Origin(lat, lon, alt), "--origin")


def _config(args: argparse.Namespace) -> tuple[FleetConfig, list[tuple[float, float]] | None, Origin, bytes | None, list[Fault]]:
    from sitl.faults import parse_fault_spec
    from sitl.fleet import FleetConfig, make_specs
    from sitl.homes import read_homes
    from sitl.signing import check_state_dir, default_state_dir, read_signing_key

    _check_flags(args)
    origin = _origin_flag(args.origin)
    homes = None
    for src in (args.show, args.homes):
        if src is not None:
            homes, file_origin = read_homes(src)
            origin = file_origin or origin
    hz = args.telemetry_hz
    vcfg = dataclasses.replace(VehicleConfig(), telemetry_hz=hz, extra1_hz=hz, ext_stat_hz=min(hz, 1.0),
                               extra2_hz=min(hz, 1.0), wind_speed_m_s=args.wind,
                               wind_dir_deg=args.wind_dir, turbulence_severity=args.turbulence,
                               gps_noise_m=args.gps_noise, skybrush_streams=args.skybrush_streams)
    key = read_signing_key(args.signing_key) if args.signing_key else None
    state_dir = None
    if key is not None:
        state_dir = str(args.signing_state or default_state_dir())
        check_state_dir(state_dir)
    cfg = FleetConfig(drones=args.drones, base_port=args.base_port, host=args.host, udp_client=args.udp_client,
                      tcp_client=args.tcp_client,
                      speedup=args.speedup, network_size=args.network_size,
                      lockstep=args.lockstep, workers=args.workers, spacing_m=args.spacing,
                      duration_s=args.duration, origin=origin, vehicle=vcfg, signing_state_dir=state_dir,
                      sim=dataclasses.replace(SimConfig(), control_hz=args.control_hz,
                                              gps_epoch_unix_s=args.gps_epoch))
    faults = [parse_fault_spec(s) for s in args.fault]
    make_specs(cfg, homes)  # validates counts, ports and homes now, before any process starts
    if args.rerun is not None and not args.rerun.parent.is_dir():
        raise ConfigError(f"--rerun: folder {args.rerun.parent} does not exist")
    return cfg, homes, origin, key, faults


class _FaultFile:
    """Reads new lines of the faults file as it grows."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.offset = 0
        #: at start a bad line is an error (exit 2); while running it is reported and skipped
        self.strict = True
        self.errors: list[str] = []

    def new_faults(self) -> list:
        from sitl.faults import parse_fault_line

        if self.path is None or not self.path.is_file():
            return []
        try:
            if self.path.stat().st_size < self.offset:
                self.offset = 0  # the file was rewritten: read it again from the start
            with open(self.path, "rb") as fh:
                fh.seek(self.offset)
                data = fh.read(1 << 20)
        except OSError as exc:
            raise ConfigError(f"faults file {self.path}: cannot read it: {exc.strerror or exc}") from exc
        complete, nl, _ = data.rpartition(b"\n")
        if not nl:
            return []
        self.offset += len(complete) + 1  # a bad line is reported once, then skipped
        try:
            text = complete.decode("utf-8")
        except UnicodeDecodeError:
            raise ConfigError(f"faults file {self.path}: not UTF-8 text") from None
        out, bad = [], []
        for line in text.splitlines():
            try:
                f = parse_fault_line(line)
            except ConfigError as exc:
                bad.append(str(exc))
                continue
            if f is not None:
                out.append(f)
        if bad and self.strict:
            raise ConfigError(bad[0])
        self.errors += bad
        return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``clipswarm sitl``; returns the exit code (2 for bad input)."""
    from sitl.lifetime import PARENT_PID_ENV, die_with_parent, parent_is_gone

    if os.environ.get(PARENT_PID_ENV):
        # started by a ground station (rehearse): stop, cleanly, when it dies, even by kill -9
        die_with_parent(signal.SIGTERM)
        if parent_is_gone():
            print("clipswarm sitl: the process that started the fleet is gone", file=sys.stderr)
            return 1
    args = _parser().parse_args(glue_negative(argv, ("--origin",)))
    say = (lambda s: None) if args.quiet else (lambda s: print(f"sitl: {s}", flush=True))
    try:
        cfg, homes, origin, key, faults = _config(args)
        faultfile = _FaultFile(args.faults)
        if args.faults is not None and not args.faults.is_file():
            raise ConfigError(f"faults file {args.faults} does not exist or is not a regular file")
        faults += faultfile.new_faults()
        faultfile.strict = False
    except ConfigError as exc:
        print(f"clipswarm sitl: {exc}", file=sys.stderr)
        return 2
    return _run(cfg, homes, key, faults, faultfile, args, say)


def _run(cfg, homes, key, faults, faultfile, args, say) -> int:
    from sitl.fleet import Fleet

    recorder = None
    if args.rerun is not None:
        from sitl.recorder import RerunRecorder

        recorder = RerunRecorder(args.rerun)
    fleet = Fleet(cfg, homes, key, faults, on_state=recorder.log if recorder else None,
                  say=lambda s: print(f"sitl: {s}", file=sys.stderr, flush=True))
    stopping: dict[str, int | None] = {"sig": None}

    def _on_signal(signum: int, _frame: object) -> None:
        stopping["sig"] = signum
        fleet.stop()

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            fleet.start()
        except ConfigError as exc:
            print(f"clipswarm sitl: {exc}", file=sys.stderr)
            return 2
        last = cfg.base_port + cfg.drones - 1
        nets = -(-cfg.drones // cfg.network_size)
        ids = (f"sysid 1-{cfg.drones}" if nets == 1 else
               f"{nets} MAVLink networks of {cfg.network_size}: vehicle i sysid i % {cfg.network_size} + 1")
        say(f"{cfg.drones} vehicles on {'tcp' if cfg.tcp_client else 'udp'} {cfg.host}:{cfg.base_port}-{last} ({ids}"
            f"{'; sending to those ports' if cfg.udp_client else ''}{'; connecting to those ports' if cfg.tcp_client else ''}), "
            f"{len(fleet.workers)} workers, speedup {cfg.speedup or 'max'}{', lock-step' if cfg.lockstep else ''}, "
            f"signing {'on' if key else 'off'}, pid {os.getpid()}, worker pids "
            f"{[w.process.pid for w in fleet.workers]}")
        wall0 = time.monotonic()
        next_fault_check = 0.0
        warned_slow = False
        while fleet.poll(0.05) and stopping["sig"] is None:
            rtf = fleet.realtime_factor()
            if cfg.speedup > 0 and not warned_slow and time.monotonic() - wall0 > 10 and rtf < 0.9 * cfg.speedup:
                warned_slow = True
                print(f"sitl: falling behind: {rtf:.2f}x real time of the {cfg.speedup:g}x asked; try "
                      f"--control-hz 50, a lower --telemetry-hz or fewer --drones", file=sys.stderr, flush=True)
            if time.monotonic() >= next_fault_check:
                next_fault_check = time.monotonic() + 0.2
                try:
                    for f in faultfile.new_faults():
                        say(f"fault from file: {f.kind} sysid={f.sysid or 'all'}")
                        fleet.inject(f)
                except ConfigError as exc:
                    faultfile.errors.append(str(exc))
                for err in faultfile.errors:
                    print(f"clipswarm sitl: {err} (line skipped)", file=sys.stderr)
                faultfile.errors.clear()
    finally:
        fleet.shutdown()
        if recorder is not None:
            recorder.close()
        for s, h in old.items():
            signal.signal(s, h)
    sim_t = min((w.sim_time_s for w in fleet.workers), default=0.0)
    wall = time.monotonic() - wall0 if fleet.workers else 0.0
    why = f"signal {stopping['sig']}" if stopping["sig"] else "done"
    say(f"stopped ({why}): {sim_t:.1f} s simulated in {wall:.1f} s wall, real-time factor "
        f"{fleet.realtime_factor():.2f}; {len(fleet.failed)} vehicle(s) out: {sorted(fleet.failed)}")
    return 0
