"""``clipswarm fly`` / ``rehearse`` commands: bad input (exit 2, one line), refusal (exit 1), a flight."""

from __future__ import annotations

import json

import pytest

from clipswarm.cli import main
from shows.io import write_show
from tests.gcs.showkit import line_show
from tests.gcs.sitl_peer import SitlThread


@pytest.fixture
def show_file(tmp_path):
    p = tmp_path / "line.json"
    write_show(line_show(2), p)
    return p


@pytest.mark.parametrize("argv, message", [
    (["--fleet", "udp:1.2.3.4:5"], "is not KIND:HOST:PORT"),
    (["--fleet", "udpout:127.0.0.1:14550+2", "--signing-key", "/nonexistent/key"], "signing key /nonexistent/key: cannot read it"),
    (["--fleet", "udpout:127.0.0.1:14550+2", "--origin", "north"], "--origin must be LAT,LON"),
])
def test_fly_bad_input_exits_2(show_file, capsys, argv, message) -> None:
    assert main(["fly", str(show_file), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("clipswarm fly:") and message in err[0]


def test_fly_bad_show_exits_2(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "clipswarm-show", "version": 99}')
    assert main(["fly", str(bad), "--fleet", "udpout:127.0.0.1:14550"]) == 2
    assert "version" in capsys.readouterr().err
    assert main(["rehearse", str(tmp_path / "missing.json")]) == 2


def test_a_show_that_fails_its_safety_check_never_flies(tmp_path, capsys) -> None:
    bad = tmp_path / "close.json"
    write_show(line_show(2, spacing_m=1.0), bad)  # 1 m apart against the envelope's 3 m
    for command in ("fly", "rehearse"):
        # the fleet address has no vehicle behind it: the refusal comes before any link is opened
        extra = ["--fleet", "udpout:127.0.0.1:9"] if command == "fly" else []
        assert main([command, str(bad), *extra, "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"clipswarm {command}:")
        assert "fails its safety check" in err[0] and "min_distance" in err[0] and "nothing was flown" in err[0]
    assert not bad.with_suffix(".flight.json").exists()


def test_fly_refuses_a_misplaced_fleet_and_flies_a_placed_one(show_file, tmp_path, free_ports, capsys) -> None:
    base = free_ports(2)
    report = tmp_path / "rep.json"
    # vehicle 2 stands 8 m north of where the show wants it; the show has no geodetic origin, so the
    # frame is fitted to the mean home and each vehicle is 4 m off
    with SitlThread([(0.0, 0.0), (8.0, 4.0)], base, 5.0):
        code = main(["fly", str(show_file), "--fleet", f"udpout:127.0.0.1:{base}+2", "--report", str(report),
                     "--connect-timeout-s", "5", "--quiet"])
    assert code == 1
    out = capsys.readouterr().err
    assert "pre-flight refused" in out and "from its show home" in out
    assert json.loads(report.with_name("rep.refused.json").read_text())["landed"] is False
    assert not report.exists()
    base = free_ports(2)
    with SitlThread([(0.0, 0.0), (0.0, 4.0)], base, 5.0):
        code = main(["fly", str(show_file), "--fleet", f"udpout:127.0.0.1:{base}+2", "--report", str(report),
                     "--speedup", "5", "--clock", "vehicle", "--quiet"])
    assert code == 0
    rep = json.loads(report.read_text())
    assert rep["landed"] is True and rep["closest_pair"]["distance_m"] > 3.5
    assert report.with_suffix(".png").exists()


def test_rehearse_faults_file_show_times_and_bad_lines(tmp_path, show_file, capsys) -> None:
    from gcs.rehearse import read_faults

    f = tmp_path / "faults.txt"
    f.write_text('# c\n\n{"kind": "motor", "sysid": 3, "at_s": 12, "motor": 1}\nlink_loss:sysid=2,at=4.5,duration=3\ngust\n')
    assert read_faults(f) == [(0.0, "gust"), (4.5, "link_loss:sysid=2,duration=3"),
                              (12.0, '{"kind": "motor", "sysid": 3, "motor": 1}')]
    f.write_text('{"sysid": 3}\n')
    assert main(["rehearse", str(show_file), "--faults", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("clipswarm rehearse:") and "line 1" in err and "kind" in err
    assert main(["rehearse", str(show_file), "--speedup", "0"]) == 2
    assert main(["fly", str(show_file), "--fleet", "udpout:127.0.0.1:1", "--set-param", "X"]) == 2


def test_help_lists_every_default(capsys) -> None:
    """Every field of the flight, pre-flight, link and ORCA configs is a flag with its default in --help."""
    import dataclasses

    from gcs.flightdata import FlightConfig
    from gcs.links import LinkConfig
    from gcs.orca import OrcaConfig
    from gcs.preflight import PreflightConfig
    from shows.flags import flag_name

    expected = [(flag_name(f.name, prefix), f.default) for cls, prefix in
                ((FlightConfig, ""), (PreflightConfig, ""), (LinkConfig, ""), (OrcaConfig, "orca"))
                for f in dataclasses.fields(cls)
                if isinstance(f.default, int | float | str | bool) and f.name not in ("speedup", "clock")]
    assert len(expected) > 30
    for cmd in ("fly", "rehearse"):
        assert main([cmd, "--help"]) == 0
        out = " ".join(capsys.readouterr().out.split())
        for flag, default in expected:
            assert f"[{flag} " in out or f"[{flag} |" in out, flag  # in the usage
            help_of = out.rsplit(flag, 1)[1]  # its entry, after the usage
            assert help_of.split("(default: ", 1)[1].startswith(f"{default})"), (flag, help_of[:200])
    assert "--faults" in out and "--speedup" in out
