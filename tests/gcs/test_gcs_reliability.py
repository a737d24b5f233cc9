"""The ground station under the probes of issue 12 and 13, against real SITL vehicles over UDP:
forged frames pre-flight and mid-show, commands that used to hang, refused parameters, a fleet that
dies mid-show, an exit status true to what was flown, and no orphaned fleet after kill -9."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import CommandSuperseded
from gcs.flightdata import FlightConfig
from gcs.links import Fleet
from gcs.preflight import PreflightConfig, run_preflight
from gcs.session import Outputs, fly_show
from sitl.faults import Fault
from tests.gcs.showkit import line_show
from tests.gcs.sitl_peer import SitlThread
from tests.gcs.test_gcs_sitl import FAST_LINKS, SPEEDUP, _fly, _homes
from tests.ports import ports_free
from tests.sitl.test_sitl_signing_attacks import forged_heartbeat

KEY = bytes(range(32))


def _forge_all(base: int, n: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as evil:
        for i in range(n):
            evil.sendto(forged_heartbeat(), ("127.0.0.1", base + i))


def test_forged_heartbeats_before_the_flight_do_not_lock_the_signed_gcs_out(free_ports) -> None:
    show = line_show(2)
    base = free_ports(2)
    with SitlThread(_homes(show), base, SPEEDUP, signing_key=KEY) as sim:
        _forge_all(base, 2)
        time.sleep(0.2)
        with Fleet([("127.0.0.1", base + i) for i in range(2)], KEY, FAST_LINKS) as fleet:
            pre = run_preflight(fleet, show, PreflightConfig(connect_timeout_s=5.0))
            assert pre.ok, pre.table()
        assert sim.call(lambda w: sum(ep.counters.rejected_signature for ep in w.endpoints.values())) >= 2


def test_forged_heartbeats_mid_show_change_nothing_and_the_show_is_flown(free_ports) -> None:
    show = line_show(2)
    base = free_ports(2)
    sent = {"n": 0}

    def tick(t, sim, flight):
        if 8.0 <= t and sent["n"] < 5:  # in the air, streaming setpoints
            sent["n"] += 1
            _forge_all(base, 2)

    report, final = _fly(show, base, key=KEY, on_tick=tick)
    assert sent["n"] == 5
    kinds = [e["kind"] for e in report["events"]]
    assert "vehicle_failsafe" not in kinds and "link_lost" not in kinds, report["events"]
    assert report["landed"] is True and report["flown"] is True and report["left_show"] == []


def test_two_commands_to_one_vehicle_return_and_a_resend_keeps_its_callback(free_ports) -> None:
    show = line_show(1)
    base = free_ports(1)
    with SitlThread(_homes(show), base, SPEEDUP), Fleet([("127.0.0.1", base)], config=FAST_LINKS) as fleet:
        assert run_preflight(fleet, show).ok
        t0 = time.monotonic()
        res = fleet.run_commands([(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4)),
                                  (1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,)),
                                  (1, mavlink.MAV_CMD_DO_SET_MODE, (1, 5))])  # the same command id twice
        assert time.monotonic() - t0 < 5.0
        assert [(r.command, r.ok) for r in res] == [("set mode GUIDED", True), ("arm", True),
                                                    ("set mode LOITER", True)]
        assert fleet.wait(lambda: fleet.link(1).state.mode_name == "LOITER", 3.0)
        got = []
        fleet.send_command(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4), done=got.append)
        fleet.send_command(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 9), done=got.append)  # before the first ACK
        assert fleet.wait(lambda: len(got) == 2, 3.0)
        assert isinstance(got[0].error, CommandSuperseded) and "superseded by set mode LAND" in str(got[0].error)
        assert got[1].ok and got[1].command == "set mode LAND"


@pytest.mark.parametrize("name, value", [("WPNAV_SPEED", -1000.0), ("WPNAV_ACCEL", -500.0),
                                         ("SIM_WIND_SPD", 1e9), ("SIM_GPS_NOISE", 1e9)])
def test_a_refused_set_param_fails_at_once_with_the_vehicles_reason(free_ports, name, value) -> None:
    show = line_show(1)
    base = free_ports(1)
    with SitlThread(_homes(show), base, SPEEDUP) as sim, Fleet([("127.0.0.1", base)], config=FAST_LINKS) as fleet:
        assert fleet.wait(lambda: fleet.poll(0.01) >= 0 and fleet.link(1).state.heard_wall_s > 0, 5.0)
        t0 = time.monotonic()
        assert fleet.set_param(name, value) == [1]
        assert time.monotonic() - t0 < 1.0  # refused: not asked again and again
        why = fleet.param_refusal(1, name)
        assert why.startswith("refused: it keeps ") and f"Param denied {name}: range" in why, why
        assert sim.call(lambda w: w.failed) == {}


def test_fly_set_param_refused_exits_1_with_one_line(free_ports, tmp_path, capsys) -> None:
    from clipswarm.cli import main
    from shows.io import write_show

    show = line_show(1)
    path = tmp_path / "s.json"
    write_show(show, path)
    base = free_ports(1)
    with SitlThread(_homes(show), base, SPEEDUP):
        t0 = time.monotonic()
        code = main(["fly", str(path), "--fleet", f"udpout:127.0.0.1:{base}", "--set-param", "WPNAV_SPEED=-1000",
                     "--ack-timeout-s", "0.3"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and time.monotonic() - t0 < 10.0
    assert err[-1] == ("clipswarm: vehicle sysid 1: PARAM_SET WPNAV_SPEED=-1000 refused: it keeps 1000 "
                       "(Param denied WPNAV_SPEED: range 10..2000 cm/s)"), err


def test_a_fleet_that_dies_mid_show_ends_the_flight_not_flown(free_ports, tmp_path) -> None:
    """fly --clock vehicle against a fleet that stops: the show clock stands still; the flight ends."""
    show = line_show(2)
    base = free_ports(2)
    cfg = FlightConfig(speedup=SPEEDUP, clock="vehicle", stall_timeout_s=2.0)
    sim = SitlThread(_homes(show), base, SPEEDUP).__enter__()
    state = {"killed_wall": None}

    def tick(t: float) -> None:
        if t >= 8.0 and state["killed_wall"] is None:
            state["killed_wall"] = time.monotonic()
            sim.__exit__(None, None, None)  # the whole fleet is gone

    try:
        out = fly_show(show, [("127.0.0.1", base + i) for i in range(2)], None, cfg, PreflightConfig(), FAST_LINKS,
                       Outputs(tmp_path / "r.json"), on_tick=tick)
    finally:
        sim.__exit__(None, None, None)
    r = out.report
    assert state["killed_wall"] is not None and time.monotonic() - state["killed_wall"] < 10.0
    assert r["stalled"] is True and r["flown"] is False and r["landed"] is False
    ev = [e for e in r["events"] if e["kind"] == "fleet_silent"]
    assert len(ev) == 1 and "2 vehicle(s) not landed: [1, 2]" in ev[0]["text"]


def test_every_vehicle_leaving_the_show_by_failsafe_is_not_flown(free_ports) -> None:
    """The mid-show lockout's outcome: every vehicle lands on its own failsafe; landed, but not flown."""
    show = line_show(2)
    state = {"done": False}

    def tick(t, sim, flight):
        if t >= 8.0 and not state["done"]:
            state["done"] = True
            sim.call(lambda w: w.inject(Fault("link_loss", duration_s=8.0)))  # every vehicle

    report, final = _fly(show, free_ports(2), on_tick=tick)
    assert report["landed"] is True and all(not a for a, _, _ in final.values())
    assert report["flown"] is False and report["left_show"] == [1, 2]


