"""The fleet runner (``clipswarm sitl``) as a user runs it: real processes, real UDP, real signals."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.geo import ne_to_latlon
from tests.sitl.conftest import Gcs, free_port

CMD = [sys.executable, "-c", "import sys; from clipswarm.cli import main; sys.exit(main())", "sitl"]


class Run:
    """A ``clipswarm sitl`` child process with its output in a file."""

    def __init__(self, tmp_path: Path, *args: str) -> None:
        self.out_path = tmp_path / f"sitl-{time.monotonic_ns()}.log"
        self.fh = open(self.out_path, "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen([*CMD, *args], stdout=self.fh, stderr=subprocess.STDOUT)

    def output(self) -> str:
        return self.out_path.read_text()

    def wait_for(self, pattern: str, timeout_s: float = 30.0) -> re.Match:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            m = re.search(pattern, self.output())
            if m:
                return m
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        raise AssertionError(f"{pattern!r} not in output:\n{self.output()}")

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout_s)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            self.fh.close()


def _collect(gcss: list[Gcs], seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for g in gcss:
            g.log.extend(g.drain())
        time.sleep(0.02)


def _ports_free(base: int, n: int) -> bool:
    for p in range(base, base + n):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", p))
            except OSError:
                return False
    return True


@pytest.fixture
def run_sitl(tmp_path):
    runs: list[Run] = []

    def start(*args: str) -> Run:
        r = Run(tmp_path, *args)
        runs.append(r)
        return r

    yield start
    for r in runs:
        if r.proc.poll() is None or not r.fh.closed:
            r.stop(signal.SIGKILL, 5)


def test_fleet_starts_runs_sped_up_and_stops_on_sigint(run_sitl):
    base, n, speedup = free_port(4), 4, 4.0
    run = run_sitl("--drones", str(n), "--base-port", str(base), "--speedup", str(speedup))
    run.wait_for(r"4 vehicles on udp 127\.0\.0\.1:\d+-\d+ \(sysid 1-4\), 2 workers")
    gcss = [Gcs(base + i) for i in range(n)]
    try:
        for i, g in enumerate(gcss):
            g.hello()
            g.ask_streams(target=i + 1)  # nothing but HEARTBEAT is sent unasked (as ArduPilot)
        _collect(gcss, 1.0)
        t0 = {i: g.last("LOCAL_POSITION_NED").time_boot_ms for i, g in enumerate(gcss)}
        wall0 = time.monotonic()
        _collect(gcss, 2.0)
        wall = time.monotonic() - wall0
        for i, g in enumerate(gcss):
            assert {m.get_srcSystem() for m in g.of_type("HEARTBEAT")} == {i + 1}  # sysid = index + 1
            sim = (g.last("LOCAL_POSITION_NED").time_boot_ms - t0[i]) / 1000.0
            assert 0.75 * speedup < sim / wall < 1.2 * speedup, (sim, wall)
        # homes on a 3 m grid: vehicle 1 is 3 m east of vehicle 0
        h0, h1 = gcss[0].last("HOME_POSITION"), gcss[1].last("HOME_POSITION")
        assert h0.latitude == h1.latitude and h1.longitude > h0.longitude
    finally:
        for g in gcss:
            g.close()
    assert run.stop(signal.SIGINT) == 0
    assert "stopped (signal 2)" in run.output()
    assert _ports_free(base, n)  # every socket closed, no orphan worker


def test_a_crashed_vehicle_or_worker_does_not_take_the_others_down(run_sitl, tmp_path):
    base = free_port(3)
    faults = tmp_path / "faults.jsonl"
    faults.write_text("# faults on demand: appended while the fleet runs\n")
    run = run_sitl("--drones", "3", "--base-port", str(base), "--speedup", "2", "--faults", str(faults),
                   "--workers", "2")
    pids = json.loads(run.wait_for(r"worker pids (\[[\d, ]+\])").group(1))
    with open(faults, "a") as fh:
        fh.write(json.dumps({"kind": "crash", "sysid": 1}) + "\n")
    run.wait_for(r"vehicle sysid 1 crashed and is out: SimulatedCrash")
    os.kill(pids[1], signal.SIGKILL)  # worker 1 runs sysid 2
    run.wait_for(r"worker 1 died .* vehicles \[2\] are out")
    g = Gcs(base + 2)  # sysid 3 lives on worker 0, next to the crashed sysid 1
    try:
        g.hello()
        _collect([g], 2.0)
        assert len(g.of_type("HEARTBEAT")) >= 2
    finally:
        g.close()
    assert run.stop(signal.SIGTERM) == 0
    assert re.search(r"2 vehicle\(s\) out: \[1, 2\]", run.output()), run.output()


def test_show_homes_lockstep_duration_and_rerun(run_sitl, tmp_path):
    show = {
        "format": "clipswarm-show", "version": 1,
        "frame": {"type": "ENU", "origin": {"lat_deg": 47.0, "lon_deg": 8.0, "alt_m": 400.0}, "heading_deg": 0.0},
        "drones": [{"id": i, "home_m": [4.0 * i, -2.0, 0.0]} for i in range(3)],
    }
    path = tmp_path / "show.json"
    path.write_text(json.dumps(show))
    rrd = tmp_path / "fleet.rrd"
    base = free_port(3)
    run = run_sitl("--drones", "3", "--base-port", str(base), "--show", str(path), "--lockstep",
                   "--speedup", "3", "--duration", "12", "--rerun", str(rrd))
    run.wait_for("lock-step")
    gcss = [Gcs(base + i) for i in range(3)]
    try:
        for i, g in enumerate(gcss):
            g.hello()
            g.ask_streams(target=i + 1)  # nothing but HEARTBEAT is sent unasked (as ArduPilot)
        _collect(gcss, 1.5)
        for i, g in enumerate(gcss):
            lat, lon = ne_to_latlon(47.0, 8.0, -2.0, 4.0 * i)
            home = g.last("HOME_POSITION")
            assert abs(home.latitude - lat * 1e7) < 2 and abs(home.longitude - lon * 1e7) < 2
            assert abs(home.altitude - 400_100) < 5  # ground 400 m + the CG height
        # lock-step: the vehicles on both workers share one simulated clock
        clocks = [g.last("LOCAL_POSITION_NED").time_boot_ms for g in gcss]
        assert max(clocks) - min(clocks) <= 250, clocks
        gcss[0].mav.param_set_send(1, 1, b"NTF_LED_OVERRIDE", 1, mavlink.MAV_PARAM_TYPE_REAL32)  # 0 by default
        _collect(gcss, 0.2)
        gcss[0].mav.led_control_send(1, 1, 0, 0, 3, [255, 0, 0] + [0] * 21)
    finally:
        for g in gcss:
            g.close()
    assert run.proc.wait(30) == 0  # stops by itself after --duration
    run.stop()
    assert re.search(r"stopped \(done\): 12\.\d s simulated", run.output()), run.output()
    import rerun as rr

    chunks = list(rr.chunk.RrdReader(str(rrd)).stream().to_chunks())
    drones = [c for c in chunks if c.entity_path == "/sitl/drones"]
    assert drones, {c.entity_path for c in chunks}
    batch = drones[-1].to_record_batch()
    colors = batch.column("Points3D:colors").to_pylist()[-1]
    assert 0xFF0000FF in colors  # drone 1's LED turned red, recorded as its colour


@pytest.mark.parametrize("args, message", [
    (["--drones", "0"], "--drones must be 1..10000"),
    (["--signing-key", "/nonexistent/key"], "signing key /nonexistent/key: cannot read it"),
    (["--fault", "meteor:sysid=1"], "unknown fault kind 'meteor'"),
    (["--speedup", "-1"], "--speedup must be a finite number in 0..1000"),
    (["--show", "/nonexistent/show.json"], "cannot read"),
])
def test_bad_input_exits_2_with_one_line(args, message):
    from sitl.cli import main

    proc = subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert main is not None


def test_signing_key_file_on_the_command_line(run_sitl, tmp_path):
    key = bytes(range(1, 33))
    kf = tmp_path / "show.key"
    kf.write_text(key.hex())
    base = free_port(1)
    run = run_sitl("--drones", "1", "--base-port", str(base), "--signing-key", str(kf), "--speedup", "2")
    run.wait_for("signing on")
    plain, signed = Gcs(base), Gcs(base, key=key)
    try:
        plain.hello()
        signed.hello()
        signed.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
        _collect([plain, signed], 1.5)
        assert plain.log == [] and signed.of_type("HEARTBEAT")
        assert signed.acks(mavlink.MAV_CMD_DO_SET_MODE) == [mavlink.MAV_RESULT_ACCEPTED]
        assert signed.last("HEARTBEAT").custom_mode == 4
    finally:
        plain.close()
        signed.close()
    assert run.stop() == 0


def test_workers_never_outlive_a_killed_runner(run_sitl):
    base = free_port(2)
    run = run_sitl("--drones", "2", "--base-port", str(base), "--lockstep", "--speedup", "2")
    pids = json.loads(run.wait_for(r"worker pids (\[[\d, ]+\])").group(1))
    run.proc.kill()  # SIGKILL: no clean shutdown possible in the runner itself
    run.proc.wait(10)
    end = time.monotonic() + 10.0
    while time.monotonic() < end and any(_alive(p) for p in pids):
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids)
    assert _ports_free(base, 2)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_lockstep_fleet_stops_promptly_on_sigterm(run_sitl):
    base = free_port(3)
    run = run_sitl("--drones", "3", "--base-port", str(base), "--lockstep", "--speedup", "1")
    run.wait_for("lock-step")
    t0 = time.monotonic()
    assert run.stop(signal.SIGTERM) == 0
    assert time.monotonic() - t0 < 4.0
    assert "stopped (signal 15)" in run.output()


def test_main_in_process_smoke(tmp_path, capsys):
    from sitl.cli import main

    base = free_port(2)
    rrd = tmp_path / "smoke.rrd"
    rc = main(["--drones", "2", "--base-port", str(base), "--speedup", "0", "--duration", "3",
               "--rerun", str(rrd), "--control-hz", "50", "--telemetry-hz", "20"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert re.search(r"stopped \(done\): 3\.\d s simulated", out), out
    assert rrd.stat().st_size > 1000
    assert _ports_free(base, 2)


def test_a_busy_port_is_a_clear_error(run_sitl):
    base = free_port(2)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", base + 1))
        proc = subprocess.run([*CMD, "--drones", "2", "--base-port", str(base)], capture_output=True, text=True,
                              timeout=60)
    assert proc.returncode == 2
    assert f"cannot listen on udp 127.0.0.1:{base + 1}" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert _ports_free(base, 2)
