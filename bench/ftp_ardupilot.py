"""MAVLink FTP against stock ArduPilot Copter SITL and against our SITL, side by side.

The same ground-station client (``gcs.ftp``) uploads a file (default 50 kB, random bytes) to each, checks
the vehicle's CalcFileCRC32 against ArduPilot's CRC of what was sent, and reads it back; once with one
request in flight (as Skybrush's server and MAVProxy's get do) and once with the default window. Both
vehicles run in real time as separate processes and send to the ground station
(``--serial0 udpclient:`` / ``clipswarm sitl --udp-client``; the GCS listens, ``udpin:``). Then the same
raw requests (errors, listings, a rename, a burst read) go to both and their replies are printed side
by side: where our SITL answers otherwise, it shows. ArduPilot SITL maps ``/x`` to ``./x`` in its
working folder (AP_Filesystem_posix's map_filename): ``/collmot`` is made there first. Run:

    nice -n 10 .venv/bin/python bench/ftp_ardupilot.py --arducopter /path/to/build/sitl/bin/arducopter

Needs an ArduPilot Copter SITL build (it is not part of the repository or of CI).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs.ardupilot import defaults_file, parse_autopilot  # noqa: E402
from gcs.ftp import DATA_BYTES, FtpClient, FtpConfig, Nak, Op, _Request, upload_fleet  # noqa: E402
from gcs.links import Fleet, LinkConfig  # noqa: E402

HOME = "-35.363262,149.165237,584,0"


def start_ardupilot(binary: Path, port: int, wd: Path) -> subprocess.Popen:
    """One stock ArduPilot SITL (instance 7, so its RC port is not another bench's) sending to ``port``."""
    cmd = [str(binary), "--model", "quad", "--speedup", "1", "-I", "7", "--sysid", "1", "-w", "--home", HOME,
           "--serial0", f"udpclient:127.0.0.1:{port}"]
    d = defaults_file(binary)
    if d is not None:
        cmd += ["--defaults", str(d)]
    log = open(wd / "out.log", "wb")  # noqa: SIM115 - closed with the process
    try:
        return subprocess.Popen(cmd, cwd=wd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
    finally:
        log.close()


def start_ours(port: int, drones: int = 1, loss: float = 0.0) -> subprocess.Popen:
    """``clipswarm sitl``, real time, vehicle i sending to ``port + i`` (``loss``: each datagram dropped
    with this probability, both ways)."""
    cmd = [sys.executable, "-m", "clipswarm", "sitl", "--drones", str(drones), "--base-port", str(port),
           "--udp-client", "--speedup", "1", "--workers", "1", "--quiet"]
    if loss > 0:
        cmd += ["--fault", f"packet_loss:rate={loss:g},duration=1000000"]
    env = dict(os.environ, CLIPSWARM_PARENT_PID=str(os.getpid()))
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            env=env, start_new_session=True)


def stop(proc: subprocess.Popen) -> None:
    """SIGTERM to its process group, then SIGKILL."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(10.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5.0)
        except ProcessLookupError:
            pass


def probe(client: FtpClient, op: int, data: bytes = b"", offset: int = 0, size: int | None = None) -> str:
    """One raw request; its reply in words (a burst: the number of packets and how it ended)."""
    ch = client.channels[1]
    got: list[Any] = []
    original = ch.on_message

    def keep(msg: Any) -> None:  # a burst's later packets match no request: count them here
        got.append((time.monotonic(), msg))
        original(msg)

    ch.on_message = keep  # type: ignore[method-assign]

    def one():
        done = yield [_Request(op, data, offset, size)]
        if op == Op.BURST_READ_FILE:
            yield 3.0
        return done.reply

    try:
        r = client.run({1: one()})[1]
    finally:
        ch.on_message = original  # type: ignore[method-assign]
    if r is None:
        return "no reply"
    if op == Op.BURST_READ_FILE:
        from gcs.ftp import Reply

        replies = [Reply.decode(bytes(m.payload)) for _, m in got]
        acks = [x for x in replies if x.nak is None]
        last = replies[-1]
        tail = f"NAK {Nak(last.nak).name} at offset {last.offset}" if last.nak is not None else "ACK"
        span_s = got[-1][0] - got[0][0]
        return f"{len(acks)} ACKs ({sum(len(x.data) for x in acks)} B) in {span_s:.2f} s, then {tail}"
    if r.nak is None:
        return f"ACK size {r.size} offset {r.offset} {r.data[:48]!r}"
    name = Nak(r.nak).name if r.nak in Nak._value2member_map_ else str(r.nak)
    return f"NAK {name}" + (f" errno {r.data[1]}" if r.nak == Nak.FAIL_ERRNO and len(r.data) > 1 else "")


def repeat_probe(client: FtpClient) -> str:
    """A WriteFile sent twice with the same seq (its ACK "lost"), the second time with other bytes: what
    came back and what the file holds (ArduPilot answers the repeat from its last reply, undone)."""
    ch = client.channels[1]
    client.mkdir(1, "/collmot", exist_ok=True)

    def gen():
        yield [_Request(Op.CREATE_FILE, b"/collmot/rep")]
        first = yield [_Request(Op.WRITE_FILE, b"first", 0)]
        ch.seq = (ch.seq - 1) & 0xFFFF  # the next request reuses the last seq
        again = yield [_Request(Op.WRITE_FILE, b"XXXXXXXX", 0)]
        yield [_Request(Op.TERMINATE_SESSION)]
        return first.reply, again.reply

    first, again = client.run({1: gen()})[1]
    held = client.read(1, "/collmot/rep")
    client.remove(1, "/collmot/rep")
    return f"replies equal: {first == again}, file holds {held!r}"


PROBES: list[tuple[str, int, bytes, int, int | None]] = [
    ("ListDirectory /", Op.LIST_DIRECTORY, b"/", 0, None),
    ("ListDirectory /collmot", Op.LIST_DIRECTORY, b"/collmot", 0, None),
    ("ListDirectory /collmot/bench.bin (a file)", Op.LIST_DIRECTORY, b"/collmot/bench.bin", 0, None),
    ("ListDirectory /nodir", Op.LIST_DIRECTORY, b"/nodir", 0, None),
    ("OpenFileRO /nope", Op.OPEN_FILE_RO, b"/nope", 0, None),
    ("OpenFileRO /collmot (a directory)", Op.OPEN_FILE_RO, b"/collmot", 0, None),
    ("OpenFileRO with size != strlen", Op.OPEN_FILE_RO, b"/collmot/bench.bin", 0, 5),
    ("CreateFile /nodir/x", Op.CREATE_FILE, b"/nodir/x", 0, None),
    ("CreateDirectory /collmot (exists)", Op.CREATE_DIRECTORY, b"/collmot", 0, None),
    ("CreateDirectory /a/b (no parent)", Op.CREATE_DIRECTORY, b"/a/b", 0, None),
    ("RemoveFile /collmot (not empty)", Op.REMOVE_FILE, b"/collmot", 0, None),
    ("RemoveFile /nope", Op.REMOVE_FILE, b"/nope", 0, None),
    ("CalcFileCRC32 /nope", Op.CALC_FILE_CRC32, b"/nope", 0, None),
    ("CalcFileCRC32 /collmot (a directory)", Op.CALC_FILE_CRC32, b"/collmot", 0, None),
    ("ReadFile, no file open", Op.READ_FILE, b"", 0, 10),
    ("TruncateFile", Op.TRUNCATE_FILE, b"/collmot/bench.bin", 0, None),
    ("opcode 99 (unknown)", 99, b"", 0, 0),
    ("Rename bench.bin -> b2.bin", Op.RENAME, b"/collmot/bench.bin\0/collmot/b2.bin", 0, None),
    ("Rename /nope -> /x", Op.RENAME, b"/nope\0/x", 0, None),
    ("OpenFileRO /collmot/b2.bin", Op.OPEN_FILE_RO, b"/collmot/b2.bin", 0, None),
    ("BurstReadFile offset 0 (open)", Op.BURST_READ_FILE, b"", 0, 0),
    ("ReadFile beyond the end", Op.READ_FILE, b"", 10_000_000, DATA_BYTES),
    ("CreateFile while a file is open", Op.CREATE_FILE, b"/collmot/c", 0, None),
    ("TerminateSession", Op.TERMINATE_SESSION, b"", 0, None),
    ("RemoveFile /collmot/b2.bin", Op.REMOVE_FILE, b"/collmot/b2.bin", 0, None),
]


def measure(port: int, data: bytes, windows: list[int], label: str, boot_timeout_s: float) -> dict:
    """Upload, check and read back with each window, then the probes; figures and replies."""
    out: dict[str, Any] = {"uploads": {}, "probes": {}}
    with Fleet([("udpin", "127.0.0.1", port)], None, LinkConfig(ack_timeout_s=0.5)) as fleet:
        t0 = time.monotonic()
        if not fleet.wait(lambda: fleet.link(1).state.heartbeat_wall_s > 0, boot_timeout_s):
            raise SystemExit(f"{label}: no heartbeat within {boot_timeout_s:g} s")
        out["heartbeat_after_s"] = round(time.monotonic() - t0, 1)
        fleet.wait(lambda: False, 3.0)  # let it settle (ArduPilot keeps booting its sensors)
        for window in windows:
            client = FtpClient(fleet, FtpConfig(window=window))
            client.mkdir(1, "/collmot", exist_ok=True)
            t = time.monotonic()
            res = client.upload(1, "/collmot/bench.bin", data)
            up_s = time.monotonic() - t
            rt0 = client.channels[1].round_trips
            t = time.monotonic()
            back = client.read(1, "/collmot/bench.bin")
            read_s = time.monotonic() - t
            out["uploads"][window] = {
                "upload_s": round(up_s, 3), "upload_kB_s": round(len(data) / 1000 / up_s, 1),
                "round_trips": res.round_trips, "retries": res.retries, "resumes": res.resumes,
                "crc_ok": res.ok, "crc32": f"{res.crc32:08X}",
                "read_s": round(read_s, 3), "read_kB_s": round(len(data) / 1000 / read_s, 1),
                "read_round_trips": client.channels[1].round_trips - rt0, "read_back_equal": back == data,
            }
            client.close()
            print(f"{label} window {window}: {out['uploads'][window]}", file=sys.stderr, flush=True)
        client = FtpClient(fleet, FtpConfig(retries=3))
        out["probes"]["WriteFile repeated with the same seq"] = repeat_probe(client)
        for name, op, payload, offset, size in PROBES:
            out["probes"][name] = probe(client, op, payload, offset, size)
        client.close()
    return out


def fleet_upload(port: int, drones: int, loss: float, data: bytes) -> dict:
    """One upload to ``drones`` of our SITL vehicles at once: wall time, the slowest vehicle, retries."""
    proc = start_ours(port, drones, loss)
    try:
        with Fleet([("udpin", "127.0.0.1", port + i) for i in range(drones)], None,
                   LinkConfig(ack_timeout_s=0.5)) as fleet:
            if not fleet.wait(lambda: all(lk.state.heartbeat_wall_s > 0 for lk in fleet.links), 60.0):
                raise SystemExit(f"our SITL ({drones} vehicles): not every heartbeat within 60 s")
            fleet.wait(lambda: False, 2.0)
            t = time.monotonic()
            res = upload_fleet(fleet, "/collmot/show.skyb", data)
            wall_s = time.monotonic() - t
    finally:
        stop(proc)
    return {"drones": drones, "loss": loss, "wall_s": round(wall_s, 2), "all_ok": all(r.ok for r in res.values()),
            "slowest_s": round(max(r.elapsed_s for r in res.values()), 2),
            "retries_per_vehicle": round(sum(r.retries for r in res.values()) / drones, 1),
            "resumes": sum(r.resumes for r in res.values())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arducopter", required=True, help="path of an ArduPilot Copter SITL binary")
    ap.add_argument("--size", type=int, default=50_000, help="bytes uploaded (random, seed 1)")
    ap.add_argument("--port", type=int, default=25890, help="UDP port the ground station listens on")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    ap.add_argument("--fleet", type=int, nargs="*", default=[1, 10],
                    help="then upload to this many of our SITL vehicles at once, without and with 10 %% loss")
    args = ap.parse_args(argv)
    binary = parse_autopilot(f"arducopter:{args.arducopter}")
    data = random.Random(1).randbytes(args.size)
    windows = [1, FtpConfig().window]
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="ftp-ap-") as tmp:
        proc = start_ardupilot(binary, args.port, Path(tmp))
        try:
            results["ArduPilot 4.5.7 SITL"] = measure(args.port, data, windows, "ArduPilot", 120.0)
        finally:
            stop(proc)
    proc = start_ours(args.port + 1)
    try:
        results["our SITL"] = measure(args.port + 1, data, windows, "ours", 60.0)
    finally:
        stop(proc)
    names = list(results)
    print(f"upload of {args.size} B, then read back; kB = 1000 B; real time on both")
    print(f"{'':44s}" + "".join(f"{n:>26s}" for n in names))
    for w in windows:
        for key in ("upload_kB_s", "round_trips", "retries", "crc_ok", "read_kB_s", "read_round_trips",
                    "read_back_equal"):
            print(f"{f'window {w}: {key}':44s}" + "".join(f"{results[n]['uploads'][w][key]!s:>26s}" for n in names))
    print("\nthe same raw request to both:")
    for name in ["WriteFile repeated with the same seq"] + [p[0] for p in PROBES]:
        a, b = (results[n]["probes"][name] for n in names)
        mark = "  " if a == b else "!="
        print(f"{mark} {name}\n     {names[0]}: {a}\n     {names[1]}: {b}")
    fleets = [fleet_upload(args.port + 10, n, loss, data) for n in args.fleet for loss in (0.0, 0.1)]
    results["fleet uploads (our SITL)"] = {"rows": fleets}
    print("\none upload to many of our SITL vehicles at once (window 4):")
    for row in fleets:
        print("  " + ", ".join(f"{k} {v}" for k, v in row.items()))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=str), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
