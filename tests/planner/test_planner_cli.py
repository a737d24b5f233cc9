from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from clipswarm.cli import main
from planner.colours import COLOURS

BUDGET = ["--population", "40", "--iterations", "4", "--n-best", "5", "--no-progress"]


def test_shape_writes_json_and_png(tiny_scorer_spec: str, tmp_path: Path) -> None:
    rc = main(["shape", "Heart", "--scorer", tiny_scorer_spec, "--drones", "24", "--seed", "3", "--out", str(tmp_path), *BUDGET])
    assert rc == 0
    data = json.loads((tmp_path / "heart.json").read_text())
    assert data["word"] == "heart" and data["colour"] in COLOURS
    assert data["prompt"] == f"A {data['colour']} heart shape"
    assert data["scorer"] == tiny_scorer_spec and data["seed"] == 3
    assert data["settings"]["population"] == 40 and data["settings"]["drones"] == 24
    assert [h["iteration"] for h in data["history"]] == [1, 2, 3, 4]
    assert data["score"] == pytest.approx(max(h["best"] for h in data["history"]))
    pts = np.array(data["points"])
    assert pts.shape == (24, 2) and pts.min() >= 0 and pts.max() <= 1
    gaps = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
    # evenly spread along the contour: equal arcs, so equal chords but where a sharp corner of an
    # ordered outline (a refined library outline) shortens the chord across it
    assert gaps.min() > 0.15 * gaps.mean() and np.median(gaps) > 0.8 * gaps.mean()
    with Image.open(tmp_path / "heart.png") as png:
        assert png.width > 2 * png.height  # one row: pool, three iterations, the drones


def test_same_seed_same_result(tiny_scorer_spec: str, tmp_path: Path) -> None:
    args = ["shape", "leaf", "--scorer", tiny_scorer_spec, "--seed", "7", *BUDGET]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    a = json.loads((tmp_path / "a" / "leaf.json").read_text())
    b = json.loads((tmp_path / "b" / "leaf.json").read_text())
    assert a == b


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["shape", "  ", "--scorer", "openclip:x/y"], "the word is empty"),
        (["shape", "cat", "--scorer", "bogus:thing"], "unknown scorer"),
        (["shape", "cat", "--scorer", "openclip:ViT-B-32/random", "--drones", "2"], "--drones: must be >= 3"),
        (["shape", "cat", "--subd-noise", "nan"], "--subd-noise: must be >= 0"),
        (["shape", "cat", "--population", "0"], "--population: must be >= 1"),
        (["shape", "cat", "--trust-iou", "inf"], "--trust-iou: must be >= 0 and <= 1"),
        (["shape", "cat", "--seed", "-1"], "--seed: must be >= 0"),
        (["shape", "cat", "--n-best", "600"], "--n-best must be in 1..population"),
        (["shape", "x" * 300], "at most 64"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path: Path, capsys) -> None:
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not list(tmp_path.iterdir())


def test_failure_keeps_earlier_outputs(tiny_scorer_spec: str, tmp_path: Path) -> None:
    assert main(["shape", "cat", "--scorer", tiny_scorer_spec, "--out", str(tmp_path), *BUDGET]) == 0
    before = (tmp_path / "cat.json").read_bytes()
    assert main(["shape", "cat", "--scorer", tiny_scorer_spec, "--drones", "1", "--out", str(tmp_path), *BUDGET]) == 2
    assert (tmp_path / "cat.json").read_bytes() == before


