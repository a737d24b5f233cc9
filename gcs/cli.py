"""``clipswarm fly`` and ``clipswarm rehearse``."""

from __future__ import annotations

import argparse
import math
import signal
import sys
import tempfile
from pathlib import Path


def _common(p: argparse.ArgumentParser) -> None:
    from gcs.flightdata import FlightConfig, OnboardConfig
    from gcs.ftp import FtpConfig
    from gcs.links import LinkConfig
    from gcs.options import add_options
    from gcs.orca import OrcaConfig
    from gcs.preflight import PreflightConfig
    from shows.flags import path_arg

    p.add_argument("show", type=path_arg, help="show file (clipswarm-show JSON)")
    p.add_argument("--signing-key", type=path_arg, help="MAVLink 2 signing key file: 64 hex characters (as clipswarm sitl)")
    p.add_argument("--report", type=path_arg, help="flight report JSON (a PNG is written beside it); "
                   "default: SHOW.flight.json beside the show")
    p.add_argument("--rerun", type=path_arg, help="write planned vs flown trajectories to this .rrd file")
    p.add_argument("--quiet", action="store_true", help="no progress line, events only")
    p.add_argument("--set-param", action="append", default=[], metavar="NAME=VALUE",
                   help="PARAM_SET on every vehicle before the pre-flight (ArduPilot units), e.g. WPNAV_SPEED_DN=250 "
                   "(an explicit override: the pre-flight then leaves that parameter alone); repeatable")
    add_options(p, FlightConfig, skip=("speedup", "clock"))
    add_options(p, PreflightConfig)
    add_options(p, LinkConfig)
    add_options(p, OrcaConfig, prefix="orca")
    add_options(p, OnboardConfig, prefix="onboard")
    add_options(p, FtpConfig, prefix="ftp")


def _configs(args: argparse.Namespace, speedup: float, clock: str):
    from gcs.errors import ConfigError
    from gcs.flightdata import FlightConfig, OnboardConfig
    from gcs.ftp import FtpConfig
    from gcs.links import LinkConfig
    from gcs.options import build
    from gcs.orca import OrcaConfig
    from gcs.preflight import PreflightConfig
    from shows.errors import SettingError

    try:
        orca = build(OrcaConfig, args, prefix="orca")
        onboard = build(OnboardConfig, args, prefix="onboard", ftp=build(FtpConfig, args, prefix="ftp"))
        flight = build(FlightConfig, args, orca=orca, onboard=onboard, speedup=speedup, clock=clock)
        return flight, build(PreflightConfig, args), build(LinkConfig, args)
    except SettingError as exc:
        name = exc.name if exc.name.startswith("--") else "--" + exc.name.replace("_", "-")
        raise ConfigError(f"{name}: {exc.problem}") from None


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _progress(quiet: bool):
    tty = sys.stderr.isatty()

    def show(p: dict) -> None:
        if quiet:
            return
        sep = "-" if p["worst_sep_m"] == float("inf") else (
            f"{p['worst_sep_m']:.2f} m (sysid {p['worst_pair'][0]}-{p['worst_pair'][1]} at {p['worst_t_s']:.1f} s)")
        line = (f"t {p['t_s']:7.1f}/{p['end_s']:.0f} s  airborne {p['airborne']:3d}/{p['n']}  landed {p['done']:3d}"
                f"  closest so far {sep}  events {p['events']}")
        print(("\r" + line + "   ") if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)
    return show


