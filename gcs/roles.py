"""What the ground station does with each vehicle, tick by tick: the role machine of a flight.

State and a clock in, commands out: :class:`Roles` reads each vehicle's :class:`~gcs.links.VehicleState`
and its position in the show, moves it between :class:`~gcs.flightdata.Role`\\ s (takeoff, show, land,
failsafes, operator abort) and sends the commands that go with each move through a
:class:`Commander` (the :class:`~gcs.links.Fleet` in flight, a recorder in tests). Every threshold is
a named field of :class:`~gcs.flightdata.FlightConfig`; show times are show seconds, and the two
wall-clock checks (a fresh heartbeat, a recent STATUSTEXT) say so and use the injected ``monotonic``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.flightdata import FLYING, FlightConfig, Role
from gcs.links import COPTER_MODES, CommandResult, LandedState, VehicleState
from gcs.plan import LIFTOFF_LEVEL_M, Timeline

#: modes a vehicle switches to on its own failsafes (or a pilot's switch): no more setpoints
VEHICLE_FAILSAFE_MODES = (COPTER_MODES["LAND"], COPTER_MODES["RTL"], COPTER_MODES["LOITER"])
ARM, DISARM = (1.0,), (0.0,)

Done = Callable[[CommandResult], None]


class Commander(Protocol):
    """Where the role machine's commands go (:class:`gcs.links.Fleet` is one)."""

    def send_command(self, sysid: int, command_id: int, params: tuple[float, ...],
                     done: Done | None = None) -> None:
        """Send a COMMAND_LONG; ``done`` is called with its result."""

    def set_mode(self, sysid: int, mode: str, done: Done | None = None) -> None:
        """Command a Copter mode."""


