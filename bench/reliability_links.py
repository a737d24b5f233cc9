"""Re-run issue 12's link, signing and vehicle probes against real SITL vehicles (real UDP on 127.0.0.1)
and print one line per probe class: probes sent, and what they changed. ``docs/reliability.md`` quotes it.

    .venv/bin/python bench/reliability_links.py [--flood 261120] [--fuzz 10000]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import random
import socket
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

import gcs.signing  # noqa: E402
import sitl.signing  # noqa: E402
from sitl.errors import ConfigError  # noqa: E402
from sitl.params import PARAMS, READ_ONLY  # noqa: E402
from sitl.world import VehicleSpec, World  # noqa: E402
from tests.ports import free_udp_base  # noqa: E402
from tests.sitl.conftest import Gcs, fly  # noqa: E402
from tests.sitl.test_sitl_signing_attacks import (  # noqa: E402
    BAD_KEYS,
    DAY,
    SIGNED,
    _mangle,
    forged_heartbeat,
    signed_gcs,
)

KEY = bytes(range(32))


def _world(key: bytes | None = KEY, state: str | None = None) -> tuple[World, int]:
    port = free_udp_base(1)
    return World([VehicleSpec(0, 1, port, (0.0, 0.0))], signing_key=key, signing_state_dir=state), port


def _send(port: int, frames: list[bytes], world: World, every: int = 200) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for k, f in enumerate(frames):
            s.sendto(f, ("127.0.0.1", port))
            if k % every == every - 1:
                world.step()
        world.run_for(0.1)


def lockout() -> str:
    world, port = _world()
    gcs = signed_gcs(port)
    gcs.hello()
    fly(world, gcs, 0.3)
    frames = [forged_heartbeat(ahead, sysid, comp, link) for ahead in (DAY, 365 * DAY, 0, -DAY)
              for sysid, comp, link in ((255, 190, 1), (255, 190, 0), (1, 1, 0), (255, 0, 1))]
    table = dict(world.endpoints[1].mav.signing.stream_timestamps)
    _send(port, frames, world)
    changed = world.endpoints[1].mav.signing.stream_timestamps != table
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
    fly(world, gcs, 0.5)
    ok = gcs.acks(mavlink.MAV_CMD_DO_SET_MODE) == [mavlink.MAV_RESULT_ACCEPTED]
    gcs.close()
    world.close()
    return f"forged-frame lockout: {len(frames)} forged HEARTBEATs; stream table changed: {changed}; GCS still commands: {ok}"


def flood(n: int) -> str:
    world, port = _world()
    ids = [(k % 4, 1 + k // 1024, (k // 4) % 256) for k in range(n)]  # link, sysid 1..255, compid
    tracemalloc.start()
    t0 = time.monotonic()
    base, _ = tracemalloc.get_traced_memory()
    for chunk in range(0, n, 5000):
        _send(port, [forged_heartbeat(DAY, s, c, lk) for lk, s, c in ids[chunk:chunk + 5000]], world, every=100)
    grown = (tracemalloc.get_traced_memory()[0] - base) / 1e6
    tracemalloc.stop()
    ep = world.endpoints[1]
    out = (f"stream-table flood: {n} forged stream ids in {time.monotonic() - t0:.0f} s; table {len(ep.mav.signing.stream_timestamps)} "
           f"streams (cap {sitl.signing.MAX_STREAMS}); rejected {ep.counters.rejected_signature}; memory +{grown:.2f} MB")
    world.close()
    return out


def _capture_session(port: int, world: World) -> list[bytes]:
    """What a keyed GCS sends in a short flight's start (raw frames): hello, GUIDED, arm, a parameter,
    takeoff, LEDs and 40 setpoints (51 frames, as the probe's capture)."""
    sent: list[bytes] = []
    gcs = signed_gcs(port)
    real = gcs.mav.file
    gcs.mav.file = type("Tee", (), {"write": lambda self, b: (sent.append(bytes(b)), real.write(b))})()
    gcs.hello()
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 400.0, mavlink.MAV_PARAM_TYPE_REAL32)
    gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0)
    for k in range(46):
        if k % 10 == 0:
            gcs.mav.led_control_send(1, 1, 42, 42, 3, [255, 0, 0] + [0] * 21)
        else:
            gcs.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b110111111000, 0, 0, -3, 0, 0, 0, 0, 0, 0, 0, 0)
        world.run_for(0.02)
    fly(world, gcs, 0.2)
    assert world.vehicles[1].armed and world.vehicles[1].cfg.max_speed_xy_m_s == 4.0
    gcs.close()
    return sent


def replay() -> str:
    lines = []
    for clean in (True, False):
        with tempfile.TemporaryDirectory() as state:
            first, p1 = _world(state=state)
            frames = _capture_session(p1, first)
            if clean:
                first.close()
            again, p2 = _world(state=state)
            _send(p2, frames, again)
            v = again.vehicles[1]
            kinds = sorted(again.endpoints[1].counters.by_type)
            lines.append(f"{'clean' if clean else 'killed'} restart: {len(frames)} frames replayed, taken "
                         f"{again.endpoints[1].counters.messages} {kinds}, armed {v.armed}, mode {int(v.mode)}, "
                         f"WPNAV_SPEED {v.cfg.max_speed_xy_m_s * 100:g}")
            again.close()
            first.close()
    return "replay after restart: " + "; ".join(lines)


