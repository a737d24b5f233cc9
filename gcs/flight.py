"""Flying a show: GUIDED, arm, synchronised takeoff, setpoints + LEDs on one show clock with online
ORCA, failsafes (lost link, drift, bubble fence, the vehicles' own), landing, operator abort.

One thread, non-blocking sockets: every tick reads telemetry, advances each vehicle's role, runs one
ORCA step over the whole fleet, sends a SET_POSITION_TARGET_LOCAL_NED to every vehicle it flies and
the LED_CONTROLs that are due, and records planned vs flown state for the report.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial import cKDTree

from gcs.clock import ShowClock
from gcs.errors import FlightAborted
from gcs.flightdata import FLYING, Event, FlightConfig, FlightRecord, Role
from gcs.frames import FrameMap
from gcs.links import COPTER_MODES, CommandResult, Fleet
from gcs.orca import OrcaCorrector
from gcs.plan import timeline
from shows.model import Show
from shows.sampler import FleetSampler


def _now_ms(wall0: float) -> int:
    return int((time.monotonic() - wall0) * 1000)


class Flight:
    """Flies ``show`` with ``fleet``; ``frame`` (from the pre-flight) maps every vehicle into the show."""

    def __init__(self, fleet: Fleet, show: Show, frame: FrameMap, config: FlightConfig | None = None,
                 on_progress: Callable[[dict], None] | None = None,
                 on_event: Callable[[Event], None] | None = None) -> None:
        self.fleet, self.show, self.frame = fleet, show, frame
        self.cfg = cfg = config or FlightConfig()
        self.n = n = show.drone_count
        self.sampler = FleetSampler(show)
        self.tl = timeline(show, cfg.takeoff_alt_m, cfg.landing_alt_m)
        self.dt_show_s = 1.0 / cfg.rate_hz
        self.orca = OrcaCorrector(n, self.dt_show_s, cfg.orca)
        self.clock = ShowClock(fleet, cfg.speedup, cfg.clock)
        self.on_progress, self.on_event = on_progress, on_event
        #: called with the show time at every tick (rehearsal fault injection)
        self.on_tick: Callable[[float], None] | None = None
        self.role = np.full(n, Role.GROUND, dtype=np.int8)
        self.lost = np.zeros(n, bool)
        self.drift_flagged = np.zeros(n, bool)
        self.abort_stage = np.zeros(n, np.int8)
        self.abort_z = np.zeros(n)
        self.led_last = np.full((n, 3), -1, dtype=np.int16)
        self.led_last_t = np.full(n, -np.inf)
        self.crashed = np.zeros(n, bool)
        self.takeoff_tries = np.zeros(n, int)
        #: flew its whole show: reached its own landing time in the show (or is not in the show's air)
        self.completed = np.zeros(n, bool)
        self.on_ground_armed_s = np.full(n, np.nan)
        self.record = FlightRecord([link.sysid for link in fleet.links])
        self.worst = (math.inf, 0, 0, 0.0)
        self._abort_requests = 0
        self._abort_reason = ""
        self._abort_hard = False
        self._wall0 = time.monotonic()
        self.t = 0.0

    # ------------------------------------------------------------------ control
    def request_abort(self, reason: str = "operator abort") -> None:
        """Ask for an abort (safe to call from a signal handler); a second request lands everyone now."""
        self._abort_requests += 1
        self._abort_reason = reason

    def event(self, sysid: int, kind: str, text: str) -> None:
        """Record an event (and tell the caller)."""
        ev = Event(round(self.t, 3), sysid, kind, text)
        self.record.events.append(ev)
        if self.on_event is not None:
            self.on_event(ev)

    def _command_failed(self, kind: str) -> Callable[[CommandResult], None]:
        def done(r: CommandResult) -> None:
            if r.attempts > 1:
                self.event(r.sysid, "retry", f"{r.command}: {r.attempts} attempts")
            if not r.ok:
                self.event(r.sysid, kind, str(r.error))
        return done

    # ------------------------------------------------------------------ start
    def _prepare(self) -> None:
        """GUIDED and armed, every vehicle; on any failure disarm all and raise FlightAborted."""
        fleet = self.fleet
        for step, cmd, params in (
            ("set mode GUIDED", mavlink.MAV_CMD_DO_SET_MODE,
             (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, COPTER_MODES["GUIDED"])),
            ("arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,)),
        ):
            results = fleet.run_commands([(link.sysid, cmd, params) for link in fleet.links])
            for r in results:
                if r.attempts > 1:
                    self.event(r.sysid, "retry", f"{r.command}: {r.attempts} attempts")
            bad = [r for r in results if not r.ok]
            if bad or self._abort_requests:
                self._disarm_all()
                why = "; ".join(str(r.error) for r in bad[:3]) or self._abort_reason
                for r in bad:
                    self.event(r.sysid, "command_failed", str(r.error))
                raise FlightAborted(f"{step} failed for {len(bad)} vehicle(s): {why}" if bad else f"aborted: {why}")

    def _disarm_all(self) -> None:
        fleet = self.fleet
        fleet.run_commands([(link.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,))
                            for link in fleet.links if link.state.armed])

    # ------------------------------------------------------------------ run
    def run(self) -> FlightRecord:
        """Fly the whole show; returns the recording (also after an abort)."""
        cfg = self.cfg
        self._prepare()
        first = np.nanmin(self.tl.liftoff_s) if np.isfinite(self.tl.liftoff_s).any() else 0.0
        self.clock.start(float(first) - cfg.start_lead_s)
        period_wall = self.dt_show_s / max(cfg.speedup, 1e-6)
        next_wall = time.monotonic()
        last_progress = -math.inf
        advanced_wall, last_t = time.monotonic(), -math.inf
        while True:
            self.t = self.clock.now()
            if self.t > last_t:
                advanced_wall, last_t = time.monotonic(), self.t
            elif time.monotonic() - advanced_wall > cfg.stall_timeout_s:
                self._stalled(time.monotonic() - advanced_wall)
                break
            if self.on_tick is not None:
                self.on_tick(self.t)
            c0 = time.perf_counter()
            self.tick()
            self.record.tick_ms.append((time.perf_counter() - c0) * 1e3)
            if all(Role(r) in (Role.DONE, Role.OUT) for r in self.role):
                break
            if not self.t <= self.tl.end_s + cfg.landed_timeout_s:
                self._give_up()
                break
            now = time.monotonic()
            if now - last_progress >= 1.0 and self.on_progress is not None:
                last_progress = now
                self.on_progress(self.progress())
            next_wall += period_wall
            if next_wall < time.monotonic() - period_wall:
                self.record.overruns += 1
                next_wall = time.monotonic()
            self.fleet.sleep_until(next_wall)
        self.record.final_armed = [link.state.armed for link in self.fleet.links]
        self.record.crashed = [link.sysid for i, link in enumerate(self.fleet.links) if self.crashed[i]]
        self.record.final_role = [int(r) for r in self.role]
        self.record.completed = [bool(c) for c in self.completed]
        return self.record

    def _stalled(self, waited_s: float) -> None:
        """The show clock has not moved for ``stall_timeout_s`` of wall time (on the vehicle clock: no
        vehicle heard): stop waiting, tell what is known, send LAND to whoever may still hear it."""
        left = [link.sysid for i, link in enumerate(self.fleet.links) if Role(self.role[i]) not in (Role.DONE, Role.OUT)]
        self.record.stalled = True
        self.event(0, "fleet_silent", f"show clock stalled at {self.t:.1f} s for {waited_s:.0f} s wall (no vehicle "
                   f"heard); {len(left)} vehicle(s) not landed: {left[:10]}; LAND sent")
        for sysid in left:
            self.fleet.set_mode(sysid, "LAND")
        self.fleet.wait(lambda: not self.fleet.pending, 2.0)

    def _give_up(self) -> None:
        for i, link in enumerate(self.fleet.links):
            if Role(self.role[i]) not in (Role.DONE, Role.OUT):
                self.event(link.sysid, "not_landed", f"still {Role(self.role[i]).name} "
                           f"{self.cfg.landed_timeout_s:g} s after the show end; LAND sent")
                self.fleet.set_mode(link.sysid, "LAND")
        self.fleet.wait(lambda: not self.fleet.pending, 5.0)

    def progress(self) -> dict:
        """Show time, vehicles airborne, worst separation so far, events."""
        d, a, b, t = self.worst
        return {"t_s": self.t, "end_s": self.tl.end_s,
                "airborne": int(sum(Role(r) in FLYING for r in self.role)),
                "done": int(np.sum(self.role == Role.DONE)), "n": self.n,
                "worst_sep_m": d, "worst_pair": (a, b), "worst_t_s": t, "events": len(self.record.events)}

    # ------------------------------------------------------------------ one tick
    def _live(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n = self.n
        pos, vel = np.full((n, 3), np.nan), np.zeros((n, 3))
        age = self.clock.ages_s()
        for i, link in enumerate(self.fleet.links):
            st = link.state
            if st.pos_ned_m is None:
                age[i] = np.inf
                continue
            pos[i] = st.pos_ned_m
            vel[i] = st.vel_ned_m_s
        alive = age <= self.cfg.link_timeout_s
        enu = self.frame.ned_to_enu(np.arange(n), np.nan_to_num(pos))
        enu[np.isnan(pos[:, 0])] = np.nan
        v_enu = self.frame.vel_ned_to_enu(vel)
        # extrapolate to now (what we know is up to one telemetry period old)
        enu = enu + v_enu * np.minimum(age, self.cfg.link_timeout_s)[:, None] * np.isfinite(age)[:, None]
        return enu, v_enu, age, alive

    def tick(self) -> None:
        """One control step at show time ``self.t``."""
        cfg, t = self.cfg, self.t
        pos, vel, age, alive = self._live()
        plan_pos, plan_vel, _ = self.sampler.state(t)
        self._links(alive)
        if self._abort_requests:
            self._abort(pos)
        self._roles(t, pos, plan_pos)
        roles = self.role
        commanded = ((roles == Role.SHOW) | (roles == Role.ABORT)) & ~self.lost
        airborne = np.isin(roles, [int(r) for r in FLYING]) & np.isfinite(pos[:, 0])
        # a vehicle that drifts is evidently not following its setpoints: the others avoid it alone
        drifting = self.drift_flagged & (roles == Role.SHOW)
        obstacle = airborne & (~commanded | drifting)
        target_pos, target_vel = plan_pos.copy(), plan_vel.copy()
        ab = np.flatnonzero(roles == Role.ABORT)
        if len(ab):
            goal = self._abort_goal(ab, pos)
            step = goal - pos[ab]
            dist = np.linalg.norm(step, axis=1, keepdims=True)
            cap = cfg.abort_speed_m_s / cfg.orca.position_gain_1_s
            target_pos[ab] = pos[ab] + step * np.minimum(1.0, cap / np.maximum(dist, 1e-9))
            target_vel[ab] = 0.0
        safe_pos = np.where(np.isfinite(pos), pos, target_pos)
        corr = self.orca.step(safe_pos, vel, target_pos, target_vel,
                              commanded & ~drifting & np.isfinite(pos[:, 0]), obstacle, age)
        follow = corr.corrected.copy()
        follow[ab] = True
        send_pos = np.where(follow[:, None], safe_pos + corr.vel_enu_m_s * self.dt_show_s, target_pos)
        send_vel = np.where(follow[:, None], corr.vel_enu_m_s, target_vel)
        ned_pos = self.frame.enu_to_ned(np.arange(self.n), send_pos)
        ned_vel = self.frame.vel_enu_to_ned(send_vel)
        ms = _now_ms(self._wall0)
        for i in np.flatnonzero(commanded):
            self.fleet.links[i].setpoint(ms, ned_pos[i], ned_vel[i])
            self.record.setpoints_sent += 1
        self._leds(t)
        self._separation(t, pos, airborne)
        rec = self.record
        rec.t_s.append(t)
        rec.wall_s.append(time.monotonic())
        rec.pos_enu_m.append(pos.astype(np.float32))
        rec.plan_enu_m.append(plan_pos.astype(np.float32))
        rec.role.append(roles.copy())
        rec.lost.append(self.lost.copy())
        rec.corrected.append(corr.corrected.copy())

    def _links(self, alive: np.ndarray) -> None:
        for i, link in enumerate(self.fleet.links):
            flying = Role(self.role[i]) in FLYING or Role(self.role[i]) == Role.GROUND
            if flying and not alive[i] and not self.lost[i]:
                self.lost[i] = True
                self.event(link.sysid, "link_lost", "no telemetry: avoided as an obstacle at its last position")
            elif alive[i] and self.lost[i]:
                self.lost[i] = False
                self.event(link.sysid, "link_regained", f"heard again (mode {link.state.mode_name})")
            st = link.state
            if st.system_status == mavlink.MAV_STATE_EMERGENCY and not self.crashed[i]:
                self.crashed[i] = True
                # its crash report ("Crash: Disarming" is followed by "Disarming motors" and "PreArm: ...")
                text = st.last_text(prefix="Crash") or st.last_text(skip_prefix="PreArm")
                self.event(link.sysid, "crashed", text or "vehicle reports an emergency")
                if Role(self.role[i]) in (Role.SHOW, Role.ABORT, Role.TAKEOFF):
                    self.role[i] = Role.FAILSAFE  # no more setpoints; the others avoid it

    def _roles(self, t: float, pos: np.ndarray, plan: np.ndarray) -> None:
        cfg, fleet, tl = self.cfg, self.fleet, self.tl
        for i, link in enumerate(fleet.links):
            r, st, sysid = Role(self.role[i]), link.state, link.sysid
            z = pos[i, 2]
            if r == Role.OUT and not self.lost[i] and st.armed and (st.landed_state in (2, 3) or z > 0.5):
                self._land(i, Role.FAILSAFE, "airborne", "in the air although written off: LAND")
                continue
            if self.lost[i] or r in (Role.DONE, Role.OUT):
                continue
            if r == Role.GROUND:
                if not np.isfinite(tl.liftoff_s[i]):
                    self.role[i] = Role.OUT
                    self.completed[i] = True  # nothing to fly
                    if st.armed:
                        fleet.send_command(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,))
                elif t >= tl.liftoff_s[i]:
                    self._takeoff(i)
            elif r == Role.TAKEOFF:
                if z >= min(cfg.stream_alt_m, 0.9 * cfg.takeoff_alt_m):
                    self.role[i] = Role.SHOW
                elif t - tl.liftoff_s[i] > cfg.takeoff_timeout_s:
                    self._land(i, Role.FAILSAFE, "takeoff_timeout", f"still climbing at {z:.1f} m: LAND")
            if Role(self.role[i]) in (Role.SHOW, Role.ABORT) and not st.armed:
                self.role[i] = Role.FAILSAFE
                self.event(sysid, "disarmed", "disarmed in the air: avoided until it is down")
                continue
            if Role(self.role[i]) in (Role.SHOW, Role.TAKEOFF, Role.ABORT):
                if st.custom_mode in (COPTER_MODES["LAND"], COPTER_MODES["RTL"], COPTER_MODES["LOITER"]) \
                        and Role(self.role[i]) != Role.TAKEOFF:
                    self.role[i] = Role.FAILSAFE
                    said = st.last_text(time.monotonic() - 3.0)
                    self.event(sysid, "vehicle_failsafe", f"vehicle switched to {st.mode_name}"
                               + (f": {said}" if said else ""))
                    continue
            if Role(self.role[i]) == Role.SHOW:
                if t >= tl.land_s[i]:
                    self.completed[i] = not self.record.aborted
                    self._land(i, Role.LAND, "", "")
                    continue
                err = float(np.linalg.norm(pos[i] - plan[i]))
                if err > cfg.drift_land_m:
                    self._land(i, Role.FAILSAFE, "bubble_fence", f"{err:.1f} m off its trajectory "
                               f"(> {cfg.drift_land_m:g} m): LAND")
                elif err > cfg.drift_flag_m and not self.drift_flagged[i]:
                    self.drift_flagged[i] = True
                    self.event(sysid, "drift", f"{err:.1f} m off its trajectory (> {cfg.drift_flag_m:g} m)")
                elif err < 0.5 * cfg.drift_flag_m:
                    self.drift_flagged[i] = False
            if Role(self.role[i]) in (Role.LAND, Role.FAILSAFE, Role.ABORT, Role.TAKEOFF):
                self._landed_check(i, t)

    def _takeoff(self, i: int) -> None:
        fleet, link = self.fleet, self.fleet.links[i]
        self.role[i] = Role.TAKEOFF
        self.takeoff_tries[i] += 1
        takeoff = (0, 0, 0, 0, 0, 0, self.cfg.takeoff_alt_m)

        def after_arm(r: CommandResult) -> None:
            if r.ok:
                fleet.send_command(r.sysid, mavlink.MAV_CMD_NAV_TAKEOFF, takeoff, done=after_takeoff)
            else:
                self.role[i] = Role.OUT
                self.event(r.sysid, "command_failed", f"re-arm before takeoff: {r.error}")

        def after_takeoff(r: CommandResult) -> None:
            if r.attempts > 1:
                self.event(r.sysid, "retry", f"{r.command}: {r.attempts} attempts")
            st = link.state
            climbing = st.landed_state in (2, 3) or (st.pos_ned_m is not None and st.pos_ned_m[2] < -0.3)
            if not r.ok and climbing:
                # an ACK was lost and the retry found it already climbing: the first one worked
                self.event(r.sysid, "retry", f"{r.command} answered {r.error} to a retry, but it is climbing")
            elif not r.ok and not st.armed and self.takeoff_tries[i] < 3:
                # e.g. it disarmed itself on the ground (DISARM_DELAY) while others were still arming
                self.event(r.sysid, "retry", f"{r.error}: arming again and taking off")
                self._takeoff(i)
            elif not r.ok:
                self.role[i] = Role.OUT
                self.event(r.sysid, "command_failed", f"{r.error}; it stays on the ground")
                fleet.send_command(r.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,))

        if link.state.armed:
            fleet.send_command(link.sysid, mavlink.MAV_CMD_NAV_TAKEOFF, takeoff, done=after_takeoff)
        else:
            self.event(link.sysid, "rearm", "disarmed before its liftoff: arming again")
            fleet.send_command(link.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), done=after_arm)

    def _land(self, i: int, role: Role, kind: str, text: str) -> None:
        self.role[i] = role
        sysid = self.fleet.links[i].sysid
        if kind:
            self.event(sysid, kind, text)
        self.fleet.set_mode(sysid, "LAND", done=self._command_failed("command_failed"))

    def _landed_check(self, i: int, t: float) -> None:
        st = self.fleet.links[i].state
        low = st.pos_ned_m is None or st.pos_ned_m[2] > -0.5  # a crashed vehicle disarms while falling
        if not st.armed and st.heartbeat_wall_s > st.pos_wall_s - 2.0 and st.landed_state in (0, 1) and low:
            if Role(self.role[i]) != Role.TAKEOFF or t - self.tl.liftoff_s[i] > 2.0:
                self.role[i] = Role.DONE
                self.event(st.sysid, "landed", "down and disarmed after a crash" if self.crashed[i]
                           else "landed and disarmed")
            return
        if st.armed and st.landed_state == 1 and Role(self.role[i]) != Role.TAKEOFF:
            if np.isnan(self.on_ground_armed_s[i]):
                self.on_ground_armed_s[i] = t
            elif t - self.on_ground_armed_s[i] > 5.0:
                self.on_ground_armed_s[i] = t
                self.fleet.send_command(st.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,),
                                        done=self._command_failed("command_failed"))

    # ------------------------------------------------------------------ abort
    def _abort(self, pos: np.ndarray) -> None:
        if not self.record.aborted:
            self.record.aborted = True
            self.event(0, "abort", f"{self._abort_reason}: every vehicle flies to its landing column and lands")
            for i, link in enumerate(self.fleet.links):
                r = Role(self.role[i])
                if r == Role.GROUND:
                    self.role[i] = Role.OUT
                    self.fleet.send_command(link.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,))
                elif r in (Role.SHOW, Role.TAKEOFF) and np.isfinite(pos[i, 2]):
                    self.role[i] = Role.ABORT
                    self.abort_stage[i] = 0
                    self.abort_z[i] = max(pos[i, 2], self.cfg.landing_alt_m + 1.0)
        elif self._abort_requests >= 2 and not self._abort_hard:
            self._abort_hard = True
            self.event(0, "abort", "second abort: LAND everyone where they are")
            for i in np.flatnonzero(np.isin(self.role, [int(Role.SHOW), int(Role.TAKEOFF), int(Role.ABORT)])):
                self._land(int(i), Role.FAILSAFE, "", "")

    def _abort_goal(self, idx: np.ndarray, pos: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        slot = self.tl.slot_enu_m[idx]
        goal = np.column_stack([slot[:, :2], self.abort_z[idx]])
        for k, i in enumerate(idx):
            horiz = float(np.hypot(*(pos[i, :2] - slot[k, :2])))
            if self.abort_stage[i] == 0 and horiz < 1.0:
                self.abort_stage[i] = 1
            if self.abort_stage[i] == 1:
                goal[k, 2] = cfg.landing_alt_m
                if pos[i, 2] < cfg.landing_alt_m + 0.3:
                    self._land(int(i), Role.LAND, "", "")
        return goal

    # ------------------------------------------------------------------ lights, separation
    def _leds(self, t: float) -> None:
        cfg = self.cfg
        want = np.rint(self.sampler.colours(t)).astype(np.int16)
        due = (np.abs(want - self.led_last).max(axis=1) > 0) | (t - self.led_last_t >= cfg.led_refresh_s)
        due &= ~self.lost & (self.role != Role.OUT)
        for i in np.flatnonzero(due):
            self.fleet.links[i].led(want[i])
            self.led_last[i], self.led_last_t[i] = want[i], t
            self.record.led_sent.append((t, int(i), int(want[i, 0]), int(want[i, 1]), int(want[i, 2])))

    def _separation(self, t: float, pos: np.ndarray, airborne: np.ndarray) -> None:
        idx = np.flatnonzero(airborne & (pos[:, 2] > 0.5))
        if len(idx) < 2:
            return
        d, j = cKDTree(pos[idx]).query(pos[idx], k=2)
        k = int(np.argmin(d[:, 1]))
        if d[k, 1] < self.worst[0]:
            a, b = sorted((int(idx[k]) + 1, int(idx[j[k, 1]]) + 1))
            self.worst = (float(d[k, 1]), a, b, t)