def _pids_with(text: str) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if text in (d / "cmdline").read_bytes().replace(b"\0", b" ").decode("utf-8", "replace"):
                    out.append(int(d.name))
            except OSError:
                continue
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_kill_9_of_rehearse_leaves_no_fleet_behind(free_ports, tmp_path) -> None:
    from shows.io import write_show

    path = tmp_path / "s.json"
    write_show(line_show(2), path)
    base = free_ports(2)
    proc = subprocess.Popen([sys.executable, "-m", "clipswarm", "rehearse", str(path), "--speedup", "2",
                             "--base-port", str(base), "--report", str(tmp_path / "r.json")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60.0
        while ports_free(base, 2) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        fleet = _pids_with(f"--base-port {base}")
        fleet = [p for p in fleet if p != proc.pid]
        assert not ports_free(base, 2) and fleet, "the rehearsal's fleet did not start"
        proc.send_signal(signal.SIGKILL)
        proc.wait(5.0)
        deadline = time.monotonic() + 15.0
        while (_alive(fleet) or not ports_free(base, 2)) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _alive(fleet) and ports_free(base, 2)
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in _alive(_pids_with(f"--base-port {base}")):
            os.kill(p, signal.SIGKILL)
        if proc.stderr is not None:
            proc.stderr.close()


def _alive(pids: list[int]) -> list[int]:
    out = []
    for p in pids:
        try:
            stat = Path(f"/proc/{p}/stat").read_text()
        except OSError:
            continue
        if stat.rsplit(")", 1)[1].split()[0] != "Z":
            out.append(p)
    return out