def _run(args: argparse.Namespace, addresses: list, key: bytes | None, configs: tuple,
         on_tick=None, extra: dict | None = None) -> int:
    from gcs.errors import FlightAborted, GcsError, PreflightFailed
    from gcs.session import Outputs, fly_show, png_path, refused_path

    flight_cfg, pre_cfg, link_cfg = configs
    report = args.report or args.show.with_name(args.show.stem + ".flight.json")
    holder: dict = {"flight": None}

    def on_signal(signum: int, _frame: object) -> None:
        f = holder["flight"]
        if f is None:
            raise KeyboardInterrupt
        f.request_abort(f"operator abort ({signal.Signals(signum).name})")

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        outcome = fly_show(
            args.show_obj, addresses, key, flight_cfg, pre_cfg, link_cfg, Outputs(report, args.rerun),
            on_flight=lambda f: holder.__setitem__("flight", f),
            on_preflight=lambda pre: _say("\n".join(([pre.table()] if not args.quiet else [])
                                                    + [f"sysid {s}: {k}: {t}" for s, k, t in pre.events]
                                                    + [f"warning: {w}" for w in pre.warnings])),
            on_progress=_progress(args.quiet),
            on_event=lambda e: _say(f"\n[t {e.t_s:7.1f} s] sysid {e.sysid}: {e.kind}: {e.text}"
                                    if sys.stderr.isatty() else f"[t {e.t_s:7.1f} s] sysid {e.sysid}: {e.kind}: {e.text}"),
            on_tick=on_tick, extra=extra, params=args.params,
            origin_lat_lon_deg=getattr(args, "origin_ll", None))
    except PreflightFailed as exc:
        _say(exc.report.table())  # type: ignore[attr-defined]
        _say(f"clipswarm: {exc} (report: {refused_path(report)})")
        return 1
    except FlightAborted as exc:
        _say(f"clipswarm: flight not started: {exc}")
        return 1
    except KeyboardInterrupt:
        _say("clipswarm: interrupted before the flight started")
        return 1
    except GcsError as exc:
        _say(f"clipswarm: {exc}")
        return 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    r = outcome.report or {}
    cp = r.get("closest_pair") or {}
    _say(f"\nlanded={r.get('landed')} flown={r.get('flown')} aborted={r.get('aborted')} crashed={r.get('crashed')} "
         f"left the show: {r.get('left_show')} closest pair {cp.get('distance_m')} m "
         f"(sysid {cp.get('a')}-{cp.get('b')} at {cp.get('t_s')} s) tracking rms mean "
         f"{r['tracking_summary']['rms_m_mean']} m max {r['tracking_summary']['max_m']} m; "
         f"report {report} (+ {png_path(report).name})")
    # 0 only when the show was flown as planned: every vehicle through its whole show, and all down
    return 0 if r.get("landed") and r.get("flown") and not r.get("aborted") else 1


def _load(args: argparse.Namespace, prog: str) -> bytes | None:
    from gcs.errors import ConfigError
    from gcs.signing import read_signing_key
    from shows.errors import ShowFileError
    from shows.io import check_output_path, read_show

    args.params = []
    for item in args.set_param:
        name, eq, value = item.partition("=")
        try:
            if not eq or not name.strip() or len(name.strip()) > 16 or not name.strip().isascii():
                raise ValueError
            number = float(value)
        except ValueError:
            raise ConfigError(f"--set-param must be NAME=VALUE (name up to 16 characters), got {item!r}") from None
        if not math.isfinite(number) or abs(number) > 1e7:
            raise ConfigError(f"--set-param {name.strip()}: value must be finite and within ±1e7, got {value!r}")
        args.params.append((name.strip(), number))
    try:
        args.show_obj = read_show(args.show)
    except (ShowFileError, OSError) as exc:
        raise ConfigError(str(exc)) from exc
    refuse_unsafe(args.show_obj, args.show)
    try:
        for out in (args.report, args.rerun):
            if out is not None:
                check_output_path(out, "--report" if out is args.report else "--rerun")
    except OSError as exc:
        raise ConfigError(str(exc)) from exc
    return read_signing_key(args.signing_key) if args.signing_key else None