def keys() -> str:
    refused = same = 0
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for name, text in BAD_KEYS.items():
            p = Path(tmp) / name
            p.write_text(text, encoding="utf-8")
            paths.append(p)
        (Path(tmp) / "binary").write_bytes(bytes(range(256)))
        (Path(tmp) / "big").write_text(KEY.hex() * 100)
        os.mkfifo(Path(tmp) / "fifo")
        paths += [Path(tmp) / "binary", Path(tmp) / "big", Path(tmp) / "fifo", Path(tmp), Path(tmp) / "missing"]
        for p in paths:
            said = []
            for read in (sitl.signing.read_signing_key, gcs.signing.read_signing_key):
                try:
                    read(p)
                except Exception as exc:  # noqa: BLE001 - a probe: anything but the typed error is a finding
                    said.append((type(exc).__name__, str(exc)))
            refused += sum(1 for kind, _ in said if kind == "SigningKeyError")
            same += len(said) == 2 and said[0] == said[1]
    return f"short/bad key files: {2 * len(paths)} reads ({len(paths)} files x sitl, gcs); refused {refused}; same message both sides {same}/{len(paths)}"


def params() -> str:
    world, port = _world(key=None)
    gcs = Gcs(port)
    gcs.hello()
    fly(world, gcs, 0.2)
    before = world.vehicles[1].cfg
    probes = kept = 0
    for name in [*PARAMS, *READ_ONLY]:
        spec = PARAMS.get(name)
        values = [math.nan, math.inf, -math.inf, -1e9, 1e9] + ([spec.lo - 1, spec.hi + 1] if spec else [0.0])
        for value in values:
            probes += 1
            gcs.log.clear()
            gcs.mav.param_set_send(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
            fly(world, gcs, 0.1)
            echo = [m for m in gcs.of_type("PARAM_VALUE") if m.param_id == name]
            said = any(m.text.startswith(f"Param denied {name}") for m in gcs.of_type("STATUSTEXT"))
            kept += bool(echo) and said and world.vehicles[1].cfg == before
    alive = world.failed == {}
    gcs.close()
    world.close()
    return f"bad PARAM_SET: {probes} probes ({len(PARAMS) + len(READ_ONLY)} parameters); refused with old value + STATUSTEXT {kept}; vehicle alive {alive}"


def sitl_flags() -> str:
    from sitl.cli import main

    flags = ["--speedup", "--telemetry-hz", "--spacing", "--duration", "--wind", "--wind-dir", "--gps-noise",
             "--turbulence", "--workers", "--drones", "--base-port", "--origin"]
    probes = exit2 = one_line = 0
    for flag in flags:
        for value in ("nan", "inf", "-inf", "-1", "1e9", "0"):
            if flag == "--origin":
                value = ",".join([value] * 3)
            argv = ["--drones", "1", "--duration", "0.1", "--speedup", "0", flag, value]
            if _valid(flag, value):
                continue
            probes += 1
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                try:
                    code = main(argv)
                except SystemExit as exc:  # argparse: not a number for an int flag
                    code = exc.code
            exit2 += code == 2
            one_line += len(err.getvalue().strip().splitlines()) == 1 and "Traceback" not in err.getvalue()
    return f"sitl flags at NaN/inf/-inf/-1/1e9/0: {probes} probes (valid values skipped); exit 2 {exit2}; one line {one_line}"


def _valid(flag: str, value: str) -> bool:
    try:
        x = float(value.split(",")[0])
    except ValueError:
        return False
    ok = {"--speedup": 0 <= x <= 1000, "--duration": 0 <= x <= 1e7, "--wind": 0 <= x <= 40,
          "--wind-dir": -360 <= x <= 360, "--gps-noise": 0 <= x <= 20, "--turbulence": x in (0.0,),
          "--workers": x in (0.0,), "--origin": x in (0.0, -1.0)}
    return bool(ok.get(flag, False))


def fuzz(n: int) -> str:
    world, port = _world()
    rng = random.Random(0)
    frames = []
    for _ in range(n):
        f = SIGNED[rng.randrange(len(SIGNED))]
        m = _mangle(f, [(rng.randrange(80), rng.randrange(8)) for _ in range(rng.randrange(1, 4))],
                    rng.choice(["timestamp", "link", "source", "none"]), rng.randrange(1 << 48))
        frames.append(m if m != f else m[:-1] + bytes([m[-1] ^ 1]))
    v = world.vehicles[1]
    _send(port, frames, world)
    c = world.endpoints[1].counters
    out = (f"signed-endpoint fuzz: {n} altered signed frames; taken as messages {c.messages}; streams "
           f"{len(world.endpoints[1].mav.signing.stream_timestamps)}; armed {v.armed}; mode {int(v.mode)}")
    world.close()
    return out


CLI = [sys.executable, "-m", "clipswarm"]


def _run(argv: list[str], timeout_s: float, during=None) -> tuple[int | str, float, str]:
    """(exit code or 'hang', wall seconds, last stderr line) of ``clipswarm argv``; ``during(t)`` polls."""
    import subprocess

    t0 = time.monotonic()
    proc = subprocess.Popen([*CLI, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        while proc.poll() is None and time.monotonic() - t0 < timeout_s:
            if during is not None:
                during(time.monotonic() - t0)
            time.sleep(0.1)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
            return "hang", time.monotonic() - t0, ""
        err = proc.stderr.read().strip().splitlines() if proc.stderr else []
        return proc.returncode, time.monotonic() - t0, (err[-1] if err else "")
    finally:
        if proc.stderr is not None:
            proc.stderr.close()


def cli_probes() -> list[str]:
    """The hangs and wrong exits of issue 12, through the real commands and a real ``clipswarm sitl``."""
    import subprocess

    from shows.io import write_show
    from tests.gcs.showkit import line_show

    out = []
    tmp = Path(tempfile.mkdtemp(prefix="clipswarm-probe-"))
    show = tmp / "s.json"
    write_show(line_show(2), show)
    key = tmp / "k.hex"
    key.write_text(KEY.hex() + "\n")
    base = free_udp_base(2)
    fleet = f"udpout:127.0.0.1:{base}+2"
    for argv in (["sitl", "--duration", "nan"], ["fly", str(show), "--fleet", fleet, "--rate-hz", "nan"],
                 ["rehearse", str(show), "--speedup", "nan"]):
        code, wall, last = _run(argv, 30.0)
        out.append(f"{' '.join(argv[:1] + argv[-2:])}: exit {code} in {wall:.1f} s ({last[:70]})")

    def fleet_proc(*extra: str) -> subprocess.Popen:
        p = subprocess.Popen([*CLI, "sitl", "--drones", "2", "--show", str(show), "--base-port", str(base),
                              "--speedup", "4", "--lockstep", "--quiet", *extra])
        time.sleep(4.0)
        return p

    sim = fleet_proc()
    code, wall, last = _run(["fly", str(show), "--fleet", fleet, "--set-param", "WPNAV_SPEED=-1000"], 60.0)
    out.append(f"fly --set-param WPNAV_SPEED=-1000: exit {code} in {wall:.1f} s ({last[:110]})")
    killed = {}

    def kill_fleet(t: float) -> None:
        if t > 4.5 and not killed:  # pre-flight ~1 s, then a 24 s show at 4x: mid-show
            killed["t"] = t
            sim.kill()

    code, wall, last = _run(["fly", str(show), "--fleet", fleet, "--clock", "vehicle", "--speedup", "4",
                             "--stall-timeout-s", "5"], 120.0, kill_fleet)
    sim.wait()
    out.append(f"fleet killed mid-show (fly --clock vehicle): exit {code}, {wall - killed.get('t', 0):.1f} s after "
               f"the kill ({last[:60]})")
    base = free_udp_base(2)  # the killed fleet's workers may still be closing their ports
    fleet = f"udpout:127.0.0.1:{base}+2"
    sim = fleet_proc("--signing-key", str(key), "--signing-state", str(tmp / "state"))
    forged = {"n": 0}

    def forge(t: float) -> None:
        if t > 3.0 and forged["n"] < 100:
            forged["n"] += 1
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as evil:
                for i in range(2):
                    evil.sendto(forged_heartbeat(), ("127.0.0.1", base + i))

    code, wall, last = _run(["fly", str(show), "--fleet", fleet, "--clock", "vehicle", "--speedup", "4",
                             "--signing-key", str(key), "--report", str(tmp / "r.json")], 120.0, forge)
    sim.terminate()
    sim.wait()
    import json

    r = json.loads((tmp / "r.json").read_text()) if (tmp / "r.json").exists() else {}
    out.append(f"signed fly with {2 * forged['n']} forged HEARTBEATs mid-show: exit {code}, landed {r.get('landed')}, "
               f"flown {r.get('flown')}, failsafes {sum(e['kind'] == 'vehicle_failsafe' for e in r.get('events', []))}")
    return out


def main() -> int:
    """Run every probe class and print its line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--flood", type=int, default=261_120, help="forged stream ids (the probe: 261,120)")
    p.add_argument("--fuzz", type=int, default=10_000, help="altered signed frames")
    p.add_argument("--no-cli", action="store_true", help="skip the probes through the real commands (~2 min)")
    p.add_argument("--only", default="", help="comma-separated probe functions to run (e.g. replay,keys)")
    a = p.parse_args()
    os.environ.setdefault("CLIPSWARM_STATE_DIR", tempfile.mkdtemp(prefix="clipswarm-probe-state-"))
    for fn in (lockout, lambda: flood(a.flood), replay, keys, params, sitl_flags, lambda: fuzz(a.fuzz)):
        if a.only and fn.__name__ not in a.only.split(","):
            continue
        try:
            print(fn(), flush=True)
        except ConfigError as exc:
            print(f"probe failed to run: {exc}", flush=True)
    if not a.no_cli:
        for line in cli_probes():
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
