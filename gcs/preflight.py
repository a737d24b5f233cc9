"""Pre-flight: every drone of the show present, armable, battery sufficient, and within the takeoff
tolerance (3 m, Skybrush's SHOW_TAKEOFF_ERR) of its home in the show; a report, and a refusal."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.autopilot import apply_needs, show_needs
from gcs.frames import FrameMap, homes_fitted, homes_from_origin
from gcs.links import Fleet, Link, VehicleState
from gcs.streams import StreamRequests, show_streams, silence_cause, stream_problems
from shows.flags import bounded, validate
from shows.model import Show


@dataclass(frozen=True)
class PreflightConfig:
    """Pre-flight limits."""

    home_tolerance_m: float = bounded(3.0, gt=0, le=100, unit="m")
    """A vehicle must stand this close to its home in the show (horizontal distance)."""
    min_battery_pct: float = bounded(50.0, ge=0, le=1000, unit="%")
    """Remaining battery below this refuses the flight (above 100: every vehicle is refused)."""
    connect_timeout_s: float = bounded(10.0, gt=0, le=3600, unit="s")
    """Wait this long (wall clock) for every vehicle's heartbeat, position and home."""
    prearm_reason_wait_s: float = bounded(31.0, ge=0, le=3600, unit="s")
    """Wait up to this long (the vehicle's clock) for a non-armable vehicle's PreArm text (said every 30 s)."""
    raise_speed_params: bool = True
    """Raise WPNAV_SPEED_UP/DN (PARAM_SET) where below the show's vertical speeds (envelope or need)."""
    set_show_params: bool = True
    """Set what a show needs where a vehicle differs (PARAM_SET, reported): NTF_LED_OVERRIDE=1, FS_GCS_ENABLE=5 (land), WPNAV_ACCEL/WPNAV_ACCEL_Z to the show's accelerations, PSC_JERK_XY >= 10 and PSC_JERK_Z >= 20 m/s^3; off: refuse, naming the parameter."""

    def __post_init__(self) -> None:
        validate(self)


@dataclass
class VehicleCheck:
    """Checks of one vehicle; ``problems`` empty means ready."""

    sysid: int
    present: bool = False
    mode: str = ""
    armed: bool = False
    battery_pct: float | None = None
    prearm_ok: bool | None = None
    home_error_m: float | None = None
    problems: list[str] = field(default_factory=list)


