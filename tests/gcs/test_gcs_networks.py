"""Fleets larger than one MAVLink network (issue 17): vehicle k is on network k // N with system id k % N + 1,
each on its own UDP port; the ground station knows a vehicle by its link and system id together.

A 252-vehicle fleet is too slow for the default run, so the rule is tested at a lowered network size
(``LinkConfig.network_size`` / ``FleetConfig.network_size``, the same parameter the real 250 is): five real
SITL vehicles (JSBSim + MAVLink over UDP) on networks of two, so three of them share system id 1.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import ConfigError as GcsConfigError
from gcs.links import MAX_PER_NETWORK, Fleet, LinkConfig, network_of, parse_fleet
from shows.errors import SettingError
from sitl.errors import ConfigError as SitlConfigError
from sitl.fleet import FleetConfig, make_specs
from sitl.world import VehicleSpec, World
from tests.gcs.sitl_peer import SitlThread
from tests.ports import free_udp_base


def test_the_rule_and_one_network_as_before() -> None:
    assert MAX_PER_NETWORK == 250
    assert [network_of(k) for k in (0, 1, 249, 250, 251, 499, 500, 999)] == [
        (0, 1), (0, 2), (0, 250), (1, 1), (1, 2), (1, 250), (2, 1), (3, 250)]
    assert [network_of(k, 2) for k in range(5)] == [(0, 1), (0, 2), (1, 1), (1, 2), (2, 1)]
    with pytest.raises(ValueError):
        network_of(0, 251)
    with pytest.raises(SettingError):
        LinkConfig(network_size=251)
    # the SITL's side gives each vehicle the same (network, sysid) and a number unique in the fleet
    specs = make_specs(FleetConfig(drones=5, network_size=2, base_port=20000), None)
    assert [(s.index, s.sysid, s.key, s.port) for s in specs] == [
        (0, 1, 1, 20000), (1, 2, 2, 20001), (2, 1, 3, 20002), (3, 2, 4, 20003), (4, 1, 5, 20004)]
    # up to 250: sysid i + 1, as before
    one = make_specs(FleetConfig(drones=250, base_port=20000), None)
    assert [s.sysid for s in one] == list(range(1, 251)) == [s.key for s in one]
    big = make_specs(FleetConfig(drones=1000, base_port=20000), None)
    assert [(s.sysid, s.key) for s in big[249:252]] == [(250, 250), (1, 251), (2, 252)]
    assert len({(s.index // 250, s.sysid) for s in big}) == 1000
    with pytest.raises(SitlConfigError, match="network-size"):
        make_specs(FleetConfig(drones=3, network_size=0), None)
    # the ground station takes more than 250 addresses (several networks)
    assert len(parse_fleet("udpout:127.0.0.1:20000+1000")) == 1000
    with pytest.raises(GcsConfigError):
        parse_fleet("udpout:127.0.0.1:65000+1000")  # ports past 65535


def test_a_world_refuses_two_vehicles_with_one_number() -> None:
    base = free_udp_base(2)
    with pytest.raises(SitlConfigError, match="numbered 1"):
        World([VehicleSpec(0, 1, base, (0.0, 0.0)), VehicleSpec(1, 1, base + 1, (3.0, 0.0))])


def test_five_vehicles_on_networks_of_two_are_told_apart_by_link_and_sysid() -> None:
    base = free_udp_base(5)
    specs = make_specs(FleetConfig(drones=5, network_size=2, base_port=base), None)
    addresses = [("127.0.0.1", base + i) for i in range(5)]
    with SitlThread.of_specs(specs) as sitl:
        assert sorted(sitl.world.vehicles) == [1, 2, 3, 4, 5]
        assert [sitl.world.vehicles[k].sysid for k in range(1, 6)] == [1, 2, 1, 2, 1]
        with Fleet(addresses, config=LinkConfig(network_size=2, ack_timeout_s=0.3)) as fleet:
            assert [(lk.sysid, lk.network, lk.mav_sysid) for lk in fleet.links] == [
                (1, 0, 1), (2, 0, 2), (3, 1, 1), (4, 1, 2), (5, 2, 1)]
            assert fleet.networks == 3 and fleet.links[2].name == "vehicle 3 (network 1 sysid 1)"
            assert fleet.links[1].name == "sysid 2"
            assert fleet.wait(lambda: all(lk.state.heartbeat_wall_s > -1e9 for lk in fleet.links), 10.0)
            assert all(lk.state.dropped == 0 for lk in fleet.links)
            # every command is acknowledged on its own link (one COMMAND_ACK per vehicle, three with sysid 1)
            res = fleet.run_commands([(k, mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,))
                                      for k in range(1, 6)])
            assert [r.ok for r in res] == [True] * 5 and [r.sysid for r in res] == [1, 2, 3, 4, 5]
            # a parameter set on vehicle 3 (network 1, sysid 1) changes it alone: not vehicles 1 and 5,
            # which have the same system id on their networks
            before = fleet.read_param("WPNAV_SPEED")
            assert len(before) == 5 and len(set(before.values())) == 1
            assert fleet.set_param("WPNAV_SPEED", 777.0, [3]) == []
            for lk in fleet.links:
                lk.state.params.pop("WPNAV_SPEED", None)
            after = fleet.read_param("WPNAV_SPEED")
            assert after == {1: before[1], 2: before[2], 3: 777.0, 4: before[4], 5: before[5]}
        # a ground station that takes the fleet for one network (sysid = order + 1) hears vehicles 3-5 say
        # sysid 1, 2, 1: not theirs, dropped, never taken for vehicles 3, 4, 5
        with Fleet(addresses, config=LinkConfig(ack_timeout_s=0.3)) as wrong:
            wrong.wait(lambda: all(lk.state.dropped > 2 for lk in wrong.links[2:]), 5.0)
            assert [lk.state.heartbeat_wall_s > -1e9 for lk in wrong.links] == [True, True, False, False, False]
            assert all(lk.state.dropped > 2 for lk in wrong.links[2:])


def test_sitl_cli_takes_a_network_size(tmp_path) -> None:
    from sitl.cli import _config, _parser

    args = _parser().parse_args(["--drones", "600"])
    cfg = _config(args)[0]
    assert cfg.drones == 600 and cfg.network_size == 250
    args = _parser().parse_args(["--drones", "5", "--network-size", "2"])
    assert _config(args)[0].network_size == 2
    with pytest.raises(SitlConfigError, match="network-size must be 1..250"):
        _config(_parser().parse_args(["--drones", "5", "--network-size", "251"]))


def test_a_rehearsal_passes_its_network_size_to_the_fleet(tmp_path) -> None:
    from gcs.rehearse import RehearsalConfig, SitlProcess

    p = SitlProcess(tmp_path / "s.json", 3, RehearsalConfig(), tmp_path / "f", network_size=2)
    assert p.cmd[p.cmd.index("--network-size") + 1] == "2"
    assert "--network-size" not in SitlProcess(tmp_path / "s.json", 3, RehearsalConfig(), tmp_path / "f").cmd


def test_stream_rates_of_a_fleet_slower_than_real_time_are_judged_on_its_time() -> None:
    """A 1,000-vehicle SITL runs at ~0.25x real time: 10 Hz of its time arrives as 2.5 Hz of wall time. The
    pre-flight (``run_preflight(..., speedup=)``) judges rates per second of the fleet's time below 1x (it
    refused all 1,000 for "2.6 Hz, needs 5 Hz" before); at 1x and faster, per wall second as before."""
    from collections import deque

    from gcs.streams import StreamRequests, show_streams, stream_problems

    with Fleet([("127.0.0.1", free_udp_base(1))]) as fleet:
        link = fleet.links[0]
        now = 1000.0
        # 2.5 Hz of LOCAL_POSITION_NED, 0.25 Hz of SYS_STATUS and GPS_RAW_INT, over the last 40 wall seconds
        link.state.arrivals["LOCAL_POSITION_NED"] = deque((now - k * 0.4 for k in range(100)), maxlen=256)
        for name in ("SYS_STATUS", "GPS_RAW_INT"):
            link.state.arrivals[name] = deque((now - k * 4.0 for k in range(10)), maxlen=64)
        link.state.arrivals["HOME_POSITION"] = deque([now - 1.0])
        link.state.arrivals["GPS_GLOBAL_ORIGIN"] = deque([now - 1.0])
        slow = StreamRequests(fleet, show_streams(10.0), speedup=0.25)
        assert slow.measure_s() == pytest.approx(20.0)
        assert stream_problems(slow, link, now)[0] == []
        real = StreamRequests(fleet, show_streams(10.0))
        problems = stream_problems(real, link, now)[0]
        assert any(p.startswith("LOCAL_POSITION_NED at 2.") and "needs 5 Hz" in p for p in problems), problems
        assert StreamRequests(fleet, show_streams(10.0), speedup=4.0).rate_scale == 1.0
