"""Pure parts of the ground station: frames, show sampling and timeline, ORCA correction, report maths,
fleet specs, key files, options."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from gcs.errors import ConfigError, SigningKeyError
from gcs.flightdata import FlightConfig, FlightRecord, Role
from gcs.frames import FrameMap, homes_fitted, homes_from_origin, latlon_to_ne_m, ne_to_show_xy, show_xy_to_ne
from gcs.links import parse_fleet
from gcs.options import add_options, build
from gcs.orca import OrcaConfig, OrcaCorrector
from gcs.plan import timeline
from gcs.report import closest_pair, led_timing, tracking
from gcs.signing import read_signing_key
from shows.sampler import FleetSampler
from tests.gcs.showkit import line_show


@pytest.mark.parametrize("heading", [0.0, 37.0, 90.0, 200.0])
def test_show_xy_round_trip_and_axes(heading: float) -> None:
    ne = np.random.default_rng(1).normal(size=(20, 2)) * 50
    assert np.allclose(show_xy_to_ne(ne_to_show_xy(ne, heading), heading), ne)
    # +y of the show points at compass bearing `heading`
    xy = ne_to_show_xy(np.array([[np.cos(np.radians(heading)), np.sin(np.radians(heading))]]), heading)
    assert np.allclose(xy, [[0.0, 1.0]], atol=1e-12)


def test_frame_map_ned_enu() -> None:
    fm = FrameMap(np.array([[10.0, 20.0, 0.0], [-5.0, 0.0, 0.0]]), heading_deg=0.0)
    # 3 m north, 4 m east, 6 m up of vehicle 1's home
    enu = fm.ned_to_enu(1, np.array([3.0, 4.0, -6.0]))
    assert np.allclose(enu, [-1.0, 3.0, 6.0])
    assert np.allclose(fm.enu_to_ned(1, enu), [3.0, 4.0, -6.0])
    assert np.allclose(fm.vel_ned_to_enu(np.array([1.0, 2.0, 3.0])), [2.0, 1.0, -3.0])


def test_geodetic_homes_and_fit() -> None:
    lat0, lon0 = -35.36, 149.16
    ne = np.array([[0.0, 0.0], [0.0, 3.0], [3.0, 0.0]])
    lat = lat0 + np.degrees(ne[:, 0] / 6378137.0)
    lon = lon0 + np.degrees(ne[:, 1] / (6378137.0 * np.cos(np.radians(lat0))))
    ll = np.column_stack([lat, lon])
    assert np.allclose(latlon_to_ne_m(lat0, lon0, lat, lon), ne, atol=1e-6)
    homes = homes_from_origin(ll, lat0, lon0, 0.0)
    assert np.allclose(homes[:, :2], ne[:, ::-1], atol=1e-6)  # x east, y north
    show_homes = homes + [100.0, -50.0, 0.0]
    assert np.allclose(homes_fitted(ll, show_homes, 0.0), show_homes, atol=1e-6)


def test_sampler_matches_show_model() -> None:
    show = line_show(4)
    s = FleetSampler(show)
    for t in (-1.0, 0.0, 2.3, 5.0, 11.9, 30.0):
        pos, vel, _ = s.state(t)
        for i, d in enumerate(show.drones):
            p, v, _ = d.trajectory.sample(t)
            assert np.allclose(pos[i], p[0]) and np.allclose(vel[i], v[0])
        assert np.allclose(s.colours(t), show.sample_colours(np.array([t]))[:, 0])


def test_timeline_takeoff_and_landing_times() -> None:
    show = line_show(2)
    tl = timeline(show, takeoff_alt_m=2.5, landing_alt_m=2.5)
    z = lambda i, t: show.drones[i].trajectory.sample(t)[0][0, 2]  # noqa: E731
    for i in range(2):
        assert z(i, tl.handover_s[i]) == pytest.approx(2.5, abs=0.05)
        assert z(i, tl.land_s[i]) == pytest.approx(2.5, abs=0.05)
        assert 0 < tl.liftoff_s[i] < tl.handover_s[i] < tl.land_s[i] < tl.end_s
        assert np.allclose(tl.slot_enu_m[i], show.drones[i].home_m)


def _orca(n: int) -> OrcaCorrector:
    return OrcaCorrector(n, 0.1, OrcaConfig())


def test_orca_leaves_free_vehicles_alone() -> None:
    c = _orca(2)
    live = np.array([[0.0, 0, 10], [20.0, 0, 10]])
    plan_vel = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    out = c.step(live, plan_vel, live, plan_vel, np.array([True, True]), np.array([False, False]))
    assert not out.corrected.any()
    assert np.allclose(out.vel_enu_m_s, plan_vel, atol=1e-6)


def test_orca_avoids_a_lost_vehicle_in_the_way() -> None:
    """Vehicle 0 flies its plan towards the last known position of silent vehicle 1: ORCA turns it away,
    and integrating ORCA's velocities keeps them apart by the padded diameter."""
    c = _orca(2)
    cfg = OrcaConfig()
    pos = np.array([[0.0, 0, 10], [8.0, 0.2, 10]])
    vel = np.array([[2.0, 0, 0], [0.0, 0, 0]])
    coop, obst = np.array([True, False]), np.array([False, True])
    closest = np.inf
    for k in range(60):
        plan_pos = pos[0] + np.array([2.0 * 0.1, 0, 0])
        out = c.step(pos, vel, np.array([plan_pos, pos[1]]), np.array([[2.0, 0, 0], [0, 0, 0]]), coop, obst)
        if k < 30:
            assert out.corrected[0] or np.linalg.norm(pos[0] - pos[1]) > 6
        vel[0] = out.vel_enu_m_s[0]
        pos[0] = pos[0] + vel[0] * 0.1
        closest = min(closest, np.linalg.norm(pos[0] - pos[1]))
    assert closest >= 2 * cfg.radius_m  # never inside the protected spheres
    assert pos[0, 0] > 8.0  # and it got past


