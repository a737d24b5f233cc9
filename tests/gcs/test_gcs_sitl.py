"""The ground station against real SITL vehicles (JSBSim + MAVLink 2 over UDP), few drones, sped up:
links and commands, pre-flight refusals, a show flown end to end, each failsafe path, signing, abort."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import CommandRejected, CommandTimeout, PreflightFailed
from gcs.flightdata import FlightConfig
from gcs.links import Fleet, LinkConfig
from gcs.preflight import PreflightConfig, run_preflight
from gcs.session import Outputs, fly_show
from sitl.config import VehicleConfig
from sitl.faults import Fault
from tests.gcs.showkit import line_show
from tests.gcs.sitl_peer import SitlThread

SPEEDUP = 5.0
FAST_LINKS = LinkConfig(ack_timeout_s=0.3, retries=2)


def _homes(show, offset_ne=(0.0, 0.0)):
    return [(d.home_m[1] + offset_ne[0], d.home_m[0] + offset_ne[1]) for d in show.drones]


def _fly(show, base, tmp_path=None, key=None, on_tick=None, on_flight=None, sim_kw=None, **cfg):
    """Fly ``show`` against SITL vehicles at its homes; on_tick(t, sim, flight) runs every tick."""
    holder = {}
    flight_cfg = FlightConfig(speedup=SPEEDUP, clock="vehicle", **cfg)
    with SitlThread(_homes(show), base, SPEEDUP, signing_key=key, **(sim_kw or {})) as sim:
        outputs = Outputs(tmp_path / "r.json", tmp_path / "r.rrd") if tmp_path else Outputs()
        out = fly_show(show, [("127.0.0.1", base + i) for i in range(show.drone_count)], key, flight_cfg,
                       PreflightConfig(), FAST_LINKS, outputs,
                       on_flight=lambda f: holder.__setitem__("f", f) if f is not None else None,
                       on_tick=(lambda t: on_tick(t, sim, holder["f"])) if on_tick else None)
        final = sim.call(lambda w: {s: (v.armed, v.phase.name, v.crashed) for s, v in w.vehicles.items()})
    return out.report, final


def test_links_telemetry_commands_and_rejections(free_ports) -> None:
    show = line_show(2)
    base = free_ports(2)
    with SitlThread(_homes(show), base, SPEEDUP), Fleet([("127.0.0.1", base), ("127.0.0.1", base + 1)],
                                                          config=FAST_LINKS) as fleet:
        pre = run_preflight(fleet, show)
        assert pre.ok, pre.table()
        st = fleet.link(2).state
        assert st.home_lat_lon_deg is not None and st.battery_pct == pytest.approx(100, abs=1)
        assert np.allclose(pre.frame.ned_to_enu(1, np.array(st.pos_ned_m))[:2], show.drones[1].home_m[:2], atol=0.2)
        res = fleet.run_commands([(2, mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 5.0))])
        err = res[0].error
        assert isinstance(err, CommandRejected)
        assert "vehicle sysid 2" in str(err) and "NAV_TAKEOFF" in str(err) and "FAILED" in str(err)
        res = fleet.run_commands([(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4)), (2, mavlink.MAV_CMD_DO_SET_MODE, (1, 4))])
        assert [r.sysid for r in res] == [1, 2] and all(r.ok for r in res)
        assert fleet.wait(lambda: all(lk.state.mode_name == "GUIDED" for lk in fleet.links), 5.0)


def test_commands_get_through_packet_loss_by_retrying(free_ports) -> None:
    show = line_show(3)
    base = free_ports(3)
    lossy = dataclasses.replace(FAST_LINKS, retries=20, ack_timeout_s=0.1)
    with SitlThread(_homes(show), base, SPEEDUP) as sim, Fleet([("127.0.0.1", base + i) for i in range(3)],
                                                                 config=lossy) as fleet:
        # the vehicles' own packet_loss fault: 40 % of the datagrams each way are dropped on their side
        sim.call(lambda w: w.inject(Fault("packet_loss", rate=0.4, duration_s=1000.0)))
        assert fleet.wait(lambda: sim.call(lambda w: w.endpoints[3].loss_rate) == 0.4, 5.0)
        for mode in (4, 5, 4, 5, 4):  # GUIDED, LOITER, ...: at least 15 datagrams reach the vehicles' side
            results = fleet.run_commands([(s, mavlink.MAV_CMD_DO_SET_MODE, (1, mode)) for s in (1, 2, 3)])
            assert all(r.ok for r in results)  # P(21 straight losses at 64 %) < 1e-4 per vehicle
        assert sim.call(lambda w: sum(ep.counters.link_dropped for ep in w.endpoints.values())) > 0


def test_command_timeout_names_vehicle_and_command(free_ports) -> None:
    base = free_ports(2)
    with Fleet([("127.0.0.1", base), ("127.0.0.1", base + 1)], config=FAST_LINKS) as fleet:
        res = fleet.run_commands([(2, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))])
    err = res[0].error
    assert isinstance(err, CommandTimeout) and err.attempts == 3
    assert str(err) == "vehicle sysid 2: arm not acknowledged after 3 attempts (0.3 s each)"


def test_preflight_refusals(free_ports) -> None:
    show = line_show(3)
    base = free_ports(3)
    # vehicle 3 stands 5 m from its show home; vehicles 1 and 2 fail its pre-arm checks (battery below minimum)
    homes = _homes(show)
    homes[2] = (homes[2][0] + 5.0, homes[2][1])
    show_origin = dataclasses.replace(show.frame, origin_lat_deg=-35.363262, origin_lon_deg=149.165237, origin_alt_m=584)
    placed = dataclasses.replace(show, frame=show_origin)
    with SitlThread(homes[:2], base, SPEEDUP, vehicle=VehicleConfig(battery_low_mah=6000.0)) as _a, \
            SitlThread(homes[2:], base + 2, SPEEDUP, first_sysid=3) as _b:
        with Fleet([("127.0.0.1", base + i) for i in range(3)], config=FAST_LINKS) as fleet:
            pre = run_preflight(fleet, placed, PreflightConfig(connect_timeout_s=5.0))
    assert not pre.ok
    problems = {v.sysid: " ".join(v.problems) for v in pre.vehicles}
    # the vehicles' own reason, from the PreArm STATUSTEXT they repeat while disarmed
    assert "not armable: PreArm: Battery below minimum" in problems[1]
    assert "not armable: PreArm: Battery below minimum" in problems[2]
    assert "sysid 1: not armable: PreArm: Battery below minimum" in pre.summary()
    assert "5.0 m from its show home" in problems[3]
    assert pre.vehicles[2].home_error_m == pytest.approx(5.0, abs=0.2)
    assert "pre-flight refused: 3 of 3" in pre.summary()


def test_preflight_refuses_missing_vehicle_and_low_battery(free_ports, tmp_path) -> None:
    show = line_show(2)
    base = free_ports(2)
    with SitlThread(_homes(show)[:1], base, SPEEDUP):
        with pytest.raises(PreflightFailed) as exc:
            fly_show(show, [("127.0.0.1", base), ("127.0.0.1", base + 1)], None, FlightConfig(),
                     PreflightConfig(connect_timeout_s=2.0, min_battery_pct=101.0), FAST_LINKS,
                     Outputs(tmp_path / "refused.json"))
    checks = {v.sysid: v.problems for v in exc.value.report.vehicles}
    assert any("battery 100% < 101%" in p for p in checks[1])
    assert checks[2] == ["no heartbeat within 2 s"]
    assert not (tmp_path / "refused.json").exists()  # a refusal leaves the flight report's path alone
    saved = json.loads((tmp_path / "refused.refused.json").read_text())
    assert saved["landed"] is False and "refused" in saved["refused"]


def test_short_show_flown_end_to_end(free_ports, tmp_path) -> None:
    show = line_show(3)
    report, final = _fly(show, free_ports(3), tmp_path)
    assert report["landed"] is True and report["flown"] is True and not report["aborted"]
    assert all(not armed and phase == "ON_GROUND" for armed, phase, _ in final.values())
    cp = report["closest_pair"]
    assert 3.5 < cp["distance_m"] <= 4.1  # planned 4 m apart
    for tr in report["tracking"].values():
        assert tr["samples"] > 100 and tr["rms_m"] < 1.0 and tr["max_m"] < 3.0
    assert report["led_timing"]["keyframes"] == 6 and report["led_timing"]["missed"] == 0
    assert report["led_timing"]["max_abs_s"] < 0.25
    assert report["loop"]["rate_hz_show"] > 9.0
    assert not [e for e in report["events"] if e["kind"] not in ("landed", "retry", "param_set")], report["events"]
    # raised or set on each vehicle: WPNAV_SPEED_DN to the show, and what stock ArduPilot lacks for a show
    # (LEDs, a GCS failsafe that lands, the show's accelerations)
    set_names = sorted(e["text"].split()[0] for e in report["events"] if e["kind"] == "param_set")
    assert set_names == sorted(["FS_GCS_ENABLE", "NTF_LED_OVERRIDE", "PSC_JERK_XY", "PSC_JERK_Z", "WPNAV_ACCEL", "WPNAV_ACCEL_Z",
                                  "WPNAV_SPEED_DN"] * 3)
    assert (tmp_path / "r.png").stat().st_size > 10_000 and (tmp_path / "r.rrd").stat().st_size > 1000


def test_lost_link_is_avoided_and_lands_on_its_own(free_ports) -> None:
    show = line_show(3)
    state = {"done": False}

    def tick(t, sim, flight):
        if t >= 8.0 and not state["done"]:
            state["done"] = True
            sim.call(lambda w: w.inject(Fault("link_loss", sysid=2, duration_s=8.0)))

    report, final = _fly(show, free_ports(3), on_tick=tick)
    kinds = [(e["sysid"], e["kind"]) for e in report["events"]]
    assert (2, "link_lost") in kinds and (2, "link_regained") in kinds
    assert (2, "vehicle_failsafe") in kinds  # it landed on its own setpoint-loss failsafe
    assert report["landed"] is True and all(not a for a, _, _ in final.values())
    assert report["flown"] is False and report["left_show"] == [2]  # so `fly` exits 1
    assert report["closest_pair"]["distance_m"] > 2.0


def test_drift_flag_and_bubble_fence(free_ports) -> None:
    """GPS glitches: vehicle 3's estimate jumps 5 m (flagged, flies on), vehicle 1's 12 m (sent to land)."""
    show = line_show(3, spacing_m=6.0)
    state = {"done": False}

    def tick(t, sim, flight):
        if t >= 8.0 and not state["done"]:
            state["done"] = True
            sim.call(lambda w: w.inject(Fault("gps_glitch", sysid=1, duration_s=30.0, offset_m=(12.0, 0.0, 0.0))))
            sim.call(lambda w: w.inject(Fault("gps_glitch", sysid=3, duration_s=30.0, offset_m=(5.0, 0.0, 0.0))))

    report, final = _fly(show, free_ports(3), on_tick=tick)
    kinds = [(e["sysid"], e["kind"]) for e in report["events"]]
    assert (1, "bubble_fence") in kinds
    assert (3, "drift") in kinds and (3, "bubble_fence") not in kinds
    assert report["landed"] is True and all(not a for a, _, _ in final.values())
    assert report["left_show"] == [1]
    landed_t = {e["sysid"]: e["t_s"] for e in report["events"] if e["kind"] == "landed"}
    fence_t = next(e["t_s"] for e in report["events"] if e["kind"] == "bubble_fence")
    # vehicle 1 was sent down at once (its LAND descends at LAND_SPEED, so it touches down ~12 s later);
    # vehicle 3 finished the show, whose planned touchdown is at 23 s (+1 s start lead)
    assert fence_t < 12.0 and landed_t[1] < landed_t[3] - 2.0 and landed_t[3] > 22.0


def test_abort_lands_everyone_separated(free_ports) -> None:
    show = line_show(3)

    def tick(t, sim, flight):
        if t >= 9.0 and not flight.record.aborted:
            flight.request_abort("test abort")

    report, final = _fly(show, free_ports(3), on_tick=tick)
    assert report["aborted"] is True and report["landed"] is True
    assert any(e["kind"] == "abort" for e in report["events"])
    assert all(not a and p == "ON_GROUND" for a, p, _ in final.values())
    assert report["closest_pair"]["distance_m"] > 3.0
    landed = [e["t_s"] for e in report["events"] if e["kind"] == "landed"]
    # flown to the end they touch down at about 27-29 s (plan end 23 s + LAND from 2.5 m);
    # aborted at 9 s, most are down well before that (SITL's landed detector sometimes takes a while)
    assert len(landed) == 3 and sorted(landed)[1] < show.duration_s + 2.0, landed


def test_signing_rogue_unsigned_sender_cannot_command(free_ports) -> None:
    show = line_show(1)
    base = free_ports(1)
    key = bytes(range(32))
    with SitlThread(_homes(show), base, SPEEDUP, signing_key=key) as sim:
        with Fleet([("127.0.0.1", base)], config=FAST_LINKS) as rogue:
            res = rogue.run_commands([(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4))])
            assert isinstance(res[0].error, CommandTimeout)
            res = rogue.run_commands([(1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))])
            assert isinstance(res[0].error, CommandTimeout)
        assert sim.call(lambda w: (w.vehicles[1].armed, w.vehicles[1].mode.name)) == (False, "STABILIZE")
        with Fleet([("127.0.0.1", base)], signing_key=key, config=FAST_LINKS) as gcs:
            assert run_preflight(gcs, show).ok
            res = gcs.run_commands([(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4))])
            assert res[0].ok
            res = gcs.run_commands([(1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))])
            assert res[0].ok
        assert sim.call(lambda w: w.vehicles[1].armed) is True
        assert sim.call(lambda w: w.endpoints[1].counters.rejected_signature) > 0


@pytest.mark.parametrize("orca_on", [True, pytest.param(False, marks=pytest.mark.slow)], ids=["orca", "control"])
def test_orca_steers_around_a_vehicle_whose_link_is_lost(free_ports, orca_on: bool) -> None:
    """B loses its link at 6 s and stays at the spot A is planned to fly into at 15 s: A must go around.

    The control run (``-m slow``) flies the same with ORCA effectively off (radius 0.01 m, no obstacle
    growth): A then passes inside ORCA's protected spheres, so the test would notice ORCA not working.
    """
    from gcs.orca import OrcaConfig
    from tests.gcs.showkit import crossing_show

    show = crossing_show()
    state = {"lost": False, "min_true_m": np.inf}

    def tick(t, sim, flight):
        if t >= 6.0 and not state["lost"]:
            state["lost"] = True
            sim.call(lambda w: w.inject(Fault("link_loss", sysid=1, duration_s=20.0)))
        a, b = sim.call(lambda w: (np.array(w.vehicles[2].dyn.state.pos_ned_m), np.array(w.vehicles[1].dyn.state.pos_ned_m)))
        if -a[2] > 0.5 and -b[2] > 0.5:
            state["min_true_m"] = min(state["min_true_m"], float(np.linalg.norm(a - b)))

    orca = OrcaConfig() if orca_on else OrcaConfig(radius_m=0.01, obstacle_growth_m_s=0.0)
    # B's own GCS failsafe (FS_GCS_TIMEOUT 5 s, then LAND) would take it down out of A's way before A
    # arrives: a longer timeout keeps it hovering in A's path for the whole approach
    holds = dataclasses.replace(VehicleConfig(), gcs_timeout_s=30.0)
    report, final = _fly(show, free_ports(2), on_tick=tick, link_timeout_s=1.0, orca=orca, sim_kw={"vehicle": holds})
    print(f"orca {'on' if orca_on else 'off'}: closest true distance {state['min_true_m']:.3f} m")
    kinds = [(e["sysid"], e["kind"]) for e in report["events"]]
    assert (1, "link_lost") in kinds
    # true distance (JSBSim state) against ORCA's protected spheres (2 x 1 m)
    if orca_on:
        assert state["min_true_m"] > 2.0, state
        assert all(not a for a, _, _ in final.values())
    else:
        assert state["min_true_m"] < 2.0, state


def test_preflight_raises_slow_vertical_speeds_to_the_show(free_ports) -> None:
    show = line_show(2)  # descends at up to 1.8 m/s, envelope 2 m/s; ArduPilot's WPNAV_SPEED_DN default is 1.5 m/s
    base = free_ports(2)
    with SitlThread(_homes(show), base, SPEEDUP) as sim, \
            Fleet([("127.0.0.1", base), ("127.0.0.1", base + 1)], config=FAST_LINKS) as fleet:
        assert fleet.set_param("WPNAV_SPEED_UP", 120.0, [2]) == []  # vehicle 2 climbs slowly too
        # an explicit operator setting (--set-param) is left alone: only a warning
        pre = run_preflight(fleet, show, fixed=("WPNAV_SPEED_DN", "WPNAV_SPEED_UP"))
        assert pre.ok and [e for e in pre.events if e[2].startswith("WPNAV_SPEED")] == []
        assert [w.split(" m/s")[0] for w in pre.warnings] == ["WPNAV_SPEED_UP 1.20", "WPNAV_SPEED_DN 1.50"]
        pre = run_preflight(fleet, show)
        assert pre.ok and pre.warnings == [], pre.table()
        speed = [e for e in pre.events if e[2].startswith("WPNAV_SPEED")]
        assert sorted((s, t.split(" ")[0]) for s, k, t in speed if k == "param_set") == [
            (1, "WPNAV_SPEED_DN"), (2, "WPNAV_SPEED_DN"), (2, "WPNAV_SPEED_UP")]
        assert "150 -> 200 cm/s" in speed[-1][2]
        cfgs = sim.call(lambda w: [(v.cfg.max_speed_up_m_s, v.cfg.max_speed_down_m_s) for v in w.vehicles.values()])
        assert cfgs == [(2.5, 2.0), (2.0, 2.0)]  # raised to the envelope, never lowered
        assert run_preflight(fleet, show).events == []  # nothing left to raise
        assert fleet.set_param("NO_SUCH_PARAM", 1.0) == [1, 2]


def test_preflight_refuses_a_vehicle_that_refuses_the_speed_parameter(free_ports) -> None:
    show = line_show(2)
    base = free_ports(2)
    with SitlThread(_homes(show), base, SPEEDUP) as sim, \
            Fleet([("127.0.0.1", base), ("127.0.0.1", base + 1)], config=FAST_LINKS) as fleet:
        def stubborn(w) -> None:
            h = w.endpoints[2].handlers
            h._table["PARAM_SET"] = lambda m: h._send_param(h.names.index("WPNAV_SPEED_DN")) or True

        sim.call(stubborn)
        pre = run_preflight(fleet, show)
    assert not pre.ok
    assert pre.vehicles[0].problems == []
    probs = pre.vehicles[1].problems
    assert probs[0] == "refused PARAM_SET WPNAV_SPEED_DN=200 (show's vertical speed 2.00 m/s; it reads 150)"
    # the show's other needs are refused too (this vehicle answers every PARAM_SET with WPNAV_SPEED_DN),
    # each named with its parameter
    assert [p.split(" ")[0] for p in probs[1:]] == ["NTF_LED_OVERRIDE", "FS_GCS_ENABLE", "WPNAV_ACCEL", "WPNAV_ACCEL_Z",
                                                     "PSC_JERK_XY", "PSC_JERK_Z"]
    assert "sysid 2: refused PARAM_SET WPNAV_SPEED_DN=200" in pre.summary()
    assert {(s, k) for s, k, _ in pre.events} == {(1, "param_set")}


def test_motor_failure_is_landed_or_down_and_the_others_finish(free_ports) -> None:
    show = line_show(3, spacing_m=6.0)
    state = {"done": False}

    def tick(t, sim, flight):
        if t >= 8.0 and not state["done"]:
            state["done"] = True
            sim.call(lambda w: w.inject(Fault("motor", sysid=3, motor=0, duration_s=0.0)))

    report, final = _fly(show, free_ports(3), on_tick=tick)
    mine = [e["kind"] for e in report["events"] if e["sysid"] == 3]
    assert "bubble_fence" in mine or "crashed" in mine or "drift" in mine, mine
    assert report["landed"] is True and all(not a for a, _, _ in final.values())
    landed_t = {e["sysid"]: e["t_s"] for e in report["events"] if e["kind"] == "landed"}
    assert landed_t[3] < min(landed_t[1], landed_t[2]) - 10.0, report["events"]  # 3 came down early
    assert report["closest_pair"]["distance_m"] > 3.0
    if "crashed" in mine:
        assert report["crashed"] == [3]
        # the vehicle's crash report, not the "PreArm: Vehicle crashed" it repeats once disarmed
        assert [e["text"] for e in report["events"] if e["kind"] == "crashed"] == ["Crash: Disarming"]
