"""Headless smoke tests of clipswarm check / export / review (main([...]) into tmp_path)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from shows.cli import check_main, export_main, review_main
from shows.io import read_show, write_show
from shows.skyc import read_skyc_json

from .showfactory import crossing_show, golden_show


@pytest.fixture
def show_file(tmp_path: Path) -> Path:
    path = tmp_path / "show.json"
    write_show(golden_show(), path)
    return path


def test_check_ok_writes_png(show_file: Path, capsys) -> None:
    assert check_main([str(show_file)]) == 0
    out = capsys.readouterr().out
    assert "closest pair: drones" in out and "OK: no violations" in out
    png = show_file.with_suffix(".check.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_check_violation_exits_1(tmp_path: Path, capsys) -> None:
    path = tmp_path / "bad.json"
    write_show(crossing_show(offset_m=1.0), path)
    assert check_main([str(path), "--png", str(tmp_path / "bad.png")]) == 1
    assert "min_distance" in capsys.readouterr().out
    assert (tmp_path / "bad.png").exists()


def test_check_bad_file_exits_2_with_one_line(tmp_path: Path, capsys) -> None:
    path = tmp_path / "v9.json"
    d = json.loads(Path(__file__).with_name("golden").joinpath("show_v1.json").read_text(encoding="utf-8"))
    d["version"] = 9
    path.write_text(json.dumps(d), encoding="utf-8")
    assert check_main([str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "version" in err and "unsupported version 9" in err


def test_export_skyc_and_csv(show_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "show.skyc"
    assert export_main([str(show_file), "--to", "skyc", "--out", str(out)]) == 0
    assert len(read_skyc_json(out.read_bytes())["swarm"]["drones"]) == read_show(show_file).drone_count
    assert export_main([str(show_file), "--to", "csv", "--out", str(tmp_path / "csv")]) == 0
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == ["Drone 1.csv", "Drone 2.csv", "Drone 3.csv"]


def test_review_saves_rrd(show_file: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "review.rrd"
    assert review_main([str(show_file), "--save", str(rrd), "--dt-s", "0.5"]) == 0
    assert rrd.stat().st_size > 1000


def test_review_records_drones_on_show_time(tmp_path: Path) -> None:
    import rerun as rr

    from shows.review import ShowRecorder

    rrd = tmp_path / "strict.rrd"
    rec = ShowRecorder.to_file(str(rrd), strict=True)  # strict: any logging error raises here
    rec.log_show(golden_show(), dt_s=1.0)
    rec.close()
    rec.stream.disconnect()
    chunks = rr.chunk.RrdReader(str(rrd)).stream().to_chunks()
    paths = {c.entity_path for c in chunks}
    assert {"/show/drones", "/show/trails", "/show/homes", "/formation/image"} <= paths
    rows = sum(c.num_rows for c in chunks if c.entity_path == "/show/drones")
    assert rows == 31  # one frame per second over 30 s, inclusive