def test_report_maths() -> None:
    rec = FlightRecord([1, 2, 3])
    for k in range(5):
        t = float(k)
        rec.t_s.append(t)
        rec.wall_s.append(t)
        pos = np.array([[0.0, 0, 10], [4.0 - 0.5 * k, 0, 10], [50.0, 0, 1.0]], dtype=np.float32)
        plan = pos.copy()
        plan[0, 0] += 0.1 * k  # vehicle 1 lags by 0.1 k
        rec.pos_enu_m.append(pos)
        rec.plan_enu_m.append(plan)
        rec.role.append(np.array([Role.SHOW, Role.SHOW, Role.SHOW], np.int8))
        rec.lost.append(np.zeros(3, bool))
    t, pos, plan = np.array(rec.t_s), np.stack(rec.pos_enu_m).astype(float), np.stack(rec.plan_enu_m).astype(float)
    role, lost = np.stack(rec.role), np.stack(rec.lost)
    cp = closest_pair(t, pos, role, 2.5)
    assert (cp["a"], cp["b"], cp["t_s"]) == (1, 2, 4.0) and cp["distance_m"] == pytest.approx(2.0)
    tr = tracking(pos, plan, role, lost, rec.sysids)
    assert tr["1"]["max_m"] == pytest.approx(0.4, abs=1e-6)
    assert tr["1"]["rms_m"] == pytest.approx(np.sqrt(np.mean((0.1 * np.arange(5)) ** 2)), abs=1e-3)
    assert tr["2"]["max_m"] == 0.0


def test_led_timing_counts_hard_switches() -> None:
    show = line_show(1)  # switches at 5 s and 12 s
    rec = FlightRecord([1])
    rec.t_s += [0.0, 20.0]
    rec.led_sent += [(0.0, 0, 0, 0, 255), (5.08, 0, 255, 0, 0), (12.2, 0, 0, 255, 0)]
    lt = led_timing(show, rec)
    assert lt["keyframes"] == 2 and lt["missed"] == 0
    assert lt["max_abs_s"] == pytest.approx(0.2, abs=1e-6) and lt["mean_abs_s"] == pytest.approx(0.14, abs=1e-6)
    rec.led_sent.pop()
    assert led_timing(show, rec)["missed"] == 1


