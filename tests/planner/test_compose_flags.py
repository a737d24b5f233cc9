"""``clipswarm plan``'s composition and safety-envelope flags at NaN/±inf/0/negative/huge (issue 12):
refused with exit 2 and one line naming the flag before any search starts, or accepted in range; the
show, storyboard and .rrd change together or not at all. (The search flags are the planner's own.)"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clipswarm.cli import main
from planner.compose.cli import build_plan_parser, plan_config
from planner.compose.config import ComposeConfig
from shows.errors import OutputPathError, SettingError
from shows.flags import FlagParser, add_options, validate
from shows.model import SafetyEnvelope
from tests.flagfuzz import VALUES, assert_accepted_finite, assert_refused_in_one_line, numeric_flags, parse


def _compose_flags() -> list[str]:
    p = FlagParser(prog="probe")
    add_options(p, ComposeConfig)
    add_options(p, SafetyEnvelope)
    return numeric_flags(p)


COMPOSE_FLAGS = _compose_flags()


def test_the_plan_parser_has_every_composition_flag() -> None:
    assert set(COMPOSE_FLAGS) <= set(numeric_flags(build_plan_parser()))
    assert len(COMPOSE_FLAGS) >= 19  # 14 composition + 6 envelope numbers, minus none hidden


@settings(max_examples=200, deadline=None)
@given(flag=st.sampled_from(COMPOSE_FLAGS), value=VALUES)
def test_composition_flag_is_refused_in_one_line_or_valid(tmp_path_factory, flag: str, value: str) -> None:
    parser = build_plan_parser()
    out = tmp_path_factory.mktemp("plan") / "s.json"
    args, err = parse(parser, ["cat", "--out", str(out), flag, value])
    if args is None:
        assert_refused_in_one_line(err, flag)
        return
    assert_accepted_finite(args, parser, flag)
    try:
        cfg = plan_config(args, ["cat"])
    except SettingError as exc:  # a cross-field rule
        assert flag in str(exc)
        return
    validate(cfg)
    validate(cfg.safety)


@pytest.mark.parametrize("flag", ["--hold-s", "--speed-margin", "--takeoff-speed-m-s", "--orca-dt-s", "--min-distance-m",
                                  "--max-accel-m-s2", "--grid-spacing-m", "--audience-distance-m"])
@pytest.mark.parametrize("value", ["nan", "0"])
def test_plan_refuses_before_loading_any_scorer(tmp_path: Path, capsys, flag: str, value: str) -> None:
    """A scorer that does not exist proves no search started: the flag is refused first."""
    out = tmp_path / "s.json"
    code = main(["plan", "cat", "--scorer", "nosuch:thing", "--cache", str(tmp_path / "c"), "--out", str(out),
                 flag, value])
    assert code == 2
    assert_refused_in_one_line(capsys.readouterr().err, flag)
    assert not out.exists() and not (tmp_path / "c").exists()


@pytest.mark.parametrize("opt", ["--out", "--rerun"])
def test_plan_output_on_a_folder_or_fifo_is_refused_up_front(tmp_path: Path, capsys, opt: str) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for bad in (tmp_path, fifo):
        extra = [] if opt == "--out" else ["--out", str(tmp_path / "s.json")]
        assert main(["plan", "cat", "--scorer", "nosuch:thing", *extra, opt, str(bad)]) == 2
        err = capsys.readouterr().err
        assert_refused_in_one_line(err, opt)
    assert fifo.is_fifo()


def test_plan_title_and_words_are_bounded(tmp_path: Path, capsys) -> None:
    assert main(["plan", "cat", "--scorer", "nosuch:thing", "--out", str(tmp_path / "s.json"),
                 "--title", "t" * 5000]) == 2
    assert_refused_in_one_line(capsys.readouterr().err, "--title")


BUDGET = ["--population", "20", "--n-best", "5", "--iterations", "2", "--no-progress"]


def test_failed_plan_leaves_every_earlier_output(tiny_scorer_spec: str, tmp_path: Path, monkeypatch) -> None:
    """The storyboard fails after the show is composed: show, PNG and .rrd all stay as they were."""
    from planner.compose import storyboard

    out, png, rrd = tmp_path / "s.json", tmp_path / "s.png", tmp_path / "p.rrd"
    for p in (out, png, rrd):
        p.write_bytes(b"earlier " + p.name.encode())

    def broken(show):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(storyboard, "storyboard_png", broken)
    code = main(["plan", "heart", "--drones", "6", "--scorer", tiny_scorer_spec, "--cache", str(tmp_path / "c"),
                 "--out", str(out), "--rerun", str(rrd), *BUDGET])
    assert code == 1
    assert [p.read_bytes() for p in (out, png, rrd)] == [b"earlier s.json", b"earlier s.png", b"earlier p.rrd"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_plan_config_names_cross_field_and_path_problems(tmp_path: Path) -> None:
    parser = build_plan_parser()
    args = parser.parse_args(["cat", "--out", str(tmp_path / "s.json"), "--rerun", str(tmp_path / "s.png")])
    with pytest.raises(SettingError, match="^--rerun: must differ"):
        plan_config(args, ["cat"])
    args = parser.parse_args(["cat", "--out", str(tmp_path)])
    with pytest.raises(OutputPathError, match="is a folder"):
        plan_config(args, ["cat"])
