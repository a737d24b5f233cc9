"""Every numeric flag of ``fly`` and ``rehearse`` at NaN/±inf/0/negative/huge (issue 12): refused with
exit 2 and one line naming the flag, or accepted as a finite value inside its documented range.
Accepted values are only parsed and built here (no flight starts); refusals go through ``main``."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clipswarm.cli import main
from gcs.errors import ConfigError
from gcs.flightdata import FlightConfig
from gcs.links import LinkConfig
from gcs.orca import OrcaConfig
from gcs.preflight import PreflightConfig
from gcs.rehearse import RehearsalConfig
from shows.errors import SettingError
from shows.flags import FlagParser, add_options, validate
from shows.io import write_show
from tests.flagfuzz import VALUES, assert_refused_in_one_line, numeric_flags, parse
from tests.gcs.showkit import line_show


def _fly_parser() -> FlagParser:
    from gcs import cli

    p = FlagParser(prog="clipswarm fly")
    cli._common(p)  # noqa: SLF001 - the very flags fly and rehearse add
    p.add_argument("--speedup", type=float, default=FlightConfig.speedup)
    return p


def _rehearse_parser() -> FlagParser:
    from gcs import cli

    p = FlagParser(prog="clipswarm rehearse")
    cli._common(p)  # noqa: SLF001
    add_options(p, RehearsalConfig)
    return p


FLY_FLAGS = numeric_flags(_fly_parser())
REHEARSE_FLAGS = sorted(set(numeric_flags(_rehearse_parser())) - set(FLY_FLAGS))


def test_every_config_number_is_a_flag() -> None:
    """No numeric config field escapes the fuzz: each one is a flag of fly or rehearse."""
    flags = set(FLY_FLAGS) | set(REHEARSE_FLAGS)
    for cls, prefix in ((FlightConfig, ""), (PreflightConfig, ""), (LinkConfig, ""), (OrcaConfig, "orca"),
                        (RehearsalConfig, "")):
        for f in dataclasses.fields(cls):
            if type(f.default) in (int, float):
                assert "--" + (prefix + "-" if prefix else "") + f.name.replace("_", "-") in flags, f.name
    assert len(flags) >= 30


def _configs(args, speedup: float):
    from gcs import cli

    return cli._configs(args, speedup, "vehicle")  # noqa: SLF001


@settings(max_examples=250, deadline=None)
@given(flag=st.sampled_from(FLY_FLAGS), value=VALUES)
def test_fly_flag_is_refused_in_one_line_or_valid(flag: str, value: str) -> None:
    parser = _fly_parser()
    args, err = parse(parser, ["show.json", flag, value])
    if args is None:
        assert_refused_in_one_line(err, flag)
        return
    try:
        flight, pre, link = _configs(args, args.speedup)
    except ConfigError as exc:  # refused when the configs are built (plain-float flags, cross-field rules)
        assert str(exc).startswith("--") and flag in str(exc), str(exc)
        return
    for cfg in (flight, flight.orca, pre, link):
        validate(cfg)  # every number finite and in its range
    assert flight.speedup == args.speedup


@settings(max_examples=60, deadline=None)
@given(flag=st.sampled_from(REHEARSE_FLAGS), value=VALUES)
def test_rehearse_flag_is_refused_in_one_line_or_valid(flag: str, value: str) -> None:
    from shows.flags import build

    parser = _rehearse_parser()
    args, err = parse(parser, ["show.json", flag, value])
    if args is None:
        assert_refused_in_one_line(err, flag)
        return
    try:
        validate(build(RehearsalConfig, args))
    except SettingError as exc:
        assert flag in str(exc)


@pytest.fixture
def show_file(tmp_path):
    p = tmp_path / "line.json"
    write_show(line_show(2), p)
    return p


@pytest.mark.parametrize("argv, flag", [
    (["--home-tolerance-m", "nan"], "--home-tolerance-m"),
    (["--drift-land-m", "-1"], "--drift-land-m"),
    (["--orca-radius-m", "nan"], "--orca-radius-m"),
    (["--led-refresh-s", "0"], "--led-refresh-s"),
    (["--rate-hz", "nan"], "--rate-hz"),
    (["--speedup", "nan"], "--speedup"),
    (["--speedup", "0"], "--speedup"),
    (["--retries", "-1"], "--retries"),
    (["--min-battery-pct", "inf"], "--min-battery-pct"),
    (["--drift-flag-m", "20"], "--drift-flag-m"),  # above the landing drift (10 m): a flag that never flags
    (["--origin", "999,0"], "--origin"),
    (["--origin", "nan,nan"], "--origin"),
    (["--set-param", "WPNAV_SPEED=nan"], "--set-param"),
    (["--set-param", "WPNAV_SPEED=1e300"], "--set-param"),
    (["--report", ""], "--report"),
])
def test_fly_issue_probes_exit_2_before_any_link(show_file, tmp_path, capsys, argv, flag) -> None:
    # port 9 (discard) on localhost: were the flight to start, the pre-flight would wait for it
    assert main(["fly", str(show_file), "--fleet", "udpout:127.0.0.1:9", "--connect-timeout-s", "30", *argv]) == 2
    err = capsys.readouterr().err
    assert_refused_in_one_line(err, flag)
    assert err.startswith("clipswarm fly:")


@pytest.mark.parametrize("argv, flag", [
    (["--speedup", "nan"], "--speedup"), (["--loss", "1"], "--loss"), (["--wind-m-s", "1e9"], "--wind-m-s"),
    (["--base-port", "70000"], "--base-port"), (["--rate-hz", "inf"], "--rate-hz"),
])
def test_rehearse_issue_probes_exit_2_before_any_fleet(show_file, capsys, argv, flag) -> None:
    assert main(["rehearse", str(show_file), *argv]) == 2
    assert_refused_in_one_line(capsys.readouterr().err, flag)


def test_report_onto_a_folder_or_fifo_is_refused(show_file, tmp_path, capsys) -> None:
    import os

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for bad in (str(tmp_path), str(fifo)):
        for opt in ("--report", "--rerun"):
            assert main(["fly", str(show_file), "--fleet", "udpout:127.0.0.1:9", opt, bad]) == 2
            assert_refused_in_one_line(capsys.readouterr().err, opt)
    assert fifo.is_fifo()


def test_configs_refuse_in_code_naming_the_field() -> None:
    with pytest.raises(SettingError, match=r"^home_tolerance_m: must be > 0 and <= 100 m, got nan$"):
        PreflightConfig(home_tolerance_m=float("nan"))
    with pytest.raises(SettingError, match=r"^radius_m: "):
        OrcaConfig(radius_m=float("nan"))
    with pytest.raises(SettingError, match=r"^drift_flag_m,drift_land_m: "):
        FlightConfig(drift_flag_m=12.0)