def test_parse_fleet() -> None:
    assert parse_fleet("udpout:127.0.0.1:14550+3") == [("127.0.0.1", 14550), ("127.0.0.1", 14551), ("127.0.0.1", 14552)]
    assert parse_fleet(["udpout:127.0.0.1:15000", "udpout:localhost:15005"]) == [("127.0.0.1", 15000),
                                                                                ("localhost", 15005)]
    for bad in ("udp:127.0.0.1:1", "udpout:127.0.0.1", "udpout:127.0.0.1:65535+2", "udpout:h:1+0"):
        with pytest.raises(ConfigError, match="--fleet"):
            parse_fleet(bad)


def test_signing_key_file(tmp_path) -> None:
    good = tmp_path / "k"
    good.write_text("  " + "ab" * 16 + "cd" * 16 + "\n")
    assert read_signing_key(good) == bytes.fromhex("ab" * 16 + "cd" * 16)
    # the one contract of both sides: 64 hex characters in one piece (tests/sitl/test_sitl_signing_attacks.py)
    for text, msg in (("ab" * 31, "got 62 characters"), ("zz" * 32, "not hexadecimal"),
                      ("ab" * 16 + "\n" + "cd" * 16, "got 65 characters")):
        (tmp_path / "bad").write_text(text)
        with pytest.raises(SigningKeyError, match=msg):
            read_signing_key(tmp_path / "bad")
    with pytest.raises(SigningKeyError, match="cannot read"):
        read_signing_key(tmp_path / "missing")


def test_options_show_dataclass_defaults() -> None:
    p = argparse.ArgumentParser()
    add_options(p, FlightConfig)
    add_options(p, OrcaConfig, prefix="orca")
    assert "Setpoint rate per vehicle" in p.format_help() and "(default: 10.0)" in p.format_help()
    args = p.parse_args(["--rate-hz", "20", "--orca-radius-m", "0.8"])
    cfg = build(FlightConfig, args, orca=build(OrcaConfig, args, prefix="orca"))
    assert cfg.rate_hz == 20.0 and cfg.orca.radius_m == 0.8 and cfg.drift_land_m == FlightConfig().drift_land_m


def test_vehicle_clock_follows_the_fleet_and_freezes_when_it_stalls() -> None:
    """The show clock on the vehicles' clock: it advances with their time_boot_ms, never with the wall
    clock, and stands still when nobody is heard (a stalled simulation)."""
    from gcs.clock import ShowClock
    from gcs.links import Fleet

    wall = [100.0]
    with Fleet([("127.0.0.1", 9), ("127.0.0.1", 9)]) as fleet:
        for k, link in enumerate(fleet.links):
            link.state.boot_time_s, link.state.pos_wall_s = 50.0 + 3.0 * k, 100.0
        clock = ShowClock(fleet, speedup=4.0, source="vehicle", monotonic=lambda: wall[0])
        clock.start(-1.0)
        assert clock.now() == pytest.approx(-1.0)
        wall[0] = 100.5  # half a wall second, the fleet reports 1 s more (it runs at 2x, not 4x)
        for link in fleet.links:
            link.state.boot_time_s += 1.0
            link.state.pos_wall_s = 100.5
        assert clock.now() == pytest.approx(0.0)
        assert np.allclose(clock.ages_s(), 0.0)
        wall[0] = 100.6  # vehicle 1 reports 2 s more of its clock; vehicle 2 is not heard again
        fleet.links[0].state.boot_time_s += 2.0
        fleet.links[0].state.pos_wall_s = 100.6
        ages = clock.ages_s()
        assert ages[0] == pytest.approx(0.0) and ages[1] > 0.9  # its age grows in fleet time, not wall time
        wall[0] = 130.0  # nobody heard for 29 s of wall time: the show does not jump ahead
        t = clock.now()
        assert t < 3.0
        # ... and the ages stand still with it: a stalled fleet is not every link lost at once
        assert clock.ages_s() == pytest.approx(ages)