class Roles:
    """The role of each of ``len(states)`` vehicles and the failsafes that move them.

    ``tl`` is the show's timeline, ``event(sysid, kind, text)`` records what happened; arrays are (N,).
    """


    def __init__(self, cfg: FlightConfig, tl: Timeline, states: Sequence[VehicleState], commander: Commander,
                 event: Callable[[int, str, str], None], monotonic: Callable[[], float] = time.monotonic) -> None:
        self.cfg, self.tl, self.states, self.cmd, self.event, self._mono = cfg, tl, states, commander, event, monotonic
        n = len(states)
        self.role = np.full(n, Role.GROUND, dtype=np.int8)
        self.lost = np.zeros(n, bool)
        self.crashed = np.zeros(n, bool)
        self.drift_flagged = np.zeros(n, bool)
        #: abort: 0 flying to the landing column, 1 descending in it
        self.abort_stage = np.zeros(n, np.int8)
        self.abort_z = np.zeros(n)
        self.takeoff_tries = np.zeros(n, int)
        #: flew its whole show: reached its own landing time in the show (or is not in the show's air)
        self.completed = np.zeros(n, bool)
        #: show time a landed vehicle was first seen still armed on the ground (NaN: not seen)
        self.on_ground_armed_s = np.full(n, np.nan)
        self.aborted = False
        self.abort_requests = 0
        self.abort_reason = ""
        self._abort_hard = False

    def sysid(self, i: int) -> int:
        """System id of vehicle ``i``."""
        return self.states[i].sysid

    def is_(self, *roles: Role) -> np.ndarray:
        """(N,) bool: the vehicles in any of ``roles``."""
        return np.isin(self.role, [int(r) for r in roles])

    def unfinished(self) -> list[int]:
        """Indices of the vehicles neither down (DONE) nor written off (OUT)."""
        return [int(i) for i in np.flatnonzero(~self.is_(Role.DONE, Role.OUT))]

    # ------------------------------------------------------------------ links and crashes
    def links(self, alive: np.ndarray) -> None:
        """Mark vehicles lost / regained from ``alive`` (N,) and note crash reports."""
        for i, st in enumerate(self.states):
            r = Role(self.role[i])
            if (r in FLYING or r == Role.GROUND) and not alive[i] and not self.lost[i]:
                self.lost[i] = True
                self.event(st.sysid, "link_lost", self.lost_text(i))
            elif alive[i] and self.lost[i]:
                self.lost[i] = False
                self.event(st.sysid, "link_regained", f"heard again (mode {st.mode_name})")
            if st.system_status == mavlink.MAV_STATE_EMERGENCY and not self.crashed[i]:
                self.crashed[i] = True
                # its crash report ("Crash: Disarming" is followed by "Disarming motors" and "PreArm: ...")
                text = st.last_text(prefix="Crash") or st.last_text(skip_prefix="PreArm")
                self.event(st.sysid, "crashed", text or "vehicle reports an emergency")
                if r in (Role.SHOW, Role.ABORT, Role.TAKEOFF):
                    self.role[i] = Role.FAILSAFE  # no more setpoints; the others avoid it

    def lost_text(self, i: int) -> str:
        """What a lost link means for vehicle ``i`` (the ``link_lost`` event's text)."""
        return "no telemetry: avoided as an obstacle at its last position"

    # ------------------------------------------------------------------ one step
    def step(self, t: float, pos: np.ndarray, plan: np.ndarray) -> None:
        """Advance every role at show time ``t``; ``pos``, ``plan``: (N, 3) show ENU, metres (NaN: unknown)."""
        for i, st in enumerate(self.states):
            self._step_one(i, st, t, pos[i], plan[i])

    def _step_one(self, i: int, st: VehicleState, t: float, pos: np.ndarray, plan: np.ndarray) -> None:
        r = Role(self.role[i])
        if r == Role.OUT:
            self._written_off(i, st, float(pos[2]))
            return
        if self.lost[i] or r == Role.DONE:
            return
        if r == Role.GROUND:
            self._ground(i, st, t)
        elif r == Role.TAKEOFF:
            self._climb(i, t, float(pos[2]))
        if Role(self.role[i]) in (Role.SHOW, Role.ABORT) and self._left_us(i, st):
            return
        if Role(self.role[i]) == Role.SHOW and self._show(i, t, pos, plan):
            return
        if Role(self.role[i]) in (Role.LAND, Role.FAILSAFE, Role.ABORT, Role.TAKEOFF):
            self._landed_check(i, st, t)

    def _written_off(self, i: int, st: VehicleState, z: float) -> None:
        """A vehicle we left on the ground that is in the air after all: land it."""
        if not self.lost[i] and st.armed and (st.landed_state.airborne or z > self.cfg.ground_alt_m):
            self.land(i, Role.FAILSAFE, "airborne", "in the air although written off: LAND")

    def _ground(self, i: int, st: VehicleState, t: float) -> None:
        if not np.isfinite(self.tl.liftoff_s[i]):
            self.role[i] = Role.OUT
            self.completed[i] = True  # nothing to fly
            if st.armed:
                self.cmd.send_command(st.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, DISARM)
        elif t >= self.tl.liftoff_s[i] - self.cfg.takeoff_lead_s:
            self.takeoff(i)

    def _climb(self, i: int, t: float, z: float) -> None:
        cfg = self.cfg
        if z >= min(cfg.stream_alt_m, cfg.takeoff_done_frac * cfg.takeoff_alt_m):
            self.role[i] = Role.SHOW
        elif t - self.tl.liftoff_s[i] > cfg.takeoff_timeout_s:
            self.land(i, Role.FAILSAFE, "takeoff_timeout", f"still climbing at {z:.1f} m: LAND")

    def _left_us(self, i: int, st: VehicleState) -> bool:
        """A flown vehicle that disarmed or switched to a failsafe mode of its own: FAILSAFE, no setpoints."""
        if not st.armed:
            self.role[i] = Role.FAILSAFE
            self.event(st.sysid, "disarmed", "disarmed in the air: avoided until it is down")
            return True
        if st.custom_mode in VEHICLE_FAILSAFE_MODES:
            self.role[i] = Role.FAILSAFE
            said = st.last_text(self._mono() - self.cfg.failsafe_text_s)
            self.event(st.sysid, "vehicle_failsafe", f"vehicle switched to {st.mode_name}" + (f": {said}" if said else ""))
            return True
        return False

    def _show(self, i: int, t: float, pos: np.ndarray, plan: np.ndarray) -> bool:
        """Landing time, bubble fence and drift flag of a vehicle flying its show; True when it lands."""
        cfg, sysid = self.cfg, self.sysid(i)
        if t >= self.tl.land_s[i]:
            self.completed[i] = not self.aborted
            self.end_of_show(i)
            return True
        err = float(np.linalg.norm(pos - plan))
        if err > cfg.drift_land_m:
            self.land(i, Role.FAILSAFE, "bubble_fence", f"{err:.1f} m off its trajectory (> {cfg.drift_land_m:g} m): LAND")
        elif err > cfg.drift_flag_m and not self.drift_flagged[i]:
            self.drift_flagged[i] = True
            self.event(sysid, "drift", f"{err:.1f} m off its trajectory (> {cfg.drift_flag_m:g} m)")
        elif err < cfg.drift_clear_frac * cfg.drift_flag_m:
            self.drift_flagged[i] = False
        return False

    def _on_ground(self, i: int, st: VehicleState) -> bool:
        """Where a disarmed vehicle is taken for down: below ``ground_alt_m`` (a crashed vehicle disarms
        while falling: only a low one is down)."""
        return st.pos_ned_m is None or -st.pos_ned_m[2] < self.cfg.ground_alt_m

    def _landed_check(self, i: int, st: VehicleState, t: float) -> None:
        """Down and disarmed: DONE. Armed on the ground too long after landing: DISARM again."""
        cfg, taking_off = self.cfg, Role(self.role[i]) == Role.TAKEOFF
        low = self._on_ground(i, st)
        fresh = st.heartbeat_wall_s > st.pos_wall_s - cfg.heartbeat_fresh_s  # the armed flag is current
        if not st.armed and fresh and st.landed_state.maybe_down and low:
            if not taking_off or t - self.tl.liftoff_s[i] > cfg.takeoff_grace_s:
                self.role[i] = Role.DONE
                self.event(st.sysid, "landed", "down and disarmed after a crash" if self.crashed[i]
                           else "landed and disarmed")
            return
        if st.armed and st.landed_state == LandedState.ON_GROUND and not taking_off:
            if np.isnan(self.on_ground_armed_s[i]):
                self.on_ground_armed_s[i] = t
            elif t - self.on_ground_armed_s[i] > cfg.ground_disarm_s:
                self.on_ground_armed_s[i] = t
                self.cmd.send_command(st.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, DISARM,
                                      done=self._report_failure)

    # ------------------------------------------------------------------ commands
    def _report_failure(self, r: CommandResult) -> None:
        if r.attempts > 1:
            self.event(r.sysid, "retry", f"{r.command}: {r.attempts} attempts")
        if not r.ok:
            self.event(r.sysid, "command_failed", str(r.error))

    def end_of_show(self, i: int) -> None:
        """Vehicle ``i`` reached its landing time in the show: LAND (its role becomes LAND)."""
        self.land(i, Role.LAND, "", "")

    def land(self, i: int, role: Role, kind: str, text: str) -> None:
        """Vehicle ``i`` becomes ``role`` and is sent LAND; ``kind``/``text``: the event (none when '')."""
        self.role[i] = role
        if kind:
            self.event(self.sysid(i), kind, text)
        self.cmd.set_mode(self.sysid(i), "LAND", done=self._report_failure)

    def plan_climb_m_s(self, i: int) -> float:
        """Drone ``i``'s plan's mean climb speed from its liftoff (``LIFTOFF_LEVEL_M``) to the takeoff
        altitude (NaN if its plan never gets there)."""
        dt = float(self.tl.handover_s[i] - self.tl.liftoff_s[i])
        return (self.cfg.takeoff_alt_m - LIFTOFF_LEVEL_M) / dt if dt > 0 else math.nan

    def _climb_speed(self, i: int) -> None:
        """DO_CHANGE_SPEED (climb) to the plan's climb speed before the takeoff (``takeoff_climb_match``);
        a vehicle that refuses it takes off at its own speed, with an event saying so."""
        v = self.plan_climb_m_s(i)
        if not self.cfg.takeoff_climb_match or not math.isfinite(v):
            return
        v = min(max(v, 0.2), 10.0)
        sysid = self.states[i].sysid

        def done(r: CommandResult) -> None:
            if not r.ok:
                self.event(sysid, "command_failed", f"climb speed {v:.2f} m/s for the takeoff: {r.error}; "
                           "it climbs at its own")

        self.cmd.send_command(sysid, mavlink.MAV_CMD_DO_CHANGE_SPEED, (2, v, -1, 0), done=done)

    def takeoff(self, i: int) -> None:
        """NAV_TAKEOFF (arming again first if the vehicle disarmed itself while waiting)."""
        cfg, st = self.cfg, self.states[i]
        self.role[i] = Role.TAKEOFF
        self.takeoff_tries[i] += 1
        takeoff = (0, 0, 0, 0, 0, 0, cfg.takeoff_alt_m)

        def after_arm(r: CommandResult) -> None:
            if r.ok:
                self._climb_speed(i)
                self.cmd.send_command(r.sysid, mavlink.MAV_CMD_NAV_TAKEOFF, takeoff, done=after_takeoff)
            else:
                self.role[i] = Role.OUT
                self.event(r.sysid, "command_failed", f"re-arm before takeoff: {r.error}")

        def after_takeoff(r: CommandResult) -> None:
            if r.attempts > 1:
                self.event(r.sysid, "retry", f"{r.command}: {r.attempts} attempts")
            climbing = st.landed_state.airborne or (st.pos_ned_m is not None and -st.pos_ned_m[2] > cfg.climbing_alt_m)
            if not r.ok and climbing:
                # an ACK was lost and the retry found it already climbing: the first one worked
                self.event(r.sysid, "retry", f"{r.command} answered {r.error} to a retry, but it is climbing")
            elif not r.ok and not st.armed and self.takeoff_tries[i] < cfg.takeoff_tries:
                # e.g. it disarmed itself on the ground (DISARM_DELAY) while others were still arming
                self.event(r.sysid, "retry", f"{r.error}: arming again and taking off")
                self.takeoff(i)
            elif not r.ok:
                self.role[i] = Role.OUT
                self.event(r.sysid, "command_failed", f"{r.error}; it stays on the ground")
                self.cmd.send_command(r.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, DISARM)

        if st.armed:
            self._climb_speed(i)
            self.cmd.send_command(st.sysid, mavlink.MAV_CMD_NAV_TAKEOFF, takeoff, done=after_takeoff)
        else:
            self.event(st.sysid, "rearm", "disarmed before its liftoff: arming again")
            self.cmd.send_command(st.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, ARM, done=after_arm)

    def land_unfinished(self, kind: str, why: str) -> list[int]:
        """LAND to every vehicle not yet down (the flight ends early); one ``kind`` event each. Returns
        the system ids."""
        sysids = []
        for i in self.unfinished():
            if kind:
                self.event(self.sysid(i), kind, f"still {Role(self.role[i]).name} {why}; LAND sent")
            self.cmd.set_mode(self.sysid(i), "LAND")
            sysids.append(self.sysid(i))
        return sysids

    # ------------------------------------------------------------------ abort
    def request_abort(self, reason: str = "operator abort") -> None:
        """Ask for an abort (safe from a signal handler); a second request lands everyone where they are."""
        self.abort_requests += 1
        self.abort_reason = reason

    def abort(self, pos: np.ndarray) -> None:
        """Act on the abort requests: the first sends every flying vehicle to its landing column (and
        keeps the waiting ones down), the second lands everyone now. ``pos``: (N, 3) show ENU."""
        if not self.abort_requests:
            return
        if not self.aborted:
            self.aborted = True
            self.event(0, "abort", f"{self.abort_reason}: every vehicle flies to its landing column and lands")
            floor = self.cfg.landing_alt_m + self.cfg.abort_clearance_m
            for i, st in enumerate(self.states):
                r = Role(self.role[i])
                if r == Role.GROUND:
                    self.role[i] = Role.OUT
                    self.cmd.send_command(st.sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, DISARM)
                elif r in (Role.SHOW, Role.TAKEOFF) and np.isfinite(pos[i, 2]):
                    self.role[i] = Role.ABORT
                    self.abort_stage[i] = 0
                    self.abort_z[i] = max(pos[i, 2], floor)
        elif self.abort_requests >= 2 and not self._abort_hard:
            self._abort_hard = True
            self.event(0, "abort", "second abort: LAND everyone where they are")
            for k in np.flatnonzero(self.is_(Role.SHOW, Role.TAKEOFF, Role.ABORT)):
                self.land(int(k), Role.FAILSAFE, "", "")

    def abort_goal(self, idx: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """(len(idx), 3) where the aborting vehicles ``idx`` fly now: over their landing slot at their
        abort height, then down it; LAND once low. ``pos``: (N, 3) show ENU."""
        cfg = self.cfg
        slot = self.tl.slot_enu_m[idx]
        goal = np.column_stack([slot[:, :2], self.abort_z[idx]])
        for k, i in enumerate(idx):
            horiz = float(np.hypot(*(pos[i, :2] - slot[k, :2])))
            if self.abort_stage[i] == 0 and horiz < cfg.abort_column_m:
                self.abort_stage[i] = 1
            if self.abort_stage[i] == 1:
                goal[k, 2] = cfg.landing_alt_m
                if pos[i, 2] < cfg.landing_alt_m + cfg.abort_land_margin_m:
                    self.land(int(i), Role.LAND, "", "")
        return goal
