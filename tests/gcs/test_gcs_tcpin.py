"""The ground station listening on TCP (``--fleet tcpin:``) with our SITL connecting out to it, as ArduPilot
SITL's ``--serial0 tcpclient:127.0.0.1:PORT`` does: real sockets on 127.0.0.1, real JSBSim vehicles.

ArduPilot 4.5.7 connects once at boot (it exits when nobody listens) and never again after the GCS closed
(libraries/AP_HAL_SITL/UARTDriver.cpp, seen on the binary); ours tries again every second, so these tests
start the vehicles before the ground station listens and restart the ground station."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from gcs.flightdata import FlightConfig
from gcs.links import Fleet, LinkConfig
from gcs.preflight import PreflightConfig
from gcs.session import Outputs, fly_show
from sitl.endpoint import TCP_RETRY_S
from tests.gcs.showkit import line_show
from tests.gcs.sitl_peer import SitlThread

SPEEDUP = 5.0
FAST_LINKS = LinkConfig(ack_timeout_s=0.3, retries=2)
CMD = [sys.executable, "-c", "import sys; from clipswarm.cli import main; sys.exit(main())", "sitl"]


@pytest.fixture
def free_ports():
    """free_ports(n): a base of n consecutive ports free for UDP and TCP on 127.0.0.1, picked by the OS
    (not the shared fixture's 21000+ counter, which another test session running at the same time
    walks too: a TCP client would connect to that session's listener)."""
    from tests.ports import free_udp_base

    return lambda n: free_udp_base(n, also_tcp=True)


def _homes(show):
    return [(d.home_m[1], d.home_m[0]) for d in show.drones]


def _heard(fleet: Fleet, sysids: list[int], timeout_s: float) -> bool:
    return fleet.wait(lambda: all(fleet.link(s).state.heartbeat_wall_s > -np.inf for s in sysids), timeout_s)


def test_fly_a_show_over_tcpin_with_the_vehicles_connecting_out(free_ports) -> None:
    """The vehicles boot first and find nobody listening (refused, tried again); the ground station then
    listens (tcpin:), they connect, and it flies the whole show over those connections: all land."""
    show = line_show(2)
    base = free_ports(2)
    holder: dict = {}
    with SitlThread(_homes(show), base, SPEEDUP, tcp_client=True) as sitl:
        time.sleep(1.5 * TCP_RETRY_S)  # at least one refused attempt each
        assert sitl.call(lambda w: [ep.connects for ep in w.endpoints.values()]) == [0, 0]
        out = fly_show(show, [("tcpin", "127.0.0.1", base + i) for i in range(2)], None,
                       FlightConfig(speedup=SPEEDUP, clock="vehicle"), PreflightConfig(), FAST_LINKS, Outputs(),
                       on_flight=lambda f: holder.__setitem__("f", f) if f is not None else None)
        connects = sitl.call(lambda w: [ep.connects for ep in w.endpoints.values()])
    report = out.report
    assert report["landed"] and report["flown"], report.get("events")
    assert report["tracking_summary"]["rms_m_mean"] < 0.3
    assert connects == [1, 1]  # one connection each, held the whole flight
    assert "f" in holder and len(holder["f"].record.t_s) > 50


def test_vehicles_connect_again_after_the_ground_station_went_away(free_ports) -> None:
    """A ground station that closes and listens again (a restarted `clipswarm fly`) hears the vehicles
    again within a couple of retries; while nobody listens the vehicle has no peer and sends nothing."""
    show = line_show(2)
    base = free_ports(2)
    addrs = [("tcpin", "127.0.0.1", base + i) for i in range(2)]
    with SitlThread(_homes(show), base, SPEEDUP, tcp_client=True) as sitl:
        with Fleet(addrs, config=FAST_LINKS) as first:
            assert _heard(first, [1, 2], 5.0)
        first_gone = time.monotonic()
        # the vehicles see the close (EOF) and drop their peer
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and any(sitl.call(lambda w: [ep.conn is not None
                                                                        for ep in w.endpoints.values()])):
            time.sleep(0.05)
        assert sitl.call(lambda w: [(ep.conn, ep.peers) for ep in w.endpoints.values()]) == [(None, []), (None, [])]
        with Fleet(addrs, config=FAST_LINKS) as second:
            assert _heard(second, [1, 2], 3.0 * TCP_RETRY_S + 2.0)
        assert time.monotonic() - first_gone < 3.0 * TCP_RETRY_S + 3.0
        assert sitl.call(lambda w: [ep.connects for ep in w.endpoints.values()]) == [2, 2]


def test_cli_tcp_client_flag(free_ports, tmp_path) -> None:
    """``clipswarm sitl --tcp-client``: each vehicle of the fleet process connects to its port, where the
    ground station listens; --udp-client with it is refused in one line."""
    base = free_ports(2)
    log = tmp_path / "sitl.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen([*CMD, "--drones", "2", "--base-port", str(base), "--tcp-client", "--speedup", "1",
                                 "--duration", "60", "--workers", "1"], stdout=fh, stderr=subprocess.STDOUT)
        try:
            with Fleet([("tcpin", "127.0.0.1", base + i) for i in range(2)], config=FAST_LINKS) as fleet:
                assert _heard(fleet, [1, 2], 30.0), log.read_text()
        finally:
            proc.terminate()
            proc.wait(15)
    assert "vehicles on tcp 127.0.0.1" in log.read_text() and "connecting to those ports" in log.read_text()
    bad = subprocess.run([*CMD, "--udp-client", "--tcp-client"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and "--udp-client and --tcp-client" in lines[0], bad.stderr


@pytest.mark.parametrize("kinds", [(True, True, False), (False, True, True)])
def test_an_endpoint_is_one_kind(kinds) -> None:
    from sitl.world import VehicleSpec, World

    with pytest.raises(ValueError, match="one of"):
        World([VehicleSpec(0, 1, 21999, (0.0, 0.0), kinds[0], kinds[1], kinds[2])])


def test_ardupilot_fleet_command_keeps_to_loopback(tmp_path) -> None:
    """``rehearse --autopilot``'s ArduPilot command line: serial0 out to 127.0.0.1, SERIAL1/2 off (by
    default ArduPilot SITL serves TCP on 0.0.0.0:5762/5763 + 10 i there; ``tcp:`` takes no address)."""
    from gcs.ardupilot import ArduPilotFleet, show_homes

    show = line_show(2)
    fleet = ArduPilotFleet(tmp_path / "arducopter", show, 14700)
    cmd = fleet.command(1, show_homes(show)[1])
    pairs = dict(zip(cmd[::1], cmd[1::1], strict=False))
    assert pairs["--serial0"] == "udpclient:127.0.0.1:14701"
    assert pairs["--serial1"] == "none:1" and pairs["--serial2"] == "none:2"
    assert not any(a.startswith(("tcp:", "--serial3")) for a in cmd)


def test_streams_forgotten_at_boot_are_asked_again(free_ports) -> None:
    """ArduPilot 4.5.7 acknowledges SET_MESSAGE_INTERVAL at its boot and then forgets it (seen on the
    binary: a tcpclient: vehicle asked in its first second sent no LOCAL_POSITION_NED for 55 s; asked
    again, at once). Here the vehicles' intervals are put back to their boot defaults right after they
    acknowledged every request, as ArduPilot's boot does: the requests go out again and the streams come."""
    from gcs.streams import REASK_S, StreamRequests, show_streams

    show = line_show(2)
    base = free_ports(2)
    addrs = [("tcpin", "127.0.0.1", base + i) for i in range(2)]
    with SitlThread(_homes(show), base, SPEEDUP, tcp_client=True) as sitl, Fleet(addrs, config=FAST_LINKS) as fleet:
        req = StreamRequests(fleet, show_streams(10.0))
        req.send()
        assert fleet.wait(lambda: (req.ask_reachable(), all(req._round_done.get(s) for s in (1, 2)))[1], 5.0)

        def forget(w) -> None:
            for ep in w.endpoints.values():
                ep.intervals = dict(ep.default_intervals)

        sitl.call(forget)
        fleet.poll(0.3)
        for lk in fleet.links:
            lk.state.arrivals.clear()
        assert fleet.wait(lambda: (req.ask_reachable(),
                                   all(lk.state.arrivals.get("LOCAL_POSITION_NED") for lk in fleet.links))[1],
                          REASK_S + 5.0)
        assert req.reasked == {1: 1, 2: 1}