def refuse_unsafe(show, path: Path) -> None:  # noqa: ANN001 - shows.model.Show
    """Raise ConfigError when ``show`` breaks its own safety envelope (what ``clipswarm check`` reports):
    nothing flies a show that the check rejects."""
    from gcs.errors import ConfigError
    from shows.safety import check_show

    report = check_show(show)
    if not report.ok:
        first = report.violations[0]
        more = f" and {len(report.violations) - 1} more" if len(report.violations) > 1 else ""
        raise ConfigError(f"{path}: the show fails its safety check ({first.describe()}{more}; "
                          "see clipswarm check); nothing was flown")


def fly_main(argv: list[str]) -> int:
    """``clipswarm fly show.json --fleet udpout:127.0.0.1:14550+N``; exit 0 when flown and landed."""
    from gcs.errors import ConfigError
    from gcs.links import parse_fleet
    from gcs.options import FlagParser

    p = FlagParser(prog="clipswarm fly", description="Fly a show over MAVLink: pre-flight, "
                                "GUIDED, arm, takeoff, ORCA-corrected setpoints and LED colours, landing.")
    _common(p)
    p.add_argument("--fleet", action="append", required=True,
                   help="vehicles: KIND:HOST:PORT[+N], KIND udpout, udpin, tcp or tcpin as pymavlink names them (N ports from the base; vehicle k, from 0, has sysid k + 1, and past --network-size vehicles sysid k %% N + 1 on network k // N), e.g. udpin:127.0.0.1:14550+3 for ArduPilot SITL --serial0 udpclient:127.0.0.1:14550; repeatable")
    from gcs.flightdata import FlightConfig

    p.add_argument("--speedup", type=float, default=FlightConfig.speedup,
                   help="show seconds per wall second (default: %(default)s) [> 0 and <= 100]")
    p.add_argument("--clock", choices=("wall", "vehicle"), default=FlightConfig.clock,
                   help="show clock: wall, or follow the vehicles' clocks (default: %(default)s)")
    p.add_argument("--origin", help="show origin LAT,LON (default: the show's, else fitted to the homes)")
    args = p.parse_args(glue_negative(argv, ("--origin",)))
    try:
        configs = _configs(args, args.speedup, args.clock)
        key = _load(args, "fly")
        addresses = parse_fleet(args.fleet)
        args.origin_ll = parse_origin(args.origin) if args.origin else None
    except ConfigError as exc:
        _say(f"clipswarm fly: {exc}")
        return 2
    return _run(args, addresses, key, configs)


#: the fleet's own output lines repeated after a rehearsal (the SITL is a separate program: it speaks text)
FLEET_NOTICE_WORDS = ("fault", "failsafe", "crash")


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


def parse_origin(text: str) -> tuple[float, float]:
    """``--origin LAT,LON`` -> (lat_deg, lon_deg); ConfigError unless both are finite and on the globe."""
    from gcs.errors import ConfigError

    try:
        lat, lon = (float(x) for x in text.split(","))
    except ValueError as exc:
        raise ConfigError(f"--origin must be LAT,LON, got {text!r}") from exc
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0 and math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ConfigError(f"--origin: latitude must be in [-90, 90] and longitude in [-180, 180] degrees, got {text!r}")
    return lat, lon


def _rehearse_ardupilot(args: argparse.Namespace, binary: Path, rcfg, key: bytes | None, configs: tuple) -> int:
    """``rehearse --autopilot arducopter:PATH``: ArduPilot SITL instances, wait until armable, fly."""
    import dataclasses

    from gcs.ardupilot import ArduPilotFleet, wait_armable
    from gcs.errors import GcsError

    flight_cfg, pre_cfg, link_cfg = configs
    try:
        with ArduPilotFleet(binary, args.show_obj, rcfg.base_port) as fleet:
            _say(f"started {len(fleet.procs)} ArduPilot SITL instance(s) of {binary}; waiting until armable (EKF on GPS)")
            wait_armable(fleet.addresses(), rcfg.start_timeout_s + 120.0)
            return _run(args, fleet.addresses(), key, (flight_cfg, dataclasses.replace(pre_cfg), link_cfg),
                        extra={"rehearsal": {"autopilot": str(binary), "speedup": 1.0}})
    except GcsError as exc:
        _say(f"clipswarm rehearse: {exc}")
        return 1


