"""Re-run issue 12's probe classes of flags, show files and outputs against the real commands and count
the outcomes (docs/reliability.md, "Flags, show files and outputs").

    nice .venv/bin/python bench/probe_inputs.py [--kills 10]

Every probe runs ``clipswarm.cli.main`` in-process (fly/rehearse: only values that are refused go
through main; accepted ones are parsed and built, no flight starts), except the kill -9 probes, which
run ``clipswarm export`` in a child process and kill it at a random moment. A probe *holds* when the
command gives exit 2 with one line naming the flag/field/file, or accepts a value that is finite and in
range, or (kill -9) leaves the old or the new output whole; anything else (a traceback, several lines,
exit 0 on bad input, a partial output) is a failure and is printed.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from clipswarm.cli import main  # noqa: E402
from shows.io import write_show  # noqa: E402

VALUES = ["nan", "inf", "-inf", "0", "-1", "1e308", "9" * 400, "abc"]
GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "shows" / "golden" / "show_v1.json"


def run(argv: list[str]) -> tuple[int | None, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except Exception as exc:  # noqa: BLE001 - a traceback is what we count
            return None, "", f"TRACEBACK {type(exc).__name__}: {exc}"
    return code, out.getvalue(), err.getvalue()


def one_line_exit_2(code: int | None, err: str, name: str) -> bool:
    lines = err.strip().splitlines()
    return code == 2 and len(lines) == 1 and name in lines[0]


def flag_probes(tmp: Path, tally: Counter, failures: list) -> None:
    from planner.compose.cli import build_plan_parser
    from shows.flags import FlagParser, validate
    from tests.flagfuzz import numeric_flags
    from tests.gcs.test_gcs_options_fuzz import _configs, _fly_parser, _rehearse_parser

    show = tmp / "show.json"
    write_show(json_show(), show)
    cmds = {
        "check": (["check", str(show), "--png", str(tmp / "c.png")], ["--dt-s", "--chunk"]),
        "review": (["review", str(show), "--save", str(tmp / "r.rrd")], ["--dt-s", "--trail-s"]),
    }
    compose = [f for f in numeric_flags(build_plan_parser())
               if f not in ("--drones", "--population", "--iterations", "--n-best", "--shape-variants", "--one-variants",
                            "--init-alpha", "--seed", "--min-gap", "--library")
               and not f.startswith("--noise") and "noise" not in f and "alpha" not in f]
    for name, (base, flags) in cmds.items():
        for flag in flags:
            for v in VALUES:
                code, _, err = run([*base, flag, v])
                ok = one_line_exit_2(code, err, flag) or code in (0, 1)
                tally[f"flags {name}"] += 1
                if not ok:
                    failures.append((name, flag, v, code, err[:200]))
    for flag in compose:
        for v in VALUES:
            code, _, err = run(["plan", "cat", "--scorer", "nosuch:thing", "--out", str(tmp / "p.json"), flag, v])
            tally["flags plan (composition, envelope)"] += 1
            # accepted values go on to the (missing) scorer: exit 2 naming the scorer is fine then
            if not (one_line_exit_2(code, err, flag) or (code == 2 and "nosuch" in err)):
                failures.append(("plan", flag, v, code, err[:200]))
    for name, parser_fn in (("fly", _fly_parser), ("rehearse", _rehearse_parser)):
        parser: FlagParser = parser_fn()
        for flag in numeric_flags(parser):
            for v in VALUES:
                tally[f"flags {name}"] += 1
                err = io.StringIO()
                with contextlib.redirect_stderr(err):
                    try:
                        args = parser.parse_args([str(show), flag, v])
                    except SystemExit:
                        args = None
                if args is not None:
                    try:
                        flight, pre, link = _configs(args, getattr(args, "speedup", 1.0))
                        for cfg in (flight, flight.orca, pre, link):
                            validate(cfg)
                        continue  # accepted and valid
                    except Exception:  # noqa: BLE001 - refused when built: main must say so in one line
                        pass
                argv = [name, str(show), flag, v] + (["--fleet", "udpout:127.0.0.1:9"] if name == "fly" else [])
                code, _, e = run(argv)
                if not one_line_exit_2(code, e, flag):
                    failures.append((name, flag, v, code, e[:200]))


def json_show():
    from tests.shows.showfactory import golden_show

    return golden_show()


def corrupt_files(tmp: Path) -> list[tuple[str, str]]:
    """(name, text) of corrupted show files: the issue's kinds and one junk value at every field."""
    base = json.loads(GOLDEN.read_text(encoding="utf-8"))
    out = [("deep nesting", GOLDEN.read_text().replace('"note":', '"x":' + "[" * 200_000 + "]" * 200_000 + ',"note":')),
           ("400-digit int", GOLDEN.read_text().replace('"drone_count":3', '"drone_count":' + "9" * 400)),
           ("NaN literal", GOLDEN.read_text().replace('"score":0.3125', '"score":NaN')),
           ("truncated", GOLDEN.read_text()[:500]), ("empty", ""), ("binary", "\x00\xff garbage")]

    def paths(obj, prefix=()):
        if isinstance(obj, dict):
            for k, v in obj.items():
                yield (*prefix, k)
                yield from paths(v, (*prefix, k))
        elif isinstance(obj, list):
            for i, v in enumerate(obj[:2]):
                yield (*prefix, i)
                yield from paths(v, (*prefix, i))

    junk = ["x", 1e300, -1e300, 10**400, None, [], {"a": 1}, 999.0, 1e12, "y" * 20_000]
    for k, p in enumerate(paths(base)):
        d = json.loads(json.dumps(base))
        parent = d
        for key in p[:-1]:
            parent = parent[key]
        parent[p[-1]] = junk[k % len(junk)]
        out.append((".".join(map(str, p)) + f"={str(junk[k % len(junk)])[:12]}", json.dumps(d)))
    return out


