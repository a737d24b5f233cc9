"""Fuzz and probe suite of the show commands and files (issue 12): every numeric flag of check and
review at NaN/±inf/0/negative/huge, corrupted show files (deep nesting, huge integers, wrong types,
huge times and positions, long text), unreadable inputs and special-file outputs — one line and exit 2,
or a valid result; never a traceback, never a weakened check, never a partial output."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from clipswarm.cli import main
from shows.errors import OutputPathError, SettingError, ShowFileError
from shows.flags import FlagParser, add_options, build, validate
from shows.io import (
    AtomicOutputs,
    read_show,
    show_from_dict,
    show_from_json,
    show_to_dict,
    sweep_stale_temps,
    write_atomic,
    write_show,
)
from shows.model import Show
from shows.review import ReviewConfig
from shows.safety import CheckConfig, check_show
from tests.flagfuzz import VALUES, assert_accepted_finite, assert_refused_in_one_line, numeric_flags, parse

from .showfactory import crossing_show, golden_show

GOLDEN = Path(__file__).with_name("golden").joinpath("show_v1.json")


def _golden() -> dict:
    return json.loads(GOLDEN.read_text(encoding="utf-8"))


@pytest.fixture
def show_file(tmp_path: Path) -> Path:
    path = tmp_path / "show.json"
    write_show(golden_show(), path)
    return path


# ----------------------------------------------------------------------------- flags


def _parser(cls: type) -> FlagParser:
    p = FlagParser(prog="probe")
    add_options(p, cls)
    return p


CHECK_FLAGS = numeric_flags(_parser(CheckConfig))
REVIEW_FLAGS = numeric_flags(_parser(ReviewConfig))


@settings(max_examples=120, deadline=None)
@given(cls_flag=st.sampled_from([(CheckConfig, f) for f in CHECK_FLAGS] + [(ReviewConfig, f) for f in REVIEW_FLAGS]),
       value=VALUES)
def test_every_check_and_review_flag_is_refused_in_one_line_or_valid(cls_flag, value: str) -> None:
    cls, flag = cls_flag
    parser = _parser(cls)
    args, err = parse(parser, [flag, value])
    if args is None:
        assert_refused_in_one_line(err, flag)
        return
    assert_accepted_finite(args, parser, flag)
    validate(build(cls, args))  # what was accepted is in range


@pytest.mark.parametrize("argv, flag", [
    (["--dt-s", "1000"], "--dt-s"), (["--dt-s", "nan"], "--dt-s"), (["--dt-s", "0"], "--dt-s"),
    (["--dt-s", "-1"], "--dt-s"), (["--dt-s", "inf"], "--dt-s"), (["--dt-s", "1e-7"], "--dt-s"),
    (["--chunk", "-1"], "--chunk"), (["--chunk", "0"], "--chunk"),
])
def test_check_refuses_the_issue_probes(tmp_path: Path, capsys, argv: list[str], flag: str) -> None:
    path = tmp_path / "unsafe.json"
    write_show(crossing_show(offset_m=1.0), path)
    assert main(["check", str(path), *argv]) == 2
    captured = capsys.readouterr()
    assert_refused_in_one_line(captured.err, flag)
    assert "OK" not in captured.out and not path.with_suffix(".check.png").exists()


@pytest.mark.parametrize("value", ["nan", "0", "-1", "inf", "1e9"])
def test_review_dt_refused_and_nothing_written(show_file: Path, tmp_path: Path, capsys, value: str) -> None:
    rrd = tmp_path / "r.rrd"
    assert main(["review", str(show_file), "--save", str(rrd), "--dt-s", value]) == 2
    assert_refused_in_one_line(capsys.readouterr().err, "--dt-s")
    assert not rrd.exists() and not list(tmp_path.glob(".r.rrd.*"))


def test_review_too_fine_for_the_show_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SettingError, match="^dt_s: 0.01 s is too fine"):
        ReviewConfig(dt_s=0.01).check_frames(_long_show(3_000.0))


@pytest.mark.parametrize("part", ["trajectory", "lights"])
def test_keyframes_closer_than_a_millisecond_are_a_named_error(part: str) -> None:
    """A time step too short to fly (hypothesis found 1.5e-236 s: its accelerations divided by zero)
    is refused with the field and the index named; 1 ms is still read."""
    d = _golden()
    t = d["drones"][1][part]["t_s"]
    t[1] = t[0] + 1.5e-236
    with pytest.raises(ShowFileError, match=r"at least 1 ms apart \(index 1\)") as err:
        show_from_json(json.dumps(d))
    assert err.value.field == f"drones[1].{part}.t_s"
    t[1] = t[0] + 1e-3
    show_from_json(json.dumps(d))


def _long_show(duration_s: float) -> Show:
    d = _golden()
    for dr in d["drones"]:
        dr["trajectory"]["t_s"][-1] = duration_s
        dr["lights"]["t_s"][-1] = duration_s
    d["duration_s"] = duration_s
    return show_from_dict(d)


# ----------------------------------------------------------------------------- check never hides a violation


@settings(max_examples=25, deadline=None)
@given(dt=st.floats(min_value=0.01, max_value=1.0), chunk=st.integers(min_value=1, max_value=50))
def test_any_accepted_step_finds_the_close_pass(dt: float, chunk: int) -> None:
    """Closest approach 1.0 m at t = 10 s (between samples for almost every step): always found, located
    and named (drones 0 and 1), whatever the step and chunk."""
    report = check_show(crossing_show(offset_m=1.0), CheckConfig(dt_s=dt, chunk=chunk))
    assert not report.ok and [v.kind for v in report.violations] == ["min_distance"]
    assert abs(report.closest.distance_m - 1.0) < 0.01
    assert (report.closest.drone_a, report.closest.drone_b) == (0, 1)
    assert abs(report.closest.t_s - 10.0) < 0.05


def test_two_drones_on_one_spot_are_named_as_a_pair() -> None:
    """A collision at distance 0 used to be reported as drones 0 and 0 (the k-d tree lists the twin first)."""
    d = show_to_dict(crossing_show(offset_m=1.0))
    d["drones"][1]["trajectory"] = copy.deepcopy(d["drones"][0]["trajectory"])
    d["drones"][1]["home_m"] = d["drones"][0]["home_m"]
    report = check_show(show_from_dict(d))
    v = report.violations[0]
    assert v.kind == "min_distance" and v.value == 0.0 and v.drones == (0, 1)
    assert "drones 0 and 1, 0.000 m" in report.summary_lines()[1]


def test_check_config_refuses_in_code_too() -> None:
    with pytest.raises(SettingError, match=r"^dt_s: must be >= 0.001 and <= 1 s, got nan$"):
        CheckConfig(dt_s=float("nan"))
    with pytest.raises(SettingError, match="^chunk: must be an integer"):
        CheckConfig(chunk=2.5)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- show files


def _nest(depth: int) -> str:
    return "[" * depth + "]" * depth


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["meta"].__setitem__("deep", "DEEP"), "file"),
    (lambda d: d.__setitem__("drone_count", "BIG"), "drone_count"),
    (lambda d: d["drones"][0]["trajectory"]["pos_m"][1].__setitem__(0, "BIG"), "drones[0].trajectory.pos_m[1]"),
    (lambda d: d["drones"][0]["lights"]["rgb"][1].__setitem__(0, "BIG"), "drones[0].lights.rgb[1]"),
    (lambda d: d["meta"].__setitem__("segments_s", {"takeoff": "soon"}), "meta.segments_s.takeoff"),
    (lambda d: d["meta"].__setitem__("segments_s", [1, 2]), "meta.segments_s"),
    (lambda d: d["meta"].__setitem__("segments_s", {"takeoff": [5.0, 1.0]}), "meta.segments_s.takeoff"),
    (lambda d: d["meta"].__setitem__("audience_position_m", ["a", 1, 2]), "meta.audience_position_m[0]"),
    (lambda d: d["frame"]["origin"].__setitem__("lat_deg", 999.0), "frame.origin.lat_deg"),
    (lambda d: d["frame"]["origin"].__setitem__("lon_deg", -181.0), "frame.origin.lon_deg"),
    (lambda d: d["frame"].__setitem__("heading_deg", 1e9), "frame.heading_deg"),
    (lambda d: d["drones"][0]["trajectory"]["pos_m"][2].__setitem__(1, 1e300), "drones[0].trajectory.pos_m[2]"),
    (lambda d: d["drones"][0]["trajectory"]["vel_m_s"][2].__setitem__(1, 1e300), "drones[0].trajectory.vel_m_s[2]"),
    (lambda d: d["drones"][0]["home_m"].__setitem__(0, -1e300), "drones[0].home_m[0]"),
    (lambda d: d["drones"][0]["trajectory"]["t_s"].__setitem__(-1, 1e12), "drones[0].trajectory.t_s[4]"),
    (lambda d: d.__setitem__("duration_s", 1e12), "duration_s"),
    (lambda d: d.__setitem__("title", "t" * 1_001), "title"),
    (lambda d: d["formations"][0].__setitem__("word", "w" * 201), "formations[0].word"),
    (lambda d: d["meta"].__setitem__("note", "n" * 10_001), "meta.note"),
    (lambda d: d["formations"][0].__setitem__("score", 1e300), "formations[0].score"),
    (lambda d: d["safety"].__setitem__("min_distance_m", 0.0), "safety.min_distance_m"),
    (lambda d: d["safety"].__setitem__("max_accel_m_s2", 1e300), "safety.max_accel_m_s2"),
    (lambda d: d.__setitem__("version", "BIG"), "version"),
])
def test_corruptions_of_the_issue_are_named(mutate, field: str) -> None:
    d = _golden()
    mutate(d)
    text = json.dumps(d).replace('"DEEP"', _nest(200_000)).replace('"BIG"', "9" * 400)
    with pytest.raises(ShowFileError) as err:
        show_from_json(text)
    assert err.value.field == field, str(err.value)
    assert "\n" not in str(err.value) and len(str(err.value)) < 400


def test_nan_literals_are_named_by_their_field() -> None:
    text = GOLDEN.read_text(encoding="utf-8")
    bad = text.replace('"heading_deg":15.0', '"heading_deg":-Infinity')
    assert bad != text
    with pytest.raises(ShowFileError, match=r"^frame\.heading_deg: must be finite, got -inf$"):
        show_from_json(bad)


JUNK = st.one_of(
    st.sampled_from([None, "x", -1, 0, 1e308, -1e308, 1e300, True, [], {}, [1, 2], [[1, 2, 3]], 10**400,
                     "y" * 20_000, float("nan"), float("inf"), {"a": {"b": [None]}}]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**30, max_value=10**30),
    st.text(max_size=30),
)


def _paths(obj, prefix=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


ALL_PATHS = list(_paths(_golden()))  # meta included


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(ALL_PATHS), junk=JUNK, delete=st.booleans())
def test_any_corruption_raises_a_named_error_or_round_trips(path, junk, delete) -> None:
    """Any field (meta too) deleted or replaced by junk — NaN, huge, long, nested, wrong-typed — through the
    JSON text as a file holds it: a ShowFileError naming a field, or a show that checks, exports and
    round-trips unchanged."""
    d = _golden()
    parent = d
    for key in path[:-1]:
        parent = parent[key]
    if delete:
        parent.pop(path[-1])
    else:
        parent[path[-1]] = junk
    try:
        text = json.dumps(d)  # NaN/Infinity written as literals, as a corrupted file would hold them
    except ValueError:
        return
    try:
        show = show_from_json(text)
    except ShowFileError as err:
        assert err.field and "\n" not in str(err) and len(str(err)) < 400
        return
    assert show_from_dict(json.loads(json.dumps(show_to_dict(show), allow_nan=False))) == show
    from shows.csvexport import drone_csv_text
    from shows.skyc import skyc_bytes

    check_show(show, CheckConfig(dt_s=0.5))
    skyc_bytes(show)
    drone_csv_text(show, show.drones[0])


@settings(max_examples=60, deadline=None)
@given(data=st.binary(min_size=0, max_size=300))
def test_random_bytes_in_a_file_are_a_named_error(tmp_path_factory, data: bytes) -> None:
    path = tmp_path_factory.mktemp("bytes") / "x.json"
    path.write_bytes(data)
    with pytest.raises(ShowFileError):
        read_show(path)


# ----------------------------------------------------------------------------- unreadable inputs


@pytest.mark.parametrize("cmd", [["check"], ["review", "--save", "OUT/r.rrd"], ["export", "--to", "skyc", "--out", "OUT/x.skyc"],
                                 ["export", "--to", "csv", "--out", "OUT/csv"]])
@pytest.mark.parametrize("kind", ["folder", "empty", "missing", "fifo", "unreadable", "binary"])
def test_bad_show_inputs_are_one_line_exit_2(tmp_path: Path, capsys, cmd: list[str], kind: str) -> None:
    target = {"folder": str(tmp_path), "empty": "", "missing": str(tmp_path / "nope.json"),
              "fifo": str(tmp_path / "fifo"), "unreadable": str(tmp_path / "locked.json"),
              "binary": str(tmp_path / "bin.json")}[kind]
    if kind == "fifo":
        os.mkfifo(target)
    if kind == "unreadable":
        write_show(golden_show(), target)
        os.chmod(target, 0)
        if os.access(target, os.R_OK):  # root reads anything: make it unreadable another way
            os.chmod(target, 0o600)
            Path(target).unlink()
            os.mkdir(target)
    if kind == "binary":
        Path(target).write_bytes(b"\xff\xfe\x00garbage")
    argv = [c.replace("OUT", str(tmp_path / "out")) for c in cmd]
    assert main([argv[0], target, *argv[1:]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"clipswarm {argv[0]}:"), err
    assert "cannot write" not in err[0]  # a read error is never blamed on the output
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- outputs


def test_outputs_never_replace_special_files(show_file: Path, tmp_path: Path, capsys) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for argv in (["export", str(show_file), "--to", "skyc", "--out", str(fifo)],
                 ["export", str(show_file), "--to", "csv", "--out", str(fifo)],
                 ["check", str(show_file), "--png", str(fifo)],
                 ["review", str(show_file), "--save", str(fifo)],
                 ["check", str(show_file), "--png", str(tmp_path)]):
        assert main(argv) == 2, argv
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
        assert fifo.is_fifo()
    with pytest.raises(OutputPathError, match="not a regular file"):
        write_atomic(fifo, b"x")
    assert fifo.is_fifo() and not list(tmp_path.glob(".fifo.*"))


def test_csv_folder_is_replaced_whole(tmp_path: Path, capsys) -> None:
    from tests.gcs.showkit import line_show

    big, small, out = tmp_path / "big.json", tmp_path / "small.json", tmp_path / "csv"
    write_show(line_show(6), big)
    write_show(line_show(2), small)
    assert main(["export", str(big), "--to", "csv", "--out", str(out)]) == 0
    assert len(list(out.iterdir())) == 6
    assert main(["export", str(small), "--to", "csv", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["Drone 1.csv", "Drone 2.csv"]  # no drones 3-6 of the old show
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_csv_export_killed_midway_leaves_the_old_folder(tmp_path: Path, monkeypatch) -> None:
    from shows import csvexport
    from tests.gcs.showkit import line_show

    src, out = tmp_path / "s.json", tmp_path / "csv"
    write_show(line_show(5), src)
    assert main(["export", str(src), "--to", "csv", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    calls = []

    def dies_at_drone_3(show, drone, dt_s=csvexport.CSV_DT_S):
        calls.append(drone.id)
        if drone.id == 2:
            raise KeyboardInterrupt  # as a Ctrl-C (or the process dying) at drone 3 would
        return "t\n0\n"

    monkeypatch.setattr(csvexport, "drone_csv_text", dies_at_drone_3)
    with pytest.raises(KeyboardInterrupt):
        main(["export", str(src), "--to", "csv", "--out", str(out)])
    assert calls == [0, 1, 2]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_csv_export_refuses_a_folder_with_other_files(show_file: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["export", str(show_file), "--to", "csv", "--out", str(out)]) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_stale_temps_of_a_killed_writer_are_swept(tmp_path: Path) -> None:
    target = tmp_path / "show.json"
    dead = tmp_path / ".show.json.999999999-0badf00d.tmp"  # no such pid
    dead.write_bytes(b"half")
    live = tmp_path / f".show.json.{os.getpid()}-0badf00d.tmp"  # a writer still running: kept
    live.write_bytes(b"busy")
    other = tmp_path / ".other.json.999999999-0badf00d.tmp"  # another file's: not ours to judge now
    other.write_bytes(b"x")
    write_show(golden_show(), target)
    assert not dead.exists() and live.exists() and other.exists()
    assert read_show(target) == golden_show()
    assert sweep_stale_temps(tmp_path / "other.json") == 1 and not other.exists()


def test_atomic_outputs_change_together_or_not_at_all(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "a.png"
    a.write_bytes(b"old a")
    b.write_bytes(b"old b")
    with pytest.raises(RuntimeError):
        with AtomicOutputs() as out:
            out.write(a, b"new a")
            raise RuntimeError("the PNG failed")
    assert (a.read_bytes(), b.read_bytes()) == (b"old a", b"old b")
    with AtomicOutputs() as out:
        out.write(a, b"new a")
        out.write(b, b"new b")
        assert a.read_bytes() == b"old a"  # nothing changes before the end
    assert (a.read_bytes(), b.read_bytes()) == (b"new a", b"new b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.png"]


def test_check_png_unwritable_folder_is_one_line(show_file: Path, tmp_path: Path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["check", str(show_file), "--png", str(blocker / "sub" / "p.png")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_reader_bounds_keep_arrays_finite() -> None:
    show = read_show(GOLDEN)
    assert all(np.isfinite(d.trajectory.pos_m).all() for d in show.drones)
