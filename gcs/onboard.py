"""Onboard show playback: each vehicle flies its own uploaded show (Skybrush's drone show mode); the
ground station uploads, configures, sets one start time, then monitors and intervenes.

The protocol is Skybrush's (see :mod:`gcs.showproto`): per vehicle, the drone's ``.skyb`` over MAVLink
FTP to ``/collmot/show.skyb`` (CRC-checked, resumed on loss: :mod:`gcs.ftp`); origin, orientation and
AMSL by MAV_CMD_USER_2 (SHOW_ORIGIN_* parameters where the firmware does not know it); reload
(MAV_CMD_USER_1); the DRONE_SHOW flight mode (127); the start as GPS time of week and the
authorisation in a DATA16 START_CONFIG, sent again until each vehicle's show status (DATA16 0x5B,
asked for at 1-2 Hz with the position) confirms it. The firmware arms itself 8 s before its takeoff,
takes off, flies and lands by itself.

Monitoring and intervention are stream mode's (:class:`gcs.flight.Flight`, :class:`gcs.roles.Roles`):
the same roles, drift flag and bubble fence (LAND), the vehicle's own failsafes, link loss, the same
operator abort (each flying vehicle is switched to GUIDED and flown to its landing column by
setpoints, avoiding the others by ORCA; a second abort lands everyone where they are), the same record,
report and Rerun recording. What differs: no setpoints while a vehicle flies its show, no LED
commands (the recording takes the colours the vehicles report), a lost link leaves the vehicle flying
its show (FS_GCS_ENABLE 0, as Skybrush's firmware is flown), and a vehicle that does not confirm the
start or does not take off at its time is held on the ground (authorisation revoked, disarmed).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs import showproto as sp
from gcs.clock import ShowClock
from gcs.errors import FlightAborted
from gcs.flight import Flight
from gcs.flightdata import Event, FlightConfig, OnboardConfig, Role
from gcs.frames import EARTH_RADIUS_M, FrameMap, show_xy_to_ne
from gcs.ftp import FtpConfig, UploadResult, upload_fleet
from gcs.links import Fleet, LandedState, VehicleState
from gcs.roles import DISARM, Roles
from shows.model import Show
from shows.skybrush import orientation_deg

#: MAV_RESULT values that mean "this firmware does not know USER_2": fall back to parameters
_UNSUPPORTED = (mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_DENIED)
_AUTH = {"live": sp.Authorization.LIVE, "rehearsal": sp.Authorization.REHEARSAL}


def show_origin_lat_lon(fleet: Fleet, frame: FrameMap) -> tuple[float, float]:
    """The geodetic point of the show frame's (0, 0) from the pre-flight's frame (vehicle 1's EKF origin
    sits at ``frame.home_enu_m[0]``); the inverse of :func:`gcs.frames.latlon_to_ne_m`."""
    st = fleet.links[0].state
    if st.origin_lat_lon_deg is None:
        raise FlightAborted(f"vehicle sysid {st.sysid}: no EKF origin (GPS_GLOBAL_ORIGIN): the show origin is unknown")
    lat0, lon0 = st.origin_lat_lon_deg
    n, e = show_xy_to_ne(-np.asarray(frame.home_enu_m[0, :2], dtype=np.float64), frame.heading_deg)
    lat = lat0 + math.degrees(float(n) / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(float(e) / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon


def vehicle_unix_s(st: VehicleState, speedup: float, now_wall_s: float, extrapolate_s: float = 0.5) -> float | None:
    """The vehicle's UTC now (unix seconds) from its last SYSTEM_TIME, advanced by its boot clock
    (LOCAL_POSITION_NED, advanced by at most ``extrapolate_s`` since it came); without a newer
    position, the SYSTEM_TIME as it is."""
    if st.system_time_unix_s is None or st.system_time_boot_s is None:
        return None
    boot = st.boot_time_s if st.boot_time_s is not None and st.boot_time_s >= st.system_time_boot_s else None
    if boot is None:
        return st.system_time_unix_s  # (when it came is not kept: at most one SYSTEM_TIME period old)
    return (st.system_time_unix_s + (boot - st.system_time_boot_s)
            + min(speedup * max(0.0, now_wall_s - st.pos_wall_s), extrapolate_s))


class OnboardRoles(Roles):
    """Stream mode's role machine for vehicles that fly themselves: no NAV_TAKEOFF and no LAND at the
    end of the show (the firmware does both), its DRONE_SHOW mode and show stage watched for its own
    failsafes, late vehicles held on the ground, the abort flown in GUIDED."""


    def __init__(self, cfg: FlightConfig, onboard: OnboardConfig, tl, states: Sequence[VehicleState], commander,
                 event: Callable[[int, str, str], None], status: Callable[[int], sp.ShowStatus | None],
                 hold: Callable[[int], None], monotonic: Callable[[], float] = time.monotonic) -> None:
        super().__init__(cfg, tl, states, commander, event, monotonic)
        self.onboard, self.status, self.hold = onboard, status, hold
        #: vehicles held on the ground because they missed the start
        self.missed = np.zeros(len(states), bool)
        #: vehicles whose link was lost while they flew their show (they went on unheard)
        self.unheard = np.zeros(len(states), bool)

    def lost_text(self, i: int) -> str:
        """A vehicle in the air flies on; one on the ground takes off at its time if it has it."""
        if Role(self.role[i]) == Role.GROUND:
            return "no telemetry before its takeoff: it takes off at its start time if it has it (watched for)"
        return "no telemetry: it flies its show onboard (as the firmware does), unheard; avoided as an obstacle"

    def links(self, alive: np.ndarray) -> None:
        """Stream mode's link watch; a vehicle lost in its show is noted (it flies on, unheard)."""
        super().links(alive)
        self.unheard |= self.lost & self.is_(Role.TAKEOFF, Role.SHOW)

    def hold_on_ground(self, i: int, why: str) -> None:
        """Vehicle ``i`` will not fly: OUT, authorisation revoked, disarmed, ``missed_start`` reported."""
        self.role[i] = Role.OUT
        self.missed[i] = True
        self.event(self.sysid(i), "missed_start", f"{why}: held on the ground (authorisation revoked, disarm sent)")
        self.hold(i)
        self.cmd.send_command(self.sysid(i), mavlink.MAV_CMD_COMPONENT_ARM_DISARM, DISARM)

    def _airborne(self, i: int, st: VehicleState) -> bool:
        s = self.status(i)
        return st.landed_state.airborne or (s is not None and s.stage in (sp.Stage.TAKEOFF, sp.Stage.PERFORMING))

    def _ground(self, i: int, st: VehicleState, t: float) -> None:
        if not np.isfinite(self.tl.liftoff_s[i]):
            super()._ground(i, st, t)  # nothing to fly: OUT (disarmed)
            self.hold(i)
        elif self._airborne(i, st):
            self.role[i] = Role.TAKEOFF
        elif t > self.tl.liftoff_s[i] + self.onboard.late_start_s:
            s = self.status(i)
            stage = s.stage.name if s is not None else "no status"
            self.hold_on_ground(i, f"still on the ground {t - self.tl.liftoff_s[i]:.1f} s after its takeoff time "
                                f"(show stage {stage}, {'armed' if st.armed else 'disarmed'})")

    def _left_us(self, i: int, st: VehicleState) -> bool:
        if super()._left_us(i, st):
            return True
        r = Role(self.role[i])
        s = self.status(i)
        allowed = (sp.DRONE_SHOW_MODE,) if r == Role.SHOW else (sp.DRONE_SHOW_MODE, 4)  # ABORT: GUIDED too
        why = ""
        if st.custom_mode not in allowed and st.custom_mode >= 0:
            why = f"vehicle switched to {st.mode_name}"
        elif r == Role.SHOW and s is not None and s.stage in sp.OWN_FAILSAFE_STAGES:
            why = f"its show stage is {s.stage.name}"
        if not why:
            return False
        self.role[i] = Role.FAILSAFE
        said = st.last_text(self._mono() - self.cfg.failsafe_text_s)
        self.event(st.sysid, "vehicle_failsafe", why + (f": {said}" if said else ""))
        return True

    def _on_ground(self, i: int, st: VehicleState) -> bool:
        """Stream mode's height rule, or the vehicle's own word: its show stage LANDED or its landed state
        ON_GROUND, with a sanity check of its position: below ``landed_alt_m`` (the fork's SITL altitude
        creeps 2-5 m in show mode) and still (below ``landed_speed_m_s``; falling disarmed is not down)."""
        if super()._on_ground(i, st):
            return True
        s = self.status(i)
        says = (s is not None and s.stage == sp.Stage.LANDED) or st.landed_state == LandedState.ON_GROUND
        if not says or st.pos_ned_m is None:
            return False
        still = max(abs(v) for v in st.vel_ned_m_s) < self.onboard.landed_speed_m_s
        return still and -st.pos_ned_m[2] < self.onboard.landed_alt_m

    def _climb(self, i: int, t: float, z: float) -> None:
        """The vehicle flies its show once its stage says PERFORMING (its own takeoff ends at
        SHOW_TAKEOFF_ALT); without a status, stream mode's altitude rule. The takeoff timeout as there."""
        s = self.status(i)
        if s is None:
            super()._climb(i, t, z)
        elif s.stage == sp.Stage.PERFORMING:
            self.role[i] = Role.SHOW
        elif t - self.tl.liftoff_s[i] > self.cfg.takeoff_timeout_s:
            self.land(i, Role.FAILSAFE, "takeoff_timeout", f"still climbing at {z:.1f} m (show stage {s.stage.name}): LAND")

    def end_of_show(self, i: int) -> None:
        """The firmware lands by itself at the end of its trajectory: only the role changes."""
        self.role[i] = Role.LAND

    def abort(self, pos: np.ndarray) -> None:
        """Stream mode's abort; the vehicles sent to their landing column go GUIDED first (setpoints act
        only there), and those kept on the ground lose their authorisation."""
        before = self.role.copy()
        super().abort(pos)
        for i in np.flatnonzero((self.role == Role.ABORT) & (before != Role.ABORT)):
            self.cmd.set_mode(self.sysid(int(i)), "GUIDED", done=self._report_failure)
        for i in np.flatnonzero((self.role == Role.OUT) & (before == Role.GROUND)):
            self.hold(int(i))