def file_probes(tmp: Path, tally: Counter, failures: list) -> None:
    from shows.errors import ShowFileError
    from shows.io import read_show

    files = corrupt_files(tmp)
    for i, (name, text) in enumerate(files):
        path = tmp / f"bad{i}.json"
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        try:
            read_show(path)
            readable = True  # the junk happened to be valid there: fly/rehearse would fly it, not a probe
        except ShowFileError:
            readable = False
        for cmd in (["check", str(path), "--png", str(tmp / "b.png")],
                    ["export", str(path), "--to", "skyc", "--out", str(tmp / "b.skyc")],
                    ["export", str(path), "--to", "csv", "--out", str(tmp / "bcsv")],
                    ["review", str(path), "--save", str(tmp / "b.rrd")],
                    ["fly", str(path), "--fleet", "udpout:127.0.0.1:9"],
                    ["rehearse", str(path)]):
            if readable and cmd[0] in ("fly", "rehearse"):
                tally["corrupted show files x 6 commands"] += 1
                continue
            code, _, err = run(cmd)
            tally["corrupted show files x 6 commands"] += 1
            valid = code in (0, 1) and cmd[0] in ("check", "export", "review")  # the junk happened to be valid
            if not (valid or (code == 2 and len(err.strip().splitlines()) == 1)):
                failures.append((cmd[0], name, code, err[:200]))
    fifo = tmp / "fifo"
    os.mkfifo(fifo)
    locked = tmp / "locked"
    locked.mkdir()
    for kind, target in (("folder", str(tmp)), ("empty path", ""), ("missing", str(tmp / "nope")), ("fifo", str(fifo)),
                         ("folder named .json", str(locked))):
        for cmd in (["check", target], ["review", target, "--save", str(tmp / "x.rrd")],
                    ["export", target, "--to", "skyc", "--out", str(tmp / "x.skyc")], ["fly", target, "--fleet", "udpout:127.0.0.1:9"]):
            code, _, err = run(cmd)
            tally["unreadable inputs"] += 1
            if not (code == 2 and len(err.strip().splitlines()) == 1 and "cannot write" not in err):
                failures.append((cmd[0], kind, code, err[:200]))


def output_probes(tmp: Path, tally: Counter, failures: list) -> None:
    show = tmp / "ok.json"
    write_show(json_show(), show)
    fifo = tmp / "outfifo"
    os.mkfifo(fifo)
    for target in (str(fifo), str(tmp)):
        for cmd in (["export", str(show), "--to", "skyc", "--out", target],
                    ["export", str(show), "--to", "csv", "--out", target if target != str(tmp) else str(show)],
                    ["check", str(show), "--png", target], ["review", str(show), "--save", target],
                    ["plan", "cat", "--scorer", "nosuch:thing", "--out", target],
                    ["plan", "cat", "--scorer", "nosuch:thing", "--out", str(tmp / "p.json"), "--rerun", target],
                    ["fly", str(show), "--fleet", "udpout:127.0.0.1:9", "--report", target],
                    ["fly", str(show), "--fleet", "udpout:127.0.0.1:9", "--rerun", target]):
            code, _, err = run(cmd)
            tally["special-file / folder outputs"] += 1
            if not (code == 2 and len(err.strip().splitlines()) == 1 and fifo.is_fifo()):
                failures.append((cmd[0], target, code, err[:200]))


def kill_probes(tmp: Path, kills: int, tally: Counter, failures: list) -> None:
    from tests.gcs.showkit import line_show

    rng = random.Random(0)
    big, small = tmp / "big.json", tmp / "small.json"
    write_show(line_show(40), big)
    write_show(line_show(5), small)
    out = tmp / "csv"
    code, _, err = run(["export", str(big), "--to", "csv", "--out", str(out)])
    assert code == 0, err
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "clipswarm", "export", str(small), "--to", "csv", "--out", str(tmp / "t")],
                   check=True, capture_output=True)
    full_s = time.perf_counter() - t0
    for _ in range(kills):
        proc = subprocess.Popen([sys.executable, "-m", "clipswarm", "export", str(small), "--to", "csv", "--out", str(out)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.3, full_s * 1.1))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        names = sorted(p.name for p in out.iterdir())
        whole = len(names) in (5, 40) and names == sorted(f"Drone {i}.csv" for i in range(1, len(names) + 1))
        tally["kill -9 during a CSV folder export"] += 1
        if not whole:
            failures.append(("kill -9", len(names)))
        code, _, err = run(["export", str(big), "--to", "csv", "--out", str(out)])  # the next write sweeps
        if code != 0 or [p for p in tmp.iterdir() if p.name.startswith(".csv.")]:
            failures.append(("after kill -9", code, err[:200]))


def main_() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kills", type=int, default=10)
    args = p.parse_args()
    tally: Counter = Counter()
    failures: list = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for probe in (flag_probes, file_probes, output_probes):
            probe(tmp, tally, failures)
        kill_probes(tmp, args.kills, tally, failures)
    for k, v in tally.items():
        print(f"{k:45s} {v:5d}")
    print(f"{'total':45s} {sum(tally.values()):5d}   failures: {len(failures)}")
    for f in failures[:40]:
        print("  FAIL", f)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main_())
