"""The flight's role machine (gcs/roles.py) without sockets: vehicle states and a clock in, commands out.

Each failsafe is driven across its threshold (a named FlightConfig field): one step short of it nothing
happens, one step past it the vehicle changes role and the command goes out.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from gcs.errors import CommandRejected
from gcs.flightdata import FlightConfig, Role
from gcs.links import COPTER_MODES, CommandResult, LandedState, VehicleState, command_name
from gcs.plan import timeline
from gcs.roles import Roles
from tests.gcs.showkit import line_show

WALL_S = 100.0


class Sent:
    """The commands the role machine sent, as the fleet would name them: (sysid, 'arm' | 'NAV_TAKEOFF' | ...)."""

    def __init__(self) -> None:
        self.log: list[tuple[int, str]] = []
        self.done: list[Callable[[CommandResult], None] | None] = []

    def send_command(self, sysid: int, command_id: int, params: tuple[float, ...],
                     done: Callable[[CommandResult], None] | None = None) -> None:
        self.log.append((sysid, command_name(command_id, params)))
        self.done.append(done)

    def set_mode(self, sysid: int, mode: str, done: Callable[[CommandResult], None] | None = None) -> None:
        self.log.append((sysid, f"set mode {mode}"))
        self.done.append(done)

    def take(self) -> list[tuple[int, str]]:
        out, self.log = self.log, []
        return out


class Rig:
    """A Roles for ``n`` drones of the line show, with real VehicleStates on the ground, armed, in GUIDED."""

    def __init__(self, n: int = 2, **cfg: float) -> None:
        self.cfg = FlightConfig(**cfg)  # type: ignore[arg-type]
        self.tl = timeline(line_show(n), self.cfg.takeoff_alt_m, self.cfg.landing_alt_m)
        self.states = [VehicleState(i + 1) for i in range(n)]
        for st in self.states:
            self.put(st, alt_m=0.0, armed=True, landed=LandedState.ON_GROUND)
        self.sent, self.events, self.wall = Sent(), [], [WALL_S]
        self.roles = Roles(self.cfg, self.tl, self.states, self.sent,
                           lambda sysid, kind, text: self.events.append((sysid, kind, text)),
                           monotonic=lambda: self.wall[0])
        self.pos = np.zeros((n, 3))

    def put(self, st: VehicleState, alt_m: float, armed: bool, landed: LandedState) -> None:
        """Telemetry just heard: at ``alt_m`` over home, armed or not, GUIDED."""
        st.pos_ned_m, st.armed, st.landed_state = (0.0, 0.0, -alt_m), armed, landed
        st.custom_mode = COPTER_MODES["GUIDED"]
        st.heartbeat_wall_s = st.pos_wall_s = WALL_S
        i = st.sysid - 1
        if hasattr(self, "pos"):
            self.pos[i] = [4.0 * i, 0.0, alt_m]

    def step(self, t: float, plan: np.ndarray | None = None) -> None:
        self.roles.step(t, self.pos, self.pos if plan is None else plan)

    def kinds(self) -> list[str]:
        return [kind for _, kind, _ in self.events]


def test_takeoff_timeout_lands_a_vehicle_that_does_not_climb() -> None:
    rig = Rig(2, takeoff_timeout_s=5.0)
    lift = float(rig.tl.liftoff_s[0])
    rig.step(lift)
    assert list(rig.roles.role) == [Role.TAKEOFF, Role.TAKEOFF]
    assert rig.sent.take() == [(1, "DO_CHANGE_SPEED"), (1, "NAV_TAKEOFF"), (2, "DO_CHANGE_SPEED"), (2, "NAV_TAKEOFF")]
    rig.put(rig.states[0], 0.1, True, LandedState.TAKEOFF)  # vehicle 1 hardly leaves the ground
    rig.put(rig.states[1], 1.2, True, LandedState.IN_AIR)  # vehicle 2 climbs past stream_alt_m
    rig.step(lift + 4.9)
    assert list(rig.roles.role) == [Role.TAKEOFF, Role.SHOW] and rig.sent.take() == []
    rig.step(lift + 5.1)
    assert Role(rig.roles.role[0]) == Role.FAILSAFE and Role(rig.roles.role[1]) == Role.SHOW
    assert rig.sent.take() == [(1, "set mode LAND")]
    assert rig.events == [(1, "takeoff_timeout", "still climbing at 0.1 m: LAND")]


def test_takeoff_done_at_its_fraction_of_the_takeoff_altitude() -> None:
    rig = Rig(1, takeoff_alt_m=2.0, stream_alt_m=2.0, takeoff_done_frac=0.5)
    rig.step(float(rig.tl.liftoff_s[0]))
    rig.put(rig.states[0], 0.9, True, LandedState.IN_AIR)
    rig.step(float(rig.tl.liftoff_s[0]) + 0.5)
    assert Role(rig.roles.role[0]) == Role.TAKEOFF
    rig.put(rig.states[0], 1.0, True, LandedState.IN_AIR)
    rig.step(float(rig.tl.liftoff_s[0]) + 0.6)
    assert Role(rig.roles.role[0]) == Role.SHOW


def test_a_refused_takeoff_rearms_up_to_its_tries_then_writes_the_vehicle_off() -> None:
    rig = Rig(1, takeoff_tries=2)
    rig.step(float(rig.tl.liftoff_s[0]))
    assert rig.sent.take() == [(1, "DO_CHANGE_SPEED"), (1, "NAV_TAKEOFF")]
    refused = CommandResult(1, "NAV_TAKEOFF", False, 4, 1, CommandRejected(1, "NAV_TAKEOFF", "FAILED", "not armed"))
    rig.states[0].armed = False  # it disarmed itself on the ground (DISARM_DELAY)
    rig.sent.done[-1](refused)
    assert rig.sent.take() == [(1, "arm")] and Role(rig.roles.role[0]) == Role.TAKEOFF
    rig.sent.done[-1](CommandResult(1, "arm", True, 0, 1))
    assert rig.sent.take() == [(1, "DO_CHANGE_SPEED"), (1, "NAV_TAKEOFF")]
    rig.sent.done[-1](refused)  # the second try is refused too: it stays on the ground
    assert Role(rig.roles.role[0]) == Role.OUT and rig.sent.take() == [(1, "disarm")]
    assert rig.kinds()[-1] == "command_failed"


def test_not_landed_in_time_lands_every_unfinished_vehicle() -> None:
    rig = Rig(3)
    rig.roles.role[:] = [Role.DONE, Role.SHOW, Role.OUT]
    assert rig.roles.unfinished() == [1]
    assert rig.roles.land_unfinished("not_landed", "60 s after the show end") == [2]
    assert rig.sent.take() == [(2, "set mode LAND")]
    assert rig.events == [(2, "not_landed", "still SHOW 60 s after the show end; LAND sent")]


def test_second_abort_lands_everyone_where_they_are() -> None:
    rig = Rig(3)
    rig.roles.role[:] = [Role.SHOW, Role.SHOW, Role.GROUND]
    for st in rig.states[:2]:
        rig.put(st, 6.0, True, LandedState.IN_AIR)
    rig.pos[:2, 1] = 4.0  # out in the formation, 4 m from their landing slots
    rig.roles.abort(rig.pos)
    assert rig.sent.take() == [] and not rig.roles.aborted  # nobody asked
    rig.roles.request_abort()
    rig.roles.abort(rig.pos)
    assert list(rig.roles.role) == [Role.ABORT, Role.ABORT, Role.OUT]
    assert rig.sent.take() == [(3, "disarm")]  # the one still waiting stays down
    assert np.allclose(rig.roles.abort_z[:2], 6.0)
    goal = rig.roles.abort_goal(np.array([0, 1]), rig.pos)  # over its landing slot, at its own height
    assert np.allclose(goal[:, :2], rig.tl.slot_enu_m[:2, :2]) and np.allclose(goal[:, 2], 6.0)
    rig.roles.abort(rig.pos)  # the same single request again: nothing more
    assert rig.sent.take() == []
    rig.roles.request_abort()
    rig.roles.abort(rig.pos)
    assert list(rig.roles.role) == [Role.FAILSAFE, Role.FAILSAFE, Role.OUT]
    assert rig.sent.take() == [(1, "set mode LAND"), (2, "set mode LAND")]
    assert rig.events[-1] == (0, "abort", "second abort: LAND everyone where they are")
    rig.roles.request_abort()
    rig.roles.abort(rig.pos)
    assert rig.sent.take() == []  # a third request does not land them twice


def test_abort_descends_in_the_column_then_lands() -> None:
    rig = Rig(1, abort_column_m=1.0, abort_clearance_m=2.0, abort_land_margin_m=0.3)
    rig.roles.role[0] = Role.SHOW
    rig.put(rig.states[0], 3.0, True, LandedState.IN_AIR)
    rig.pos[0, :2] = rig.tl.slot_enu_m[0, :2] + [1.5, 0.0]
    rig.roles.request_abort()
    rig.roles.abort(rig.pos)
    assert rig.roles.abort_z[0] == pytest.approx(rig.cfg.landing_alt_m + 2.0)  # at least the clearance up
    idx = np.array([0])
    assert rig.roles.abort_goal(idx, rig.pos)[0, 2] == pytest.approx(4.5)  # 1.5 m off the column: not yet
    rig.pos[0, :2] = rig.tl.slot_enu_m[0, :2] + [0.9, 0.0]
    assert rig.roles.abort_goal(idx, rig.pos)[0, 2] == pytest.approx(rig.cfg.landing_alt_m)
    assert rig.sent.take() == []
    rig.pos[0, 2] = rig.cfg.landing_alt_m + 0.2
    rig.roles.abort_goal(idx, rig.pos)
    assert Role(rig.roles.role[0]) == Role.LAND and rig.sent.take() == [(1, "set mode LAND")]


def test_a_written_off_vehicle_found_airborne_is_landed() -> None:
    rig = Rig(3, ground_alt_m=0.5)
    rig.roles.role[:] = Role.OUT
    rig.put(rig.states[0], 0.4, True, LandedState.IN_AIR)  # says it is in the air
    rig.put(rig.states[1], 0.6, True, LandedState.ON_GROUND)  # above ground_alt_m
    rig.put(rig.states[2], 0.4, True, LandedState.ON_GROUND)  # armed on the ground: not airborne
    rig.step(30.0)
    assert list(rig.roles.role) == [Role.FAILSAFE, Role.FAILSAFE, Role.OUT]
    assert rig.sent.take() == [(1, "set mode LAND"), (2, "set mode LAND")]
    assert rig.kinds() == ["airborne", "airborne"]
    rig.roles.role[0] = Role.OUT
    rig.roles.lost[0] = True  # lost: we cannot tell, and nothing is sent
    rig.step(31.0)
    assert rig.sent.take() == []


def test_disarmed_in_the_air_is_a_failsafe_until_it_is_down() -> None:
    rig = Rig(2)
    rig.roles.role[:] = Role.SHOW
    for st in rig.states:
        rig.put(st, 6.0, True, LandedState.IN_AIR)
    rig.states[0].armed = False
    rig.step(10.0)
    assert list(rig.roles.role) == [Role.FAILSAFE, Role.SHOW]
    assert rig.events == [(1, "disarmed", "disarmed in the air: avoided until it is down")]
    assert rig.sent.take() == []  # nothing it would obey: it is avoided
    rig.states[0].landed_state = LandedState.ON_GROUND
    rig.step(10.1)  # it says it is down, but is still 6 m up (falling): not landed
    assert Role(rig.roles.role[0]) == Role.FAILSAFE
    rig.put(rig.states[0], 0.1, False, LandedState.ON_GROUND)
    rig.states[0].heartbeat_wall_s = WALL_S - 2.5  # its armed flag is older than heartbeat_fresh_s
    rig.step(12.0)
    assert Role(rig.roles.role[0]) == Role.FAILSAFE
    rig.states[0].heartbeat_wall_s = WALL_S
    rig.step(12.1)
    assert Role(rig.roles.role[0]) == Role.DONE and rig.kinds()[-1] == "landed"


def test_a_vehicle_failsafe_mode_is_reported_with_its_recent_text() -> None:
    rig = Rig(2, failsafe_text_s=3.0)
    rig.roles.role[:] = Role.SHOW
    for st in rig.states:
        rig.put(st, 6.0, True, LandedState.IN_AIR)
        st.custom_mode = COPTER_MODES["RTL"]
    rig.states[0].statustexts.append((WALL_S - 2.0, 2, "Battery failsafe"))
    rig.states[1].statustexts.append((WALL_S - 4.0, 2, "Old news"))
    rig.step(10.0)
    assert list(rig.roles.role) == [Role.FAILSAFE, Role.FAILSAFE]
    assert [text for _, _, text in rig.events] == ["vehicle switched to RTL: Battery failsafe",
                                                  "vehicle switched to RTL"]


def test_a_landed_vehicle_still_armed_is_disarmed_again() -> None:
    rig = Rig(1, ground_disarm_s=5.0)
    rig.roles.role[0] = Role.LAND
    rig.put(rig.states[0], 0.0, True, LandedState.ON_GROUND)
    rig.step(30.0)
    rig.step(34.9)
    assert rig.sent.take() == []
    rig.step(35.1)
    assert rig.sent.take() == [(1, "disarm")]
    rig.step(40.0)
    assert rig.sent.take() == []  # the period starts again
    rig.step(40.2)
    assert rig.sent.take() == [(1, "disarm")]
    rig.sent.done[-1](CommandResult(1, "disarm", False, None, 3, CommandRejected(1, "disarm", "DENIED")))
    assert rig.events[-2:] == [(1, "retry", "disarm: 3 attempts"),
                               (1, "command_failed", "vehicle sysid 1: disarm rejected: DENIED")]
    rig.states[0].armed = False
    rig.step(40.3)
    assert Role(rig.roles.role[0]) == Role.DONE


def test_drift_flag_and_bubble_fence() -> None:
    rig = Rig(1, drift_flag_m=3.0, drift_land_m=10.0, drift_clear_frac=0.5)
    rig.roles.role[0] = Role.SHOW
    rig.put(rig.states[0], 6.0, True, LandedState.IN_AIR)
    off = rig.pos.copy()
    for dx, flagged in ((3.1, True), (2.0, True), (1.4, False)):
        off[0, 0] = rig.pos[0, 0] + dx
        rig.step(10.0, off)
        assert bool(rig.roles.drift_flagged[0]) is flagged, dx
    off[0, 0] = rig.pos[0, 0] + 10.5
    rig.step(10.1, off)
    assert Role(rig.roles.role[0]) == Role.FAILSAFE and rig.sent.take() == [(1, "set mode LAND")]
    assert rig.kinds() == ["drift", "bubble_fence"]


def test_every_threshold_is_a_flag() -> None:
    """The thresholds the role machine uses are FlightConfig fields: --help shows each with its unit."""
    import argparse

    from gcs.options import add_options

    p = argparse.ArgumentParser()
    add_options(p, FlightConfig)
    text = " ".join(p.format_help().split())
    for flag in ("--ground-alt-m", "--takeoff-done-frac", "--takeoff-tries", "--climbing-alt-m", "--takeoff-grace-s",
                 "--heartbeat-fresh-s", "--ground-disarm-s", "--failsafe-text-s", "--drift-clear-frac",
                 "--abort-column-m", "--abort-clearance-m", "--abort-land-margin-m", "--end-wait-s"):
        assert flag in text, flag
    assert "(default: 0.5) [> 0 and <= 10 m]" in text


def test_takeoff_climbs_at_the_plans_climb_speed() -> None:
    """Before NAV_TAKEOFF: DO_CHANGE_SPEED type 2 (climb) at the plan's mean climb from liftoff (0.2 m) to
    the takeoff altitude (the line show: 6 m in 5 s, smoothstep), so the takeoff does not run ahead of
    the plan at the vehicle's own 2.5 m/s; a refusal is an event and the takeoff goes on; off with
    takeoff_climb_match=False."""
    rig = Rig(1)
    params: list[tuple[float, ...]] = []
    orig = rig.sent.send_command
    rig.sent.send_command = lambda sysid, cid, p, done=None: (params.append(p), orig(sysid, cid, p, done))[1]  # type: ignore[method-assign]
    rig.step(float(rig.tl.liftoff_s[0]))
    assert rig.sent.take() == [(1, "DO_CHANGE_SPEED"), (1, "NAV_TAKEOFF")]
    want = (2.5 - 0.2) / float(rig.tl.handover_s[0] - rig.tl.liftoff_s[0])
    assert params[0][:2] == (2, pytest.approx(want)) and 0.5 < want < 2.5
    rig.sent.done[0](CommandResult(1, "DO_CHANGE_SPEED", False, 3, 1,
                                   CommandRejected(1, "DO_CHANGE_SPEED", "UNSUPPORTED", "")))
    assert rig.kinds() == ["command_failed"] and Role(rig.roles.role[0]) == Role.TAKEOFF
    off = Rig(1, takeoff_climb_match=False)
    off.step(float(off.tl.liftoff_s[0]))
    assert off.sent.take() == [(1, "NAV_TAKEOFF")]