@dataclass
class PreflightReport:
    """All checks; ``frame`` maps local NED to the show frame (None when homes were unknown)."""

    vehicles: list[VehicleCheck]
    frame: FrameMap | None
    origin: str
    #: things an operator should know that do not refuse the flight
    warnings: list[str] = field(default_factory=list)
    #: what the pre-flight changed, as (sysid, kind, text): the speed parameters it raised
    events: list[tuple[int, str, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when every vehicle passed."""
        return all(not v.problems for v in self.vehicles)

    def summary(self) -> str:
        """One line: how many passed and the first problems."""
        bad = [v for v in self.vehicles if v.problems]
        if not bad:
            return f"pre-flight: all {len(self.vehicles)} vehicles ready"
        first = "; ".join(f"sysid {v.sysid}: {v.problems[0]}" for v in bad[:3])
        more = f" (+{len(bad) - 3} more)" if len(bad) > 3 else ""
        return f"pre-flight refused: {len(bad)} of {len(self.vehicles)} vehicles not ready: {first}{more}"

    def table(self) -> str:
        """A text table, one line per vehicle."""
        lines = [f"{'sysid':>5} {'mode':<9} {'batt%':>6} {'home err m':>10}  status"]
        for v in self.vehicles:
            b = "-" if v.battery_pct is None else f"{v.battery_pct:.0f}"
            h = "-" if v.home_error_m is None else f"{v.home_error_m:.2f}"
            lines.append(f"{v.sysid:>5} {v.mode or '-':<9} {b:>6} {h:>10}  {'; '.join(v.problems) or 'ready'}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {"ok": self.ok, "origin": self.origin, "warnings": self.warnings,
                "events": [{"sysid": s, "kind": k, "text": t} for s, k, t in self.events],
                "vehicles": [dict(vars(v)) for v in self.vehicles]}


def _ready(fleet: Fleet) -> bool:
    return all(
        link.state.heartbeat_wall_s > -math.inf and link.state.pos_ned_m is not None
        and link.state.home_lat_lon_deg is not None and link.state.battery_pct is not None
        and link.state.gps_fix >= 3 and link.state.origin_lat_lon_deg is not None
        for link in fleet.links
    )


def prearm_text(st: VehicleState) -> str:
    """The latest "PreArm: ..." STATUSTEXT the vehicle said ('' if none)."""
    return st.last_text(prefix="PreArm")


def _wait_prearm_reasons(fleet: Fleet, wait_s: float) -> None:
    """Give every vehicle that fails its pre-arm checks (SYS_STATUS) up to ``wait_s`` of its own clock
    to say why (ArduPilot repeats its PreArm text every 30 s while disarmed)."""
    quiet = [lk for lk in fleet.links if lk.state.prearm_ok is False and not prearm_text(lk.state)]
    if not quiet or wait_s <= 0:
        return
    start = {lk.sysid: lk.state.boot_time_s for lk in quiet}

    def waited(lk: Link) -> bool:
        now, then = lk.state.boot_time_s, start[lk.sysid]
        return now is not None and then is not None and now - then >= wait_s

    def said() -> bool:
        return all(prearm_text(lk.state) or waited(lk) for lk in quiet)

    fleet.wait(said, wait_s + 1.0)  # wall cap: a vehicle's clock runs at least at real time


def run_preflight(fleet: Fleet, show: Show, config: PreflightConfig | None = None,
                  origin_lat_lon_deg: tuple[float, float] | None = None,
                  fixed: tuple[str, ...] = (), onboard: bool = False, speedup: float = 1.0) -> PreflightReport:
    """Wait for telemetry from every vehicle (up to the connect timeout), then check each one, and
    raise WPNAV_SPEED_UP/DN to the show's vertical speeds (see :func:`speed_params`; not those named
    in ``fixed``, which the operator set). ``onboard``: the vehicles will fly the show themselves (see
    :func:`gcs.autopilot.show_needs`). ``speedup``: show seconds per wall second of a simulated fleet;
    below 1 the stream rates are judged per second of its time.

    The show frame is anchored at ``origin_lat_lon_deg``, else at the show's geodetic origin, else
    fitted to the show's homes (see :func:`gcs.frames.homes_fitted`).
    """
    cfg = config or PreflightConfig()
    n = show.drone_count
    req = StreamRequests(fleet, show_streams(fleet.cfg.telemetry_hz), speedup)
    req.send()

    def ready() -> bool:
        req.ask_reachable()  # a vehicle that connects late (tcpin:) is asked once it has
        return _ready(fleet)

    fleet.wait(ready, cfg.connect_timeout_s)
    req.wait_measurable(cfg.connect_timeout_s)
    _wait_prearm_reasons(fleet, cfg.prearm_reason_wait_s)
    checks = [VehicleCheck(link.sysid) for link in fleet.links]
    if len(fleet) != n:
        for c in checks:
            c.problems.append(f"the fleet has {len(fleet)} vehicles, the show {n} drones")
    homes_show = np.array([d.home_m for d in show.drones], dtype=np.float64)
    extra_warnings: list[str] = []
    for c, link in zip(checks, fleet.links, strict=True):
        st = link.state
        c.present = st.heartbeat_wall_s > -math.inf
        if not c.present:
            cause = silence_cause(link)
            c.problems.append(f"no heartbeat within {cfg.connect_timeout_s:g} s" + (f" ({cause})" if cause else ""))
            continue
        stream_bad, stream_warn = stream_problems(req, link)
        c.problems.extend(stream_bad)
        extra_warnings.extend(f"sysid {link.sysid}: {w}" for w in stream_warn)
        c.mode, c.armed, c.battery_pct, c.prearm_ok = st.mode_name, st.armed, st.battery_pct, st.prearm_ok
        if st.armed or not st.landed_state.maybe_down:
            c.problems.append("already armed or flying")
        if st.prearm_ok is False:
            c.problems.append("not armable: " + (prearm_text(st) or "pre-arm checks fail (no PreArm text heard)"))
        if st.battery_pct is None and not any(p.startswith("SYS_STATUS") for p in c.problems):
            c.problems.append("battery not reported")
        elif st.battery_pct is not None and st.battery_pct < cfg.min_battery_pct:
            c.problems.append(f"battery {st.battery_pct:.0f}% < {cfg.min_battery_pct:g}%")
        if st.pos_ned_m is None:
            c.problems.append("no LOCAL_POSITION_NED")
        if st.gps_fix < 3 and st.arrivals.get("GPS_RAW_INT"):
            c.problems.append(f"no 3D GPS fix (fix type {st.gps_fix})")
        if st.home_lat_lon_deg is None and not any(p.startswith("no HOME_POSITION") for p in c.problems):
            c.problems.append("no HOME_POSITION")
    frame, origin = None, "unknown"
    known = all(link.state.origin_lat_lon_deg is not None and link.state.pos_ned_m is not None
                and link.state.home_lat_lon_deg is not None for link in fleet.links)
    if known and len(fleet) == n:
        frame, origin = show_frame(fleet, show, origin_lat_lon_deg)
        for i, (c, link) in enumerate(zip(checks, fleet.links, strict=True)):
            here = frame.ned_to_enu(i, np.array(link.state.pos_ned_m))
            c.home_error_m = float(np.hypot(*(here[:2] - homes_show[i, :2])))
            if c.home_error_m > cfg.home_tolerance_m:
                c.problems.append(f"{c.home_error_m:.1f} m from its show home (> {cfg.home_tolerance_m:g} m)")
    events, warnings = speed_params(fleet, show, checks, cfg.raise_speed_params, fixed)
    ev2, warn2 = apply_needs(fleet, show_needs(show, onboard), {c.sysid: c.problems for c in checks if c.present},
                             cfg.set_show_params, fixed)
    events, warnings = events + ev2, warnings + warn2
    return PreflightReport(checks, frame, origin, extra_warnings + warnings, events)


def show_frame(fleet: Fleet, show: Show, origin_lat_lon_deg: tuple[float, float] | None) -> tuple[FrameMap, str]:
    """Each vehicle's local frame placed in the show: its zero is the vehicle's EKF origin
    (GPS_GLOBAL_ORIGIN), which need not be its home (ArduPilot moves home at every arming, never the
    origin). Horizontal placement from the geodetic origins; heights relative to each vehicle's home
    (a show home has z = 0). Returns the map and how the show origin was chosen."""
    heading = show.frame.heading_deg
    homes_show = np.array([d.home_m for d in show.drones], dtype=np.float64)
    origins = np.array([link.state.origin_lat_lon_deg for link in fleet.links], dtype=np.float64)
    homes = np.array([link.state.home_lat_lon_deg for link in fleet.links], dtype=np.float64)
    if origin_lat_lon_deg is not None:
        anchor, how = origin_lat_lon_deg, "given"
    elif show.frame.origin_lat_deg is not None and show.frame.origin_lon_deg is not None:
        anchor, how = (show.frame.origin_lat_deg, show.frame.origin_lon_deg), "show"
    else:
        # fitted on the homes (where the vehicles stand), then the origins placed relative to them
        fit = homes_fitted(homes, homes_show, heading)
        ref_xy = homes_from_origin(homes[:1], float(homes[0, 0]), float(homes[0, 1]), heading)[0, :2]
        shift = fit[0, :2] - ref_xy
        zero = homes_from_origin(origins, float(homes[0, 0]), float(homes[0, 1]), heading)
        zero[:, :2] += shift
        zero[:, 2] = _origin_heights(fleet)
        return FrameMap(zero, heading), "fitted to the show's homes"
    zero = homes_from_origin(origins, anchor[0], anchor[1], heading)
    zero[:, 2] = _origin_heights(fleet)
    return FrameMap(zero, heading), how


def _origin_heights(fleet: Fleet) -> np.ndarray:
    """(N,) each vehicle's EKF origin above its home, metres (0 where either altitude is unknown)."""
    out = []
    for link in fleet.links:
        st = link.state
        ok = st.origin_alt_amsl_m is not None and st.home_alt_amsl_m is not None
        out.append(st.origin_alt_amsl_m - st.home_alt_amsl_m if ok else 0.0)  # type: ignore[operator]
    return np.array(out, dtype=np.float64)


#: ArduPilot's vertical speed limits in GUIDED (cm/s), and the sign of the show's vertical velocity each covers
SPEED_PARAMS = {"WPNAV_SPEED_UP": 1.0, "WPNAV_SPEED_DN": -1.0}


def vertical_speeds(show: Show) -> dict[str, float]:
    """The vertical speed (m/s) each of SPEED_PARAMS must allow: the show's envelope, or what its
    trajectories need where that is more."""
    need = dict.fromkeys(SPEED_PARAMS, 0.0)
    t = np.arange(0.0, show.duration_s, 0.1)
    if len(t) >= 2:
        _, vel, _ = show.sample_positions(t)
        need = {name: float((sign * vel[:, :, 2]).max()) for name, sign in SPEED_PARAMS.items()}
    return {name: max(v, show.safety.max_speed_z_m_s) for name, v in need.items()}


def speed_params(fleet: Fleet, show: Show, checks: list[VehicleCheck], raise_them: bool = True,
                 fixed: tuple[str, ...] = ()) -> tuple[list[tuple[int, str, str]], list[str]]:
    """Read WPNAV_SPEED_UP/DN of every vehicle; where one is below the show's vertical speed, raise it
    by PARAM_SET (confirmed by PARAM_VALUE) as a show's firmware is configured.

    Names in ``fixed`` (set explicitly by the operator) and everything when ``raise_them`` is False
    are only compared (a warning). A vehicle that refuses a raise gets a problem in ``checks``; one
    that does not report the parameter, a warning. Returns (events as (sysid, kind, text), warnings).
    """
    events: list[tuple[int, str, str]] = []
    warnings: list[str] = []
    for name, speed in vertical_speeds(show).items():
        target = math.ceil(speed * 100.0 - 1e-6)  # cm/s
        got = fleet.read_param(name)
        slow = sorted(s for s, v in got.items() if v < target - 0.5)
        if name in fixed or not raise_them:
            if slow:
                warnings.append(f"{name} {got[slow[0]] / 100:.2f} m/s on {len(slow)} vehicle(s) (sysid {slow[0]}...) "
                                f"is below the show's {speed:.2f} m/s: they will lag")
            continue
        silent = [c.sysid for c in checks if c.present and c.sysid not in got]
        if silent:  # not ArduPilot (or its answers were lost): the limit is unknown, not known too low
            warnings.append(f"{name} not reported by {len(silent)} vehicle(s) (sysid {silent[0]}...): "
                            f"cannot check it against the show's {speed:.2f} m/s")
        if not slow:
            continue
        refused = set(fleet.set_param(name, float(target), slow))
        for sysid in slow:
            old = got[sysid]
            if sysid in refused:
                now = fleet.link(sysid).state.params.get(name)
                reads = "no PARAM_VALUE" if now is None else f"it reads {now:g}"
                checks[sysid - 1].problems.append(
                    f"refused PARAM_SET {name}={target} (show's vertical speed {speed:.2f} m/s; {reads})")
            else:
                events.append((sysid, "param_set", f"{name} {old:g} -> {target} cm/s (show's vertical speed {speed:.2f} m/s)"))
    return events, warnings
