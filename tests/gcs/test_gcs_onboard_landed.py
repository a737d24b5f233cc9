"""Onboard mode's landed check (issue 17): a vehicle flying its own show is down when it says so — disarmed
with its show stage LANDED (or EXTENDED_SYS_STATE ON_GROUND) — and its position is sane (low, still), even
where its reported height is off by a few metres (Skybrush's firmware in SITL reports 2-5 m while it stands
on the ground in show mode). Stream mode's rule (below ``ground_alt_m``) is unchanged."""

from __future__ import annotations

import json

import pytest

from clipswarm.cli import main
from gcs import showproto as sp
from gcs.flightdata import Role
from gcs.links import LandedState
from shows.io import write_show
from tests.gcs.showkit import line_show
from tests.gcs.test_gcs_onboard import Rig, flying
from tests.ports import free_udp_base


def _landing(**onboard: float) -> Rig:
    rig = Rig(1, **onboard)
    flying(rig, 0, float(rig.tl.liftoff_s[0]) + 2.0)
    rig.step(float(rig.tl.land_s[0]) + 0.01)
    assert rig.roles.role[0] == Role.LAND
    return rig


def _down_at(rig: Rig, alt_m: float, stage: sp.Stage, landed: LandedState,
             vel_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Role:
    rig.stage[0] = stage
    rig.put(rig.states[0], alt_m, armed=False, landed=landed)
    rig.states[0].vel_ned_m_s = vel_ned_m_s
    rig.step(float(rig.tl.land_s[0]) + 5.0)
    return Role(rig.roles.role[0])


def test_disarmed_and_stage_landed_is_down_though_it_reports_metres_up() -> None:
    rig = _landing()
    assert _down_at(rig, 4.5, sp.Stage.LANDED, LandedState.UNDEFINED) == Role.DONE
    assert ("landed" in rig.kinds()) and rig.sent.take() == []


def test_on_ground_landed_state_is_the_vehicles_word_too() -> None:
    assert _down_at(_landing(), 3.0, sp.Stage.LANDING, LandedState.ON_GROUND) == Role.DONE


@pytest.mark.parametrize("alt_m, stage, landed, vel, why", [
    (4.5, sp.Stage.LANDING, LandedState.UNDEFINED, (0.0, 0.0, 0.0), "it does not say it is down"),
    (4.5, sp.Stage.LANDED, LandedState.IN_AIR, (0.0, 0.0, 0.0), "EXTENDED_SYS_STATE says in the air"),
    (4.5, sp.Stage.LANDED, LandedState.UNDEFINED, (0.0, 0.0, 3.0), "it is falling"),
    (4.5, sp.Stage.LANDED, LandedState.UNDEFINED, (0.8, 0.0, 0.0), "it is drifting sideways"),
    (12.0, sp.Stage.LANDED, LandedState.UNDEFINED, (0.0, 0.0, 0.0), "it reports itself above landed_alt_m"),
])
def test_not_down_without_the_word_or_with_an_insane_position(alt_m, stage, landed, vel, why) -> None:
    assert _down_at(_landing(), alt_m, stage, landed, vel) == Role.LAND, why


def test_the_bounds_are_settings() -> None:
    assert _down_at(_landing(landed_alt_m=3.0), 4.5, sp.Stage.LANDED, LandedState.UNDEFINED) == Role.LAND
    assert _down_at(_landing(landed_alt_m=5.0), 4.5, sp.Stage.LANDED, LandedState.UNDEFINED) == Role.DONE


def test_the_height_rule_alone_still_takes_a_low_disarmed_vehicle() -> None:
    assert _down_at(_landing(), 0.2, sp.Stage.LANDING, LandedState.UNDEFINED) == Role.DONE


@pytest.mark.slow
def test_rehearsal_lands_though_the_vehicle_reports_itself_high(tmp_path, capsys) -> None:
    """Our SITL with the fork's symptom: from 19 s of show (the landing) sysid 2's position estimate is
    1.6 m high (gps_glitch, NED offset (0, 0, -1.6)), so standing disarmed on the ground in stage LANDED it
    reports 1.6 m, above stream mode's 0.5 m; the ground station takes its word and reports everyone landed."""
    show = tmp_path / "line.json"
    write_show(line_show(2), show)
    faults = tmp_path / "faults.txt"
    faults.write_text('{"kind": "gps_glitch", "sysid": 2, "at_s": 19, "duration_s": 120, "offset_m": [0, 0, -1.6]}\n')
    report = tmp_path / "flight.json"
    code = main(["rehearse", str(show), "--mode", "onboard", "--speedup", "4", "--base-port", str(free_udp_base(2)),
                 "--faults", str(faults), "--report", str(report), "--quiet"])
    rep = json.loads(report.read_text())
    err = capsys.readouterr().err
    assert code == 0 and rep["landed"] is True, err[-3000:]
    assert {v["sysid"]: v["final_role"] for v in rep["vehicles"]} == {1: "DONE", 2: "DONE"}
    landed = [e for e in rep["events"] if e["kind"] == "landed"]
    assert sorted(e["sysid"] for e in landed) == [1, 2]
    assert not [e for e in rep["events"] if e["kind"] == "not_landed"]
