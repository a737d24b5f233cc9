"""clipswarm plan end to end with the tiny real open_clip scorer: show file, storyboard, cache reuse, Rerun."""

from __future__ import annotations

from pathlib import Path

from clipswarm.cli import main
from shows.io import read_show

BUDGET = ["--population", "20", "--n-best", "5", "--iterations", "2", "--no-progress"]


def test_plan_writes_a_checked_show_and_reuses_cached_shapes(tiny_scorer_spec: str, tmp_path: Path, capsys) -> None:
    out, out2, cache = tmp_path / "show.json", tmp_path / "again.json", tmp_path / "cache"
    common = ["plan", "cat, lemon", "--drones", "12", "--scorer", tiny_scorer_spec, "--cache", str(cache), *BUDGET]
    assert main([*common, "--seed", "1", "--out", str(out)]) == 0
    show = read_show(out)
    assert show.drone_count == 12
    assert [f.word for f in show.formations] == ["cat", "lemon"]
    assert all(f.prompt == f"A {f.colour} {f.word} shape" for f in show.formations)
    assert all(f.scorer for f in show.formations)
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    first = capsys.readouterr()
    assert "OK: no violations" in first.out and "cached" not in first.err
    cached = sorted(cache.iterdir())
    assert len(cached) == 2
    stamps = [p.stat().st_mtime_ns for p in cached]
    # a second run finds both shapes in the cache and composes the same show
    assert main([*common, "--seed", "1", "--out", str(out2)]) == 0
    assert capsys.readouterr().err.count("cached") == 2
    assert [p.stat().st_mtime_ns for p in sorted(cache.iterdir())] == stamps
    assert read_show(out2).drones == show.drones
    # another seed is another search
    assert main([*common, "--seed", "2", "--out", str(out2)]) == 0
    assert len(list(cache.iterdir())) == 4


def test_plan_rerun_records_search_and_show(tiny_scorer_spec: str, tmp_path: Path) -> None:
    import rerun as rr

    rrd = tmp_path / "plan.rrd"
    assert main(["plan", "heart", "--drones", "8", "--scorer", tiny_scorer_spec, "--out", str(tmp_path / "s.json"),
                 "--cache", str(tmp_path / "c"), "--rerun", str(rrd), *BUDGET]) == 0
    paths = {c.entity_path for c in rr.chunk.RrdReader(str(rrd)).stream().to_chunks()}
    assert {"/plan/heart/iteration", "/show/drones", "/show/formations/heart"} <= paths


def test_plan_bad_input_exits_2(tiny_scorer_spec: str, tmp_path: Path, capsys) -> None:
    base = ["--scorer", tiny_scorer_spec, "--out", str(tmp_path / "s.json"), "--cache", str(tmp_path / "c"), *BUDGET]
    assert main(["plan", "cat, ,lemon", *base]) == 2
    assert "empty word" in capsys.readouterr().err
    assert main(["plan", "cat", "--transition", "teleport", "--drones", "6", *base]) == 2
    assert "argument --transition: invalid choice: 'teleport'" in capsys.readouterr().err
    assert main(["plan", "cat", "--scorer", "nosuch:thing", "--out", str(tmp_path / "s.json"), *BUDGET]) == 2
    assert not (tmp_path / "s.json").exists()