class OnboardFlight(Flight):
    """Flies ``show`` onboard: ``payloads[i]`` is vehicle i's ``.skyb``; ``upload(fleet, payloads)``
    puts them on the vehicles (:func:`ftp_upload` by default) and returns each one's result by sysid."""

    def __init__(self, fleet: Fleet, show: Show, frame: FrameMap, config: FlightConfig | None = None,
                 payloads: Sequence[bytes] = (),
                 upload: Callable[[Fleet, Sequence[bytes]], dict[int, UploadResult]] | None = None,
                 on_progress: Callable[[dict], None] | None = None,
                 on_event: Callable[[Event], None] | None = None,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.onb = (config or FlightConfig()).onboard
        self._status_cache: dict[int, tuple[float, sp.ShowStatus]] = {}
        super().__init__(fleet, show, frame, config, on_progress, on_event, monotonic)
        # positions come at 1-2 Hz: the vehicle clock extrapolates over one period (stream mode's 0.2 s
        # cap made the show clock lag the vehicles' by up to 0.3 s)
        period_s = 1.0 / self.onb.position_hz
        self.clock = ShowClock(fleet, self.cfg.speedup, self.cfg.clock, monotonic=monotonic,
                               extrapolate_s=period_s, fresh_wall_s=max(1.0, 2.0 * period_s / self.cfg.speedup))
        self.payloads = list(payloads)
        self.upload = upload or (lambda fleet, data: ftp_upload(fleet, data, self.onb.ftp))
        self.auth = _AUTH[self.onb.auth]
        self.start_unix_s: float | None = None
        self.confirmed = np.zeros(self.n, bool)
        self._last_sent = np.full(self.n, -np.inf)
        self._revoked: set[int] = set()
        #: per vehicle: its boot clock (s) at the show start, and how many of its LED reports are recorded
        self.boot0_s = np.full(self.n, np.nan)
        self._led_seen = np.full(self.n, -np.inf)
        self._led_last: dict[int, tuple[int, int, int]] = {}
        self.led_source = "none"
        self._sample_wall = np.full(self.n, -np.inf)
        self._sample_pos = np.full((self.n, 3), np.nan)
        self._sample_plan = np.full((self.n, 3), np.nan)
        self.onboard_report: dict = {}

    def _make_roles(self, monotonic: Callable[[], float]) -> Roles:
        return OnboardRoles(self.cfg, self.onb, self.tl, [link.state for link in self.fleet.links], self.fleet,
                            self.event, self.status, self._hold, monotonic)

    # ------------------------------------------------------------------ status
    def status(self, i: int) -> sp.ShowStatus | None:
        """Vehicle ``i``'s latest show status (None: none heard)."""
        st = self.fleet.links[i].state
        if st.show_status is None:
            return None
        hit = self._status_cache.get(i)
        if hit is None or hit[0] != st.show_status_wall_s:
            hit = (st.show_status_wall_s, sp.decode_status(st.show_status))
            self._status_cache[i] = hit
        return hit[1]

    def _send_start(self, i: int, auth: sp.Authorization) -> None:
        link = self.fleet.links[i]
        now = (self.start_unix_s or 0.0) + self.t  # the show clock says it (never raises mid-show)
        link.data16(sp.CUSTOM_PACKET_TYPE, sp.start_config(self.start_unix_s if auth else None, auth, now))
        self._last_sent[i] = self.t

    def _hold(self, i: int) -> None:
        """Revoke vehicle ``i``'s authorisation and clear its start (sent again with every resend)."""
        self._revoked.add(i)
        if self.start_unix_s is not None:
            self._send_start(i, sp.Authorization.REVOKED)

    # ------------------------------------------------------------------ before the show
    def _prepare(self) -> float:
        """Streams, upload, origin, reload, DRONE_SHOW, loaded, start time; returns the clock's start."""
        fleet, onb = self.fleet, self.onb
        self._all_or_abort("stream requests", [
            (link.sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msg, 1e6 / hz)) for link in fleet.links
            for msg, hz in ((mavlink.MAVLINK_MSG_ID_DATA16, onb.status_hz),
                            (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, onb.position_hz),
                            (mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, 1.0))])
        self._upload()
        self._configure_origin()
        self._all_or_abort("reload the show (USER_1)", [(link.sysid, mavlink.MAV_CMD_USER_1, (float(sp.RELOAD_SHOW),))
                                                        for link in fleet.links])
        self._all_or_abort("set mode DRONE_SHOW", [
            (link.sysid, mavlink.MAV_CMD_DO_SET_MODE, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, sp.DRONE_SHOW_MODE))
            for link in fleet.links])
        self._wait_loaded()
        return self._schedule()

    def _upload(self) -> None:
        if len(self.payloads) != self.n:
            raise FlightAborted(f"onboard: {len(self.payloads)} show file(s) for {self.n} vehicles")
        t0 = time.monotonic()
        results = self.upload(self.fleet, self.payloads)
        failed = {s: str(r.error) for s, r in results.items() if not r.ok}
        self.onboard_report["upload_s"] = round(time.monotonic() - t0, 3)
        self.onboard_report["upload_bytes"] = int(sum(len(p) for p in self.payloads))
        self.onboard_report["upload_retries"] = int(sum(r.retries for r in results.values()))
        self.onboard_report["upload_resumes"] = int(sum(r.resumes for r in results.values()))
        for r in results.values():
            if r.ok and (r.retries or r.resumes):
                self.event(r.sysid, "retry", f"upload: {r.retries} request(s) sent again, {r.resumes} session(s) resumed")
        if failed:
            for sysid, why in sorted(failed.items()):
                self.event(sysid, "upload_failed", why)
            first = min(failed)
            raise FlightAborted(f"upload of the show to {sp.SHOW_PATH} failed for {len(failed)} vehicle(s): "
                                f"sysid {first}: {failed[first]}")
        self.event(0, "uploaded", f"{self.n} show file(s), {self.onboard_report['upload_bytes']} bytes, "
                   f"in {self.onboard_report['upload_s']:.1f} s")

    def _configure_origin(self) -> None:
        lat, lon = show_origin_lat_lon(self.fleet, self.frame)
        orient = orientation_deg(self.show.frame)  # the .skyb's frame: X right of the audience
        params, xyz = sp.origin_command(lat, lon, orient, None)
        self.onboard_report["origin"] = {"lat_deg": round(lat, 7), "lon_deg": round(lon, 7), "orientation_deg": orient}
        results = self._all_or_abort("show origin (USER_2)", [(link.sysid, mavlink.MAV_CMD_USER_2, params, xyz)
                                                              for link in self.fleet.links],
                                     accept=lambda r: r.result in _UNSUPPORTED)
        old = [r.sysid for r in results if not r.ok]
        for name, value in sp.origin_params(lat, lon, orient) if old else ():
            failed = self.fleet.set_param(name, value, old)
            if failed:
                self._disarm_all()
                raise FlightAborted(f"show origin: USER_2 unsupported and {name} not set on sysid {failed[0]}: "
                                    f"{self.fleet.param_refusal(failed[0], name)}")
        if old:
            self.event(0, "origin_params", f"USER_2 unsupported by sysid {old[:10]}: SHOW_ORIGIN_LAT/LNG, SHOW_ORIENTATION set")

    def _wait_loaded(self) -> None:
        def ready(i: int) -> bool:
            s = self.status(i)
            return s is not None and s.has_show and s.has_origin and s.has_orientation

        self.fleet.wait(lambda: all(ready(i) for i in range(self.n)), self.onb.load_timeout_s)
        bad = [i for i in range(self.n) if not ready(i)]
        if bad:
            s = self.status(bad[0])
            said = "no show status (DATA16) heard" if s is None else (
                f"status says show {'loaded' if s.has_show else 'not loaded'}, origin "
                f"{'set' if s.has_origin else 'not set'}, orientation {'set' if s.has_orientation else 'not set'}")
            raise FlightAborted(f"{len(bad)} vehicle(s) not ready to fly onboard after {self.onb.load_timeout_s:g} s: "
                                f"sysid {self.roles.sysid(bad[0])}: {said}")

    def _vehicle_unix_now(self) -> float:
        """UTC now as the fleet's clocks say (median); the wall clock when flying on it."""
        if self.cfg.clock == "wall":
            return time.time()
        now = time.monotonic()
        vals = [v for v in (vehicle_unix_s(link.state, self.cfg.speedup, now, self.clock.extrapolate_s)
                            for link in self.fleet.links)
                if v is not None]
        if not vals:
            raise FlightAborted("no vehicle reports its time (SYSTEM_TIME): the start time cannot be set on their clock")
        return float(np.median(vals))

    def _schedule(self) -> float:
        """The start time (whole GPS seconds, countdown_s from now), each vehicle's boot clock at it;
        returns the show time now, on the vehicles' clocks where the show clock follows them."""
        now = self._vehicle_unix_now()
        # whole seconds: what the firmware's SHOW_START_TIME keeps
        self.start_unix_s = float(math.ceil(now + self.onb.countdown_s))
        week, tow = sp.unix_to_gps_week_s(self.start_unix_s)
        t0 = now - self.start_unix_s
        for i, link in enumerate(self.fleet.links):
            st = link.state
            if st.system_time_unix_s is not None and st.system_time_boot_s is not None:
                self.boot0_s[i] = st.system_time_boot_s + (self.start_unix_s - st.system_time_unix_s)
        veh = self.clock.vehicle_time_s() if self.cfg.clock == "vehicle" else None
        if veh is not None and np.isfinite(self.boot0_s).any():
            # the show time as the boot clocks say it (each vehicle's own start on its own clock): no
            # SYSTEM_TIME-to-position timing enters the show clock
            t0 = veh - float(np.nanmedian(self.boot0_s))
        # sent by the first tick (and again until confirmed): a fault injected at the show clock's first
        # reading comes before it, as a link lost while the operator starts the show would
        self.onboard_report["start"] = {"gps_week": week, "gps_tow_s": round(tow, 3), "unix_s": self.start_unix_s,
                                        "countdown_s": round(-t0, 3), "auth": self.auth.name}
        self.event(0, "start_time", f"show start at GPS week {week} TOW {tow:.0f} s ({-t0:.1f} s from now), "
                   f"authorisation {self.auth.name}")
        return t0

    # ------------------------------------------------------------------ every tick
    def _confirm_start(self) -> None:
        """Resend the start to the vehicles that do not confirm it; hold those too late to."""
        tow = int(round(sp.unix_to_gps_week_s(self.start_unix_s or 0.0)[1])) % sp.SECONDS_PER_WEEK
        confirmed = self.confirmed
        for i in range(self.n):
            if confirmed[i] and i not in self._revoked:
                continue  # confirmed once is enough (no status decoded for it every tick)
            s = self.status(i)
            if i in self._revoked:
                if (s is None or s.authorised) and self.t - self._last_sent[i] >= self.onb.resend_s:
                    self._send_start(i, sp.Authorization.REVOKED)
                continue
            ok = s is not None and s.start_tow_s == tow and s.auth == self.auth
            if ok and not self.confirmed[i]:
                self.confirmed[i] = True
            if self.confirmed[i] or self.role[i] != Role.GROUND:
                continue
            if self.t > self.tl.liftoff_s[i] - self.onb.confirm_by_s:
                said = "no show status heard" if s is None else (
                    f"its status says start {s.start_tow_s}, authorisation {s.auth.name}")
                self._roles.hold_on_ground(i, f"start time (TOW {tow} s) and authorisation not confirmed "
                                           f"{self.onb.confirm_by_s:g} s before its takeoff ({said})")
            elif self.t - self._last_sent[i] >= self.onb.resend_s:
                self._send_start(i, self.auth)

    @property
    def _roles(self) -> OnboardRoles:
        assert isinstance(self.roles, OnboardRoles)
        return self.roles

    def tick(self) -> None:
        """One monitoring step: the start confirmed, then stream mode's tick (setpoints only to aborting
        vehicles), the colours the vehicles report recorded."""
        self._confirm_start()
        super().tick()

    def _commanded(self) -> np.ndarray:
        return (self.role == Role.ABORT) & ~self.lost

    def _record_tick(self, t: float, pos: np.ndarray, plan_pos: np.ndarray, corrected: np.ndarray) -> None:
        """Record each vehicle's last position as it came, against the plan at the time its own clock
        stamped it (not extrapolated to the tick: positions come at 1-2 Hz)."""
        sample_pos, sample_plan = self._samples(t)
        super()._record_tick(t, sample_pos, sample_plan, corrected)

    def _samples(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        rows: list[int] = []
        times: list[float] = []
        ned: list[tuple[float, float, float]] = []
        for i, link in enumerate(self.fleet.links):
            st = link.state
            if st.pos_ned_m is None or st.pos_wall_s == self._sample_wall[i]:
                continue
            self._sample_wall[i] = st.pos_wall_s
            own = st.boot_time_s - self.boot0_s[i] if st.boot_time_s is not None else math.nan
            rows.append(i)
            times.append(own if math.isfinite(own) else t)
            ned.append(st.pos_ned_m)
        if rows:  # the fresh ones together (one numpy pass, not one Trajectory.sample per vehicle)
            idx = np.array(rows)
            self._sample_pos[idx] = self.frame.ned_to_enu(idx, np.asarray(ned, dtype=np.float64))
            self._sample_plan[idx] = self.sampler.positions(idx, np.array(times))
        return self._sample_pos, self._sample_plan

    def _live(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        enu, v_enu, age, _alive = super()._live()
        return enu, v_enu, age, age <= self.onb.link_timeout_s

    def _leds(self, t: float) -> None:
        """Record the colours the vehicles report: DEBUG_VECT "rgb" on their own clock where they send it
        (Skybrush's MAVLink LED), else the show status's RGB565 colour when it changes."""
        rec = self.record
        for i, link in enumerate(self.fleet.links):
            st = link.state
            if st.led_reports and math.isfinite(self.boot0_s[i]):
                self.led_source = "DEBUG_VECT rgb"
                for boot_s, rgb in st.led_reports:
                    if boot_s <= self._led_seen[i]:
                        continue
                    self._led_seen[i] = boot_s
                    if self._led_last.get(i) != rgb:
                        self._led_last[i] = rgb
                        rec.led_sent.append((round(boot_s - float(self.boot0_s[i]), 4), i, *rgb))
                continue
            s = self.status(i)
            if s is not None and self._led_last.get(i) != s.rgb:
                self._led_last[i] = s.rgb
                if self.led_source == "none":
                    self.led_source = "show status RGB565"
                    rec.led_colour_tol = 8  # RGB565 keeps 5-6 bits a channel
                # the show time it arrived at (the tick may be up to one period later)
                arrived = t - max(0.0, self._mono() - st.show_status_wall_s) * self.cfg.speedup
                rec.led_sent.append((round(arrived, 4), i, *s.rgb))

    def report_extra(self) -> dict:
        """What the report adds in onboard mode: upload, origin, start, who missed it, who flew unheard."""
        roles = self._roles
        return {"mode": "onboard", **self.onboard_report,
                "missed_start": [self.roles.sysid(int(i)) for i in np.flatnonzero(roles.missed)],
                "flew_unheard": [self.roles.sysid(int(i)) for i in np.flatnonzero(roles.unheard)],
                "led_source": self.led_source}


def ftp_upload(fleet: Fleet, payloads: Sequence[bytes], config: FtpConfig | None = None) -> dict[int, UploadResult]:
    """Upload ``payloads[i]`` to vehicle i's :data:`gcs.showproto.SHOW_PATH` by MAVLink FTP (every vehicle
    at once, CRC-checked, resumed after a lost session: :func:`gcs.ftp.upload_fleet`); sysid -> result."""
    return upload_fleet(fleet, sp.SHOW_PATH, {link.sysid: bytes(p) for link, p in zip(fleet.links, payloads, strict=True)},
                        config=config)
