"""The ground station against an ArduPilot-like vehicle (our SITL, real UDP): streams asked for and
refused by name, the takeoff lead against the SITL's spool-up, the acceleration feed-forward, and the
``--origin`` flag with a southern latitude."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.cli import glue_negative, parse_origin
from gcs.flightdata import FlightConfig, Role
from gcs.links import MASK_POS_VEL, MASK_POS_VEL_ACC, Fleet, LinkConfig
from gcs.preflight import PreflightConfig, run_preflight
from gcs.session import Outputs, fly_show
from gcs.streams import Stream, StreamRequests, show_streams, stream_problems
from sitl import cli as sitl_cli
from tests.gcs.showkit import line_show
from tests.gcs.sitl_peer import SitlThread

SPEEDUP = 5.0
FAST_LINKS = LinkConfig(ack_timeout_s=0.3, retries=2)


def _homes(show):
    return [(d.home_m[1], d.home_m[0]) for d in show.drones]


@pytest.mark.parametrize("glue", [glue_negative, sitl_cli.glue_negative])
def test_origin_with_a_negative_latitude_needs_no_equals(glue) -> None:
    argv = ["show.json", "--origin", "-35.3,149.1", "--fleet", "udpin:127.0.0.1:14550+3"]
    assert glue(argv, ("--origin",)) == ["show.json", "--origin=-35.3,149.1", "--fleet", "udpin:127.0.0.1:14550+3"]
    assert glue(["--origin", "--quiet"], ("--origin",)) == ["--origin", "--quiet"]  # a flag stays a flag
    assert parse_origin(glue(argv, ("--origin",))[1].split("=", 1)[1]) == (-35.3, 149.1)


def test_streams_asked_and_a_missing_one_refused_by_name(free_ports) -> None:
    """Our SITL (as ArduPilot) sends nothing but HEARTBEAT unasked: every show stream comes once asked;
    one it cannot send (BATTERY_STATUS here) is refused with its name and the vehicle's answer."""
    show = line_show(1)
    base = free_ports(1)
    streams = show_streams(10.0) + (Stream("BATTERY_STATUS", mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, 1.0, 0.5,
                                           "cell voltages"),)
    with SitlThread(_homes(show), base, SPEEDUP), Fleet([("127.0.0.1", base)], config=FAST_LINKS) as fleet:
        fleet.wait(lambda: fleet.link(1).state.heartbeat_wall_s > -np.inf, 5.0)
        fleet.poll(0.5)
        assert "LOCAL_POSITION_NED" not in fleet.link(1).state.arrivals  # not asked: not sent
        req = StreamRequests(fleet, streams)
        req.send()
        req.wait_measurable(10.0)
        problems, warnings = stream_problems(req, fleet.link(1))
    assert len(problems) == 1, problems
    assert problems[0].startswith("BATTERY_STATUS at 0.0 Hz, needs 0.5 Hz (cell voltages; asked 1 Hz")
    assert "SET_MESSAGE_INTERVAL UNSUPPORTED" in problems[0]
    assert warnings == []


@pytest.mark.parametrize("kind", ["udpout", "udpin", "tcp"])
def test_fleet_connection_kinds_against_the_sitl(free_ports, kind: str) -> None:
    """udpout: we speak first to the vehicle's port (clipswarm sitl); udpin: the vehicle sends to ours
    from boot (ArduPilot SITL's --serial0 udpclient:127.0.0.1:PORT); tcp: we connect to the vehicle's
    TCP server (ArduPilot SITL's default tcp:5760). Each passes the whole pre-flight."""
    show = line_show(2)
    base = free_ports(2)
    with SitlThread(_homes(show), base, SPEEDUP, udp_client=kind == "udpin", tcp_server=kind == "tcp"), \
            Fleet([(kind, "127.0.0.1", base + i) for i in range(2)], config=FAST_LINKS) as fleet:
        pre = run_preflight(fleet, show)
    assert pre.ok, pre.table()
    assert [c.home_error_m < 0.3 for c in pre.vehicles] == [True, True]


def _flown(show, base, **cfg):
    holder = {}
    with SitlThread(_homes(show), base, SPEEDUP):
        out = fly_show(show, [("127.0.0.1", base + i) for i in range(show.drone_count)], None,
                       FlightConfig(speedup=SPEEDUP, clock="vehicle", **cfg), PreflightConfig(), FAST_LINKS,
                       Outputs(), on_flight=lambda f: holder.__setitem__("f", f) if f is not None else None)
    return out.report, holder["f"]


def test_takeoff_lead_meets_the_plan_and_setpoints_carry_acceleration(free_ports) -> None:
    """NAV_TAKEOFF goes out takeoff_lead_s before the plan's liftoff; the SITL spools up as ArduPilot
    does (about 2.9 s to 0.3 m), so the vehicle leaves the ground within a second of the plan.
    With the acceleration feed-forward (default) the flight is tracked at least as well as without."""
    show = line_show(2)
    report, flight = _flown(show, free_ports(2))
    rec = flight.record
    t = np.asarray(rec.t_s)
    pos, plan = np.stack(rec.pos_enu_m), np.stack(rec.plan_enu_m)
    for i in range(2):
        up = t[np.flatnonzero(pos[:, i, 2] > 0.3)[0]]
        planned = t[np.flatnonzero(plan[:, i, 2] > 0.3)[0]]
        assert abs(up - planned) < 1.0, (i, up, planned)  # without the lead: about 3 s late
    assert report["landed"] and report["flown"]
    assert all((np.stack(rec.role) == Role.SHOW).any(axis=0))
    assert report["tracking_summary"]["rms_m_mean"] < 0.3
    assert MASK_POS_VEL_ACC != MASK_POS_VEL and MASK_POS_VEL_ACC & 0b111_000_000 == 0  # acceleration used


def test_local_frame_from_the_ekf_origin_not_home(free_ports) -> None:
    """ArduPilot's LOCAL_POSITION_NED is relative to its EKF origin; home moves (every arming,
    DO_SET_HOME). A vehicle whose home was moved 6 m north still stands on its show home."""
    show = line_show(2)
    base = free_ports(2)
    cmac = (-35.363262, 149.165237)  # the SITL's fleet origin: the show's origin here
    with SitlThread(_homes(show), base, SPEEDUP), Fleet([("127.0.0.1", base + i) for i in range(2)],
                                                          config=FAST_LINKS) as fleet:
        lat = cmac[0] + math.degrees(6.0 / 6378137.0)
        res = fleet.run_commands([(2, mavlink.MAV_CMD_DO_SET_HOME, (0, 0, 0, 0, lat, cmac[1] + 4.0e-5, 584.0))])
        assert res[0].ok, res[0].error
        pre = run_preflight(fleet, show, origin_lat_lon_deg=cmac)
        st = fleet.link(2).state
    assert pre.ok, pre.table()
    assert st.home_lat_lon_deg[0] == pytest.approx(lat, abs=1e-6)  # home did move ...
    assert st.origin_lat_lon_deg != st.home_lat_lon_deg
    assert [c.home_error_m < 0.3 for c in pre.vehicles] == [True, True]  # ... the vehicle is placed by its origin
