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
from gcs.roles import ARM, DISARM, Roles
from shows.model import Show
from shows.sampler import FleetSampler

#: how often (wall seconds) ``on_progress`` hears how the flight goes
PROGRESS_PERIOD_S = 1.0


class Flight:
    """Flies ``show`` with ``fleet``; ``frame`` (from the pre-flight) maps every vehicle into the show."""

    def __init__(self, fleet: Fleet, show: Show, frame: FrameMap, config: FlightConfig | None = None,
                 on_progress: Callable[[dict], None] | None = None,
                 on_event: Callable[[Event], None] | None = None,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.fleet, self.show, self.frame = fleet, show, frame
        self.cfg = cfg = config or FlightConfig()
        self.n = n = show.drone_count
        self._mono = monotonic
        self.sampler = FleetSampler(show)
        self.tl = timeline(show, cfg.takeoff_alt_m, cfg.landing_alt_m)
        self.dt_show_s = 1.0 / cfg.rate_hz
        self.orca = OrcaCorrector(n, self.dt_show_s, cfg.orca)
        #: the positions last sent as setpoints (show ENU; NaN: none yet)
        self._sent_pos = np.full((n, 3), np.nan)
        self.clock = ShowClock(fleet, cfg.speedup, cfg.clock, monotonic=monotonic)
        self.on_progress, self.on_event = on_progress, on_event
        #: called with the show time at every tick (rehearsal fault injection)
        self.on_tick: Callable[[float], None] | None = None
        self.roles = self._make_roles(monotonic)
        # the role machine's arrays, shared (never rebound)
        self.role, self.lost, self.crashed = self.roles.role, self.roles.lost, self.roles.crashed
        self.completed = self.roles.completed
        self.led_last = np.full((n, 3), -1, dtype=np.int16)
        self.led_last_t = np.full(n, -np.inf)
        self.record = FlightRecord([link.sysid for link in fleet.links])
        self.worst = (math.inf, 0, 0, 0.0)
        self._wall0 = monotonic()
        self.t = 0.0

    def _make_roles(self, monotonic: Callable[[], float]) -> Roles:
        """The role machine (the onboard flight has its own)."""
        return Roles(self.cfg, self.tl, [link.state for link in self.fleet.links], self.fleet, self.event, monotonic)

    # ------------------------------------------------------------------ control
    def request_abort(self, reason: str = "operator abort") -> None:
        """Ask for an abort (safe to call from a signal handler); a second request lands everyone now."""
        self.roles.request_abort(reason)

    def event(self, sysid: int, kind: str, text: str) -> None:
        """Record an event (and tell the caller)."""
        ev = Event(round(self.t, 3), sysid, kind, text)
        self.record.events.append(ev)
        if self.on_event is not None:
            self.on_event(ev)

    # ------------------------------------------------------------------ start
    def _prepare(self) -> float:
        """GUIDED and armed, every vehicle; on any failure disarm all and raise FlightAborted. Returns
        the show time the clock starts at."""
        for step, cmd, params in (
            ("set mode GUIDED", mavlink.MAV_CMD_DO_SET_MODE,
             (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, COPTER_MODES["GUIDED"])),
            ("arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, ARM),
        ):
            self._all_or_abort(step, [(link.sysid, cmd, params) for link in self.fleet.links])
        first = np.nanmin(self.tl.liftoff_s) if np.isfinite(self.tl.liftoff_s).any() else 0.0
        return float(first) - self.cfg.takeoff_lead_s - self.cfg.start_lead_s

    def _all_or_abort(self, step: str, requests: list, accept: Callable[[CommandResult], bool] | None = None
                      ) -> list[CommandResult]:
        """Run ``requests`` (as :meth:`Fleet.run_commands`); a failure (not ``accept``-ed) or an abort
        request disarms every vehicle and raises FlightAborted naming ``step``. Returns the results."""
        results = self.fleet.run_commands(requests)
        for r in results:
            if r.attempts > 1:
                self.event(r.sysid, "retry", f"{r.command}: {r.attempts} attempts")
        bad = [r for r in results if not r.ok and not (accept is not None and accept(r))]
        if bad or self.roles.abort_requests:
            self._disarm_all()
            why = "; ".join(str(r.error) for r in bad[:3]) or self.roles.abort_reason
            for r in bad:
                self.event(r.sysid, "command_failed", str(r.error))
            raise FlightAborted(f"{step} failed for {len(bad)} vehicle(s): {why}" if bad else f"aborted: {why}")
        return results

    def _disarm_all(self) -> None:
        fleet = self.fleet
        fleet.run_commands([(link.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, DISARM)
                            for link in fleet.links if link.state.armed])

    # ------------------------------------------------------------------ run
    def run(self) -> FlightRecord:
        """Fly the whole show; returns the recording (also after an abort)."""
        cfg, mono = self.cfg, self._mono
        self.clock.start(self._prepare())
        period_wall = self.dt_show_s / cfg.speedup
        next_wall = mono()
        last_progress = -math.inf
        advanced_wall, last_t = mono(), -math.inf
        while True:
            self.t = self.clock.now()
            if self.t > last_t:
                advanced_wall, last_t = mono(), self.t
            elif mono() - advanced_wall > cfg.stall_timeout_s:
                self._stalled(mono() - advanced_wall)
                break
            if self.on_tick is not None:
                self.on_tick(self.t)
            c0 = time.perf_counter()
            self.tick()
            self.record.tick_ms.append((time.perf_counter() - c0) * 1e3)
            if not self.roles.unfinished():
                break
            if not self.t <= self.tl.end_s + cfg.landed_timeout_s:
                self.roles.land_unfinished("not_landed", f"{cfg.landed_timeout_s:g} s after the show end")
                self.fleet.wait(lambda: not self.fleet.pending, cfg.end_wait_s)
                break
            now = mono()
            if now - last_progress >= PROGRESS_PERIOD_S and self.on_progress is not None:
                last_progress = now
                self.on_progress(self.progress())
            next_wall += period_wall
            if next_wall < mono() - period_wall:
                self.record.overruns += 1
                next_wall = mono()
            self.fleet.sleep_until(next_wall)
        self.record.final_armed = [link.state.armed for link in self.fleet.links]
        self.record.crashed = [link.sysid for i, link in enumerate(self.fleet.links) if self.crashed[i]]
        self.record.final_role = [int(r) for r in self.role]
        self.record.completed = [bool(c) for c in self.completed]
        return self.record

    def _stalled(self, waited_s: float) -> None:
        """The show clock has not moved for ``stall_timeout_s`` of wall time (on the vehicle clock: no
        vehicle heard): stop waiting, tell what is known, send LAND to whoever may still hear it."""
        self.record.stalled = True
        left = [self.roles.sysid(i) for i in self.roles.unfinished()]
        self.event(0, "fleet_silent", f"show clock stalled at {self.t:.1f} s for {waited_s:.0f} s wall (no vehicle "
                   f"heard); {len(left)} vehicle(s) not landed: {left[:10]}; LAND sent")
        self.roles.land_unfinished("", "")
        self.fleet.wait(lambda: not self.fleet.pending, self.cfg.end_wait_s)

    def progress(self) -> dict:
        """Show time, vehicles airborne, worst separation so far, events."""
        d, a, b, t = self.worst
        return {"t_s": self.t, "end_s": self.tl.end_s,
                "airborne": int(np.sum(self.roles.is_(*FLYING))),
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
        plan_pos, plan_vel, plan_acc = self.sampler.state(t)
        self.roles.links(alive)
        self.roles.abort(pos)
        self.record.aborted = self.roles.aborted
        self.roles.step(t, pos, plan_pos)
        roles = self.role
        commanded = self._commanded()
        airborne = np.isin(roles, [int(r) for r in FLYING]) & np.isfinite(pos[:, 0])
        # a vehicle off its trajectory AND off the setpoints it is sent is evidently not following them:
        # the others avoid it alone (off its trajectory alone is not that: ORCA itself may have steered it
        # there, and taking ORCA's hand off it then flies it back through what it was avoiding)
        with np.errstate(invalid="ignore"):
            off_setpoint = np.linalg.norm(pos - self._sent_pos, axis=1) > cfg.drift_flag_m
        drifting = self.roles.drift_flagged & (roles == Role.SHOW) & off_setpoint
        obstacle = airborne & (~commanded | drifting)
        target_pos, target_vel = plan_pos.copy(), plan_vel.copy()
        ab = np.flatnonzero(roles == Role.ABORT)
        if len(ab):
            goal = self.roles.abort_goal(ab, pos)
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
        # the plan's acceleration only where the plan is what is sent (not ORCA's or the abort's)
        ned_acc = self.frame.vel_enu_to_ned(np.where(follow[:, None] | (roles == Role.ABORT)[:, None], 0.0, plan_acc))
        ms = int((self._mono() - self._wall0) * 1000)
        self._sent_pos[commanded] = send_pos[commanded]
        for i in np.flatnonzero(commanded):
            self.fleet.links[i].setpoint(ms, ned_pos[i], ned_vel[i], ned_acc[i] if cfg.accel_ff else None)
            self.record.setpoints_sent += 1
        self._leds(t)
        self._separation(t, pos, airborne)
        self._record_tick(t, pos, plan_pos, corr.corrected)

    def _commanded(self) -> np.ndarray:
        """(N,) bool: the vehicles that get setpoints this tick (flying their show or aborting, heard)."""
        return ((self.role == Role.SHOW) | (self.role == Role.ABORT)) & ~self.lost

    def _record_tick(self, t: float, pos: np.ndarray, plan_pos: np.ndarray, corrected: np.ndarray) -> None:
        rec = self.record
        rec.t_s.append(t)
        rec.wall_s.append(self._mono())
        rec.pos_enu_m.append(pos.astype(np.float32))
        rec.plan_enu_m.append(plan_pos.astype(np.float32))
        rec.role.append(self.role.copy())
        rec.lost.append(self.lost.copy())
        rec.corrected.append(corrected.copy())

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
        idx = np.flatnonzero(airborne & (pos[:, 2] > self.cfg.ground_alt_m))
        if len(idx) < 2:
            return
        d, j = cKDTree(pos[idx]).query(pos[idx], k=2)
        k = int(np.argmin(d[:, 1]))
        if d[k, 1] < self.worst[0]:
            a, b = sorted((int(idx[k]) + 1, int(idx[j[k, 1]]) + 1))
            self.worst = (float(d[k, 1]), a, b, t)
