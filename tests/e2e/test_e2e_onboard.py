"""End to end, onboard mode: ``clipswarm rehearse --mode onboard`` against a real ``clipswarm sitl`` fleet
(subprocess, JSBSim, MAVLink over UDP): each drone's .skyb uploaded by MAVLink FTP, origin by USER_2,
the start time in DATA16, the vehicles flying their shows themselves in DRONE_SHOW mode, the ground
station monitoring; with the faults of issue 17: packet loss during the upload, a vehicle that misses
the start, a link lost mid-show, an operator abort."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest

from clipswarm.cli import main
from gcs.flightdata import FlightConfig, Role
from gcs.links import LinkConfig
from gcs.preflight import PreflightConfig
from gcs.rehearse import RehearsalConfig, SitlProcess
from gcs.session import Outputs, fly_show
from shows.io import read_show, write_show
from tests.gcs.showkit import line_show
from tests.ports import free_udp_base


def test_onboard_rehearsal_with_loss_a_missed_start_and_a_lost_link(tmp_path, capsys) -> None:
    show = tmp_path / "line.json"
    write_show(line_show(3), show)
    faults = tmp_path / "faults.txt"
    # sysid 3's position estimate 5 m off from 15 s before the start for 30 s: beyond SHOW_TAKEOFF_ERR (3 m),
    # so its firmware refuses to start the motors and gives up 5 s late; sysid 2 loses its link for 6 s in
    # the middle of its show
    faults.write_text('{"kind": "gps_glitch", "sysid": 3, "at_s": -15, "duration_s": 30, "offset_m": [5, 0, 0]}\n'
                      "link_loss:sysid=2,at=8,duration=6\n")
    report = tmp_path / "flight.json"
    code = main(["rehearse", str(show), "--mode", "onboard", "--speedup", "4", "--base-port", str(free_udp_base(3)),
                 "--loss", "0.1", "--faults", str(faults), "--report", str(report), "--quiet",
                 # 10 % each way loses a request or its answer one time in five: the pre-flight's parameter
                 # reads get a few more tries than the default 3 (one vehicle short of one read refuses the flight)
                 "--retries", "6"])
    rep = json.loads(report.read_text())
    err = capsys.readouterr().err
    assert code == 1, err[-3000:]  # not the whole show: sysid 3 stayed down
    assert rep["mode"] == "onboard" and rep["landed"] is True, err[-3000:]
    onb = rep["onboard"]
    # the upload went through the vehicles' 10 % loss, CRC-checked by each vehicle
    assert onb["upload_bytes"] > 0 and {e["kind"] for e in rep["events"]} >= {"uploaded", "start_time"}
    assert onb["missed_start"] == [3] and onb["flew_unheard"] == [2]
    by = {(e["sysid"], e["kind"]): e["text"] for e in rep["events"]}
    assert "held on the ground" in by[(3, "missed_start")] and "after its takeoff time" in by[(3, "missed_start")]
    assert "flies its show onboard" in by[(2, "link_lost")] and (2, "link_regained") in by
    roles = {v["sysid"]: v["final_role"] for v in rep["vehicles"]}
    assert roles == {1: "DONE", 2: "DONE", 3: "OUT"}
    assert all(not v["armed"] for v in rep["vehicles"])
    # no setpoints: the vehicles flew themselves; the ones that flew finished their show
    assert rep["loop"]["setpoints_sent"] == 0
    assert rep["tracking"]["1"]["samples"] > 0 and rep["tracking"]["3"]["samples"] == 0
    assert rep["closest_pair"]["distance_m"] > 3.0
    params = [e["text"] for e in rep["events"] if e["kind"] == "param_set" and e["sysid"] == 1]
    # onboard needs FS_GCS_ENABLE 0 (the SITL's default, as ArduPilot's) and no NTF_LED_OVERRIDE
    assert not any(t.startswith(("FS_GCS_ENABLE", "NTF_LED_OVERRIDE")) for t in params), params


def test_onboard_operator_abort_lands_everyone(tmp_path) -> None:
    """An abort 6 s into the show: every vehicle switched to GUIDED, flown to its landing column by
    setpoints, landed; nothing left armed."""
    show_obj = line_show(3)
    path = tmp_path / "line.json"
    write_show(show_obj, path)
    base = free_udp_base(3)
    ctl = Path(tempfile.mkdtemp(dir=tmp_path)) / "faults.ctl"
    ctl.write_text("")
    holder: dict = {}

    def on_flight(f) -> None:
        if f is not None:
            holder["f"] = f
            f.on_tick = lambda t: f.request_abort("operator abort (test)") if t >= 6.0 else None

    with SitlProcess(path, 3, RehearsalConfig(speedup=4.0, base_port=base), ctl):
        out = fly_show(read_show(path), [("127.0.0.1", base + i) for i in range(3)], None,
                       FlightConfig(mode="onboard", speedup=4.0, clock="vehicle"), PreflightConfig(), LinkConfig(),
                       Outputs(tmp_path / "abort.json"), on_flight=on_flight)
    rep = out.report
    assert rep is not None and rep["aborted"] is True and rep["landed"] is True
    kinds = [(e["sysid"], e["kind"]) for e in rep["events"]]
    assert (0, "abort") in kinds and all((s, "landed") in kinds for s in (1, 2, 3))
    f = holder["f"]
    assert rep["loop"]["setpoints_sent"] > 0  # the abort is flown by setpoints, as in stream mode
    assert all(int(r) == Role.DONE for r in f.role) and not any(link.state.armed for link in f.fleet.links)


@pytest.mark.slow
def test_onboard_rehearsal_of_the_demo_show(tmp_path) -> None:
    """30 drones, shows/examples/demo_30.json, onboard at 4x: all land, closest pair, tracking, lights."""
    show = Path(__file__).parents[2] / "shows" / "examples" / "demo_30.json"
    report = tmp_path / "demo.json"
    code = main(["rehearse", str(show), "--mode", "onboard", "--speedup", "4", "--base-port", str(free_udp_base(30)),
                 "--report", str(report), "--quiet", "--onboard-status-hz", "10"])
    rep = json.loads(report.read_text())
    assert code == 0 and rep["landed"] and rep["flown"]
    assert rep["closest_pair"]["distance_m"] >= 2.8
    assert rep["tracking_summary"]["rms_m_mean"] <= 0.5
    assert rep["led_timing"]["mean_abs_s"] <= 0.1
