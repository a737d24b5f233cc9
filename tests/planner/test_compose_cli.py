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


def test_an_unreadable_cache_entry_is_searched_again(tiny_scorer_spec: str, tmp_path: Path, capsys) -> None:
    cache = tmp_path / "cache"
    common = ["plan", "cat", "--drones", "8", "--scorer", tiny_scorer_spec, "--cache", str(cache), *BUDGET]
    assert main([*common, "--out", str(tmp_path / "a.json")]) == 0
    (entry,) = cache.iterdir()
    good = entry.read_bytes()
    capsys.readouterr()
    for junk in (b'{"garbage": 1', b"", b'{"word": "cat"}'):  # truncated, empty, a field missing
        entry.write_bytes(junk)
        assert main([*common, "--out", str(tmp_path / "b.json")]) == 0
        err = capsys.readouterr().err
        assert f"cache entry {entry} cannot be read" in err and "cached" not in err.replace("cache entry", "")
        assert entry.read_bytes() == good  # rewritten by the same search
        assert read_show(tmp_path / "b.json").drones == read_show(tmp_path / "a.json").drones


def test_plan_rerun_records_search_and_show(tiny_scorer_spec: str, tmp_path: Path) -> None:
    from tests.rrdread import read_rrd

    common = ["--drones", "8", "--scorer", tiny_scorer_spec, "--cache", str(tmp_path / "c"), *BUDGET]
    assert main(["plan", "heart", "--out", str(tmp_path / "s.json"), "--rerun", str(tmp_path / "p.rrd"), *common]) == 0
    r = read_rrd(tmp_path / "p.rrd")
    assert {("3D", "show"), ("2D", "formation"), ("2D", "plan/heart/search"), ("TimeSeries", "plan/heart/score")} \
        <= {(v["class"], v["origin"]) for v in r.views}
    assert r.time_panel_timeline == "show_time"
    # the searches stay on their iteration timeline; nothing of them stamps the show's rows
    assert r.timelines("/plan/heart/search/image") == {"iteration"}
    for e in ("/show/drones", "/show/trails", "/formation/image", "/timeline/formations", "/safety/separation/closest_pair_m"):
        assert r.timelines(e) == {"show_time"}, e
    # a second plan from the cache still shows the word's search tab: history and final drones
    assert main(["plan", "heart", "--out", str(tmp_path / "s2.json"), "--rerun", str(tmp_path / "p2.rrd"), *common]) == 0
    r2 = read_rrd(tmp_path / "p2.rrd")
    assert [t for t, _ in r2.rows("/plan/heart/score", "Scalars:scalars", "iteration")] == [1, 2]
    assert r2.rows("/plan/heart/search/drones", "Points2D:positions", "iteration")


def test_plan_bad_input_exits_2(tiny_scorer_spec: str, tmp_path: Path, capsys) -> None:
    base = ["--scorer", tiny_scorer_spec, "--out", str(tmp_path / "s.json"), "--cache", str(tmp_path / "c"), *BUDGET]
    assert main(["plan", "cat, ,lemon", *base]) == 2
    assert "empty word" in capsys.readouterr().err
    assert main(["plan", "cat", "--transition", "teleport", "--drones", "6", *base]) == 2
    assert "argument --transition: invalid choice: 'teleport'" in capsys.readouterr().err
    assert main(["plan", "cat", "--scorer", "nosuch:thing", "--out", str(tmp_path / "s.json"),
                 "--cache", str(tmp_path / "c"), *BUDGET]) == 2
    assert not (tmp_path / "s.json").exists()
