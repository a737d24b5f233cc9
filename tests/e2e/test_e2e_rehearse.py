"""End to end: ``clipswarm rehearse`` starts a real ``clipswarm sitl`` fleet (subprocess, JSBSim, UDP),
flies a show against it with signing and an injected link loss, stops it, and writes the report."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from clipswarm.cli import main
from shows.io import write_show
from tests.gcs.showkit import line_show
from tests.ports import free_udp_base

_free_base = free_udp_base


def test_rehearse_signed_fleet_with_link_loss(tmp_path, capsys) -> None:
    show = tmp_path / "line.json"
    write_show(line_show(3), show)
    key = tmp_path / "show.key"
    key.write_text(os.urandom(32).hex() + "\n")
    faults = tmp_path / "faults.txt"
    faults.write_text("# show-time faults\nlink_loss:sysid=2,at=8,duration=3\n")
    report = tmp_path / "out" / "flight.json"
    report.parent.mkdir()
    # FS_GCS_TIMEOUT 10: the pre-flight turns on ArduPilot's GCS failsafe (FS_GCS_ENABLE 5, 5 s), and a 3 s
    # link loss at 4x leaves 0.5 s of wall time before a late heartbeat on a loaded machine lands vehicle 2
    # by its own (correct) failsafe; this test is about the ground station flying a regained link on
    code = main(["rehearse", str(show), "--speedup", "4", "--base-port", str(_free_base(3)), "--signing-key", str(key),
                 "--faults", str(faults), "--report", str(report), "--rerun", str(tmp_path / "f.rrd"), "--loss", "0.1",
                 "--set-param", "FS_GCS_TIMEOUT=10", "--retries", "6"])
    # --retries 6: at 10 % loss each way an exchange fails 19 % of the time, so the default 4 attempts
    # leave one of the pre-flight's ~30 parameter reads unanswered in about 4 % of runs (a refused
    # pre-flight, as it should be); 7 attempts make that about 1 in 4,000
    assert code == 0
    rep = json.loads(report.read_text())
    assert rep["landed"] is True
    # the packet loss is the vehicles' own (the SITL's packet_loss fault on every vehicle), not the GCS's
    assert rep["rehearsal"]["loss"] == 0.1 and rep["rehearsal"]["loss_side"].startswith("vehicle")
    err = capsys.readouterr().err
    assert sum(f"vehicle sysid {s}: fault injected: packet_loss" in err for s in (1, 2, 3)) == 3, err[-2000:]
    # the show descends faster than the vehicles' default WPNAV_SPEED_DN, and stock ArduPilot lacks what a
    # show needs: the pre-flight set each on each vehicle
    raised = [e for e in rep["events"] if e["kind"] == "param_set"]
    needs = {"WPNAV_SPEED_DN", "NTF_LED_OVERRIDE", "FS_GCS_ENABLE", "WPNAV_ACCEL", "WPNAV_ACCEL_Z", "PSC_JERK_XY", "PSC_JERK_Z"}
    for s in (1, 2, 3):
        assert sorted(e["text"].split()[0] for e in raised if e["sysid"] == s) == sorted(needs), raised
    assert rep["rehearsal"]["faults"][0]["fault"] == "link_loss:sysid=2,duration=3"
    assert 8.0 <= rep["rehearsal"]["faults"][0]["t_s"] < 9.0
    kinds = {(e["sysid"], e["kind"]) for e in rep["events"]}
    assert (2, "link_lost") in kinds and (2, "link_regained") in kinds
    assert rep["closest_pair"]["distance_m"] > 3.0
    assert report.with_suffix(".png").stat().st_size > 10_000
    # the Rerun recording holds the planned and the flown trajectories
    out = subprocess.run([sys.executable, "-c", "import rerun as rr, sys; "
                          "print(sorted({c.entity_path for c in rr.chunk.RrdReader(sys.argv[1]).stream().to_chunks()}))",
                          str(tmp_path / "f.rrd")], capture_output=True, text=True, timeout=120)
    assert "/flight/planned" in out.stdout and "/flight/flown" in out.stdout, out.stderr


@pytest.mark.slow
def test_rehearse_without_key_cannot_fly_a_signed_fleet(tmp_path, capsys) -> None:
    """The fleet ignores unsigned traffic: a GCS without the key is not even answered, so it refuses to fly."""
    show = tmp_path / "one.json"
    write_show(line_show(1), show)
    key = tmp_path / "show.key"
    key.write_text(os.urandom(32).hex())
    # rehearse passes the key to both sides; here we start the fleet signed and fly unsigned
    base = _free_base(1)
    sitl = subprocess.Popen([sys.executable, "-m", "clipswarm", "sitl", "--drones", "1", "--base-port", str(base),
                             "--show", str(show), "--signing-key", str(key), "--quiet"])
    try:
        code = main(["fly", str(show), "--fleet", f"udpout:127.0.0.1:{base}", "--connect-timeout-s", "15",
                     "--report", str(tmp_path / "r.json"), "--quiet", "--ack-timeout-s", "0.3", "--retries", "1"])
    finally:
        sitl.terminate()
        sitl.wait(15)
    assert code == 1
    assert "no heartbeat" in capsys.readouterr().err


@pytest.mark.slow
def test_rehearse_sigterm_aborts_and_lands_everyone(tmp_path) -> None:
    """SIGTERM to a running ``clipswarm rehearse``: every vehicle flies to its column and lands; exit 1."""
    import signal
    import time

    show = tmp_path / "line.json"
    write_show(line_show(3), show)
    report = tmp_path / "abort.json"
    proc = subprocess.Popen([sys.executable, "-m", "clipswarm", "rehearse", str(show), "--speedup", "4",
                             "--base-port", str(_free_base(3)), "--report", str(report)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        for line in proc.stderr:  # type: ignore[union-attr]
            if "airborne   3/3" in line or time.monotonic() > deadline:
                break
        proc.send_signal(signal.SIGTERM)
        rest = proc.communicate(timeout=120)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, rest
    rep = json.loads(report.read_text())
    assert rep["aborted"] is True and rep["landed"] is True
    assert any(e["kind"] == "abort" and "SIGTERM" in e["text"] for e in rep["events"])
