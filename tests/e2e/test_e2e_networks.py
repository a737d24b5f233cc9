"""End to end, several MAVLink networks (issue 17): ``clipswarm rehearse --mode onboard --network-size 2`` flies
three drones on two networks (vehicle 3 is network 1's sysid 1, as vehicle 1 is network 0's) against a real
``clipswarm sitl`` fleet started with the same ``--network-size``: upload by MAVLink FTP, USER_2, DATA16 start
and status all addressed by link and system id; the report names vehicles 1-3 and says how they are numbered."""

from __future__ import annotations

import json

import pytest

from clipswarm.cli import main
from shows.io import write_show
from tests.gcs.showkit import line_show
from tests.ports import free_udp_base


@pytest.mark.slow
def test_onboard_rehearsal_on_networks_of_two(tmp_path, capsys) -> None:
    show = tmp_path / "line.json"
    write_show(line_show(3), show)
    report = tmp_path / "flight.json"
    code = main(["rehearse", str(show), "--mode", "onboard", "--speedup", "4", "--base-port", str(free_udp_base(3)),
                 "--network-size", "2", "--report", str(report), "--quiet"])
    rep = json.loads(report.read_text())
    err = capsys.readouterr().err
    assert code == 0 and rep["landed"] is True and rep["flown"] is True, err[-3000:]
    assert rep["networks"]["count"] == 2 and rep["networks"]["size"] == 2
    assert rep["networks"]["vehicles"] == [[1, 0, 1], [2, 0, 2], [3, 1, 1]]
    assert {v["sysid"]: v["final_role"] for v in rep["vehicles"]} == {1: "DONE", 2: "DONE", 3: "DONE"}
    assert sorted(rep["tracking"]) == ["1", "2", "3"] and all(rep["tracking"][k]["samples"] > 0 for k in "123")
    assert rep["onboard"]["upload_bytes"] > 0 and rep["onboard"]["missed_start"] == []
    assert rep["closest_pair"]["distance_m"] > 3.0