def test_rerun_recording_holds_each_iteration(tiny_scorer_spec: str, tmp_path: Path) -> None:
    import json

    from planner.render import Canvas
    from tests.rrdread import read_rrd

    rrd = tmp_path / "rec" / "cat.rrd"
    assert main(["shape", "cat", "--scorer", tiny_scorer_spec, "--out", str(tmp_path), "--rerun", str(rrd), *BUDGET]) == 0
    r = read_rrd(rrd)
    assert {(v["class"], v["origin"]) for v in r.views} == {("2D", "plan/cat/search"), ("TimeSeries", "plan/cat/score")}
    assert r.time_panel_timeline == "iteration"
    result = json.loads((tmp_path / "cat.json").read_text(encoding="utf-8"))
    # best and mean in one series, per iteration, as the result's history holds them
    scores = r.rows("/plan/cat/score", "Scalars:scalars", "iteration")
    assert [(t, v) for t, v in scores] == [(h["iteration"], [h["best"], h["mean"]]) for h in result["history"]]
    assert r.static_value("/plan/cat/score", "SeriesLines:names") == ["best", "mean"]
    images = r.rows("/plan/cat/search/image", "Image:format", "iteration")
    assert [t for t, _ in images] == [1, 2, 3, 4, 5]  # each iteration's best, then the final drones' contour
    size = images[-1][1][0]["width"]
    drones = r.rows("/plan/cat/search/drones", "Points2D:positions", "iteration")
    assert [t for t, _ in drones] == [1, 2, 3, 4, 5]
    for _, pts in drones:  # pixel coordinates over the image, not the unit square
        xy = np.asarray(pts)
        assert xy.min() >= 0 and xy.max() <= size and np.ptp(xy[:, 0]) > size / 4
    want = Canvas(size).to_pixels(np.asarray(result["points"]))
    assert np.allclose(np.asarray(drones[-1][1]), want, atol=1e-3)


def test_top_level_help_lists_shape(capsys) -> None:
    assert main(["--help"]) == 0
    assert "shape" in capsys.readouterr().out
    assert main(["no-such-command"]) == 2


def test_bad_output_paths_are_refused_before_the_search_and_nothing_changes(tiny_scorer_spec: str, tmp_path: Path,
                                                                              capsys) -> None:
    import os

    (tmp_path / "folder.rrd").mkdir()
    os.mkfifo(tmp_path / "fifo.rrd")  # opening it to write would wait for a reader forever
    (tmp_path / "afile").write_text("not a folder")
    old = tmp_path / "old.rrd"
    old.write_bytes(b"an earlier recording")
    out = tmp_path / "shapes"
    for extra, message in (
        (["--rerun", str(tmp_path / "folder.rrd")], "is a folder"),
        (["--rerun", str(tmp_path / "fifo.rrd")], "is not a regular file"),
        (["--rerun", "/dev/null"], "is not a regular file"),
        (["--rerun", str(out / "cat.json")], "--rerun: must differ"),
        (["--rerun", str(old), "--out", str(tmp_path / "afile")], "exists and is not a folder"),
    ):
        argv = ["shape", "cat", "--scorer", tiny_scorer_spec, "--out", str(out), *BUDGET, *extra]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err
    assert old.read_bytes() == b"an earlier recording" and not out.exists()
    assert (tmp_path / "afile").read_text() == "not a folder"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_a_corrupt_checkpoint_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    import torch

    garbage, empty, cfg_dir = tmp_path / "garbage.pt", tmp_path / "empty.pt", tmp_path / "local"
    garbage.write_bytes(bytes(range(256)) * 4)
    torch.save({}, empty)
    cfg_dir.mkdir()
    (cfg_dir / "open_clip_config.json").write_text('{"model_cfg": {}}')
    for spec, message in (
        (f"openclip:ViT-B-32/{garbage}", f"from {garbage}: not a checkpoint"),
        (f"openclip:ViT-B-32/{empty}", f"from {empty}: Error(s) in loading state_dict"),
        (f"openclip:local-dir:{cfg_dir}", "missing 3 required positional arguments"),
    ):
        assert main(["shape", "cat", "--scorer", spec, "--out", str(tmp_path / "out"), *BUDGET]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("clipswarm shape: cannot build open_clip model") and message in err and "\n" not in err
    assert not (tmp_path / "out").exists()