def _network_size(link_cfg) -> int | None:  # noqa: ANN001 - gcs.links.LinkConfig
    """``--network-size`` for the fleet a rehearsal starts: None (the fleet's default, 250) unless set."""
    from gcs.links import MAX_PER_NETWORK

    return None if link_cfg.network_size == MAX_PER_NETWORK else int(link_cfg.network_size)


def rehearse_main(argv: list[str]) -> int:
    """``clipswarm rehearse show.json``: start a SITL fleet with the show's homes, fly it, stop it, report."""
    from gcs.errors import ConfigError, GcsError
    from gcs.options import FlagParser, add_options, build
    from gcs.rehearse import FaultFeeder, RehearsalConfig, SitlProcess, read_faults
    from shows.errors import SettingError

    p = FlagParser(prog="clipswarm rehearse", description="Rehearse a show against a simulated "
                                "JSBSim fleet (clipswarm sitl) started with the show's homes.")
    _common(p)
    from shows.flags import path_arg

    p.add_argument("--faults", type=path_arg, help="faults file (JSON lines or specs as clipswarm sitl reads; at_s "
                   "in show seconds), e.g. {\"kind\": \"link_loss\", \"sysid\": 3, \"at_s\": 30, \"duration_s\": 10}")
    p.add_argument("--autopilot", help="arducopter:PATH: rehearse on N instances of this ArduPilot Copter SITL "
                   "binary (stock copter.parm, serial0 udpclient to 127.0.0.1, homes from the show, real time) "
                   "instead of the JSBSim fleet (default)")
    add_options(p, RehearsalConfig)
    args = p.parse_args(argv)
    try:
        try:
            rcfg = build(RehearsalConfig, args)
        except SettingError as exc:
            raise ConfigError(str(exc)) from None
        binary = None
        if args.autopilot:
            from gcs.ardupilot import parse_autopilot

            binary = parse_autopilot(args.autopilot)
            if args.faults:
                raise ConfigError("--faults: fault injection needs the JSBSim fleet (not --autopilot)")
        configs = _configs(args, 1.0 if binary else rcfg.speedup, "wall" if binary else "vehicle")
        key = _load(args, "rehearse")
        faults = read_faults(args.faults) if args.faults else []
    except ConfigError as exc:
        _say(f"clipswarm rehearse: {exc}")
        return 2
    if binary is not None:
        return _rehearse_ardupilot(args, binary, rcfg, key, configs)
    n = args.show_obj.drone_count
    with tempfile.TemporaryDirectory(prefix="clipswarm-rehearse-") as tmp:
        control = Path(tmp) / "faults.ctl"
        control.write_text("", encoding="utf-8")
        feeder = FaultFeeder(faults, control)
        try:
            with SitlProcess(args.show, n, rcfg, control, args.signing_key, network_size=_network_size(configs[2])) as sitl:
                addresses = [("127.0.0.1", rcfg.base_port + i) for i in range(n)]
                code = _run(args, addresses, key, configs, on_tick=feeder,
                            extra={"rehearsal": {"speedup": rcfg.speedup, "faults": feeder.injected,
                                                 "wind_m_s": rcfg.wind_m_s, "loss": rcfg.loss,
                                                 "loss_side": "vehicle (sitl packet_loss fault)"}})
                sitl_notes = [line for line in sitl.lines if any(w in line.lower() for w in FLEET_NOTICE_WORDS)]
        except GcsError as exc:
            _say(f"clipswarm rehearse: {exc}")
            return 1
    if sitl_notes and not args.quiet:
        _say("fleet notices:\n  " + "\n  ".join(sitl_notes[-20:]))
    return code
