"""The exports read back the way the peer tools read them, by readers written here from the formats'
documentation (not with the exporters' own code):

- Skybrush Studio CSV (``sbstudio`` CSV export; DSS's ``functions/process_drone_files.py`` import): a
  header ``Time [msec],x [m],y [m],z [m],Red,Green,Blue``, integer milliseconds, x north / y west / z up;
- DSS processed CSV (``drone_show.py``'s ``read_trajectory_file``: ``csv.DictReader``, NED, mode codes
  from ``src/constants.py``);
- Skybrush .skyc: ``show.json`` in a ZIP, ``environment.location.orientation`` (bearing of X),
  ``origin`` only with a geodetic origin, ``settings.landAt`` per drone.
"""

from __future__ import annotations

import csv
import io
import json
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from clipswarm.cli import main
from shows.io import write_show
from shows.model import Frame

HEADER = "Time [msec],x [m],y [m],z [m],Red,Green,Blue"


@pytest.fixture(scope="module")
def show():
    """A composed 9-drone show whose frame is turned 30 degrees (x at bearing 120, y at bearing 30)."""
    from planner.compose import FormationInput, compose_show
    from planner.compose.synthetic import SHAPE_RGB, synthetic_points

    forms = [FormationInput(w, synthetic_points(w, 9), w, SHAPE_RGB[w]) for w in ("circle", "heart")]
    composed = compose_show(forms, 9).show
    return replace(composed, frame=replace(composed.frame, heading_deg=30.0))


def _true_en(vec: np.ndarray, heading_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(east, north) of show-frame vectors: +y lies at compass bearing heading, so x + iy turns clockwise."""
    z = (vec[:, 0] + 1j * vec[:, 1]) * np.exp(-1j * np.radians(heading_deg))
    return z.real, z.imag


def _read_skybrush_csv(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lines = text.split("\n")
    assert lines[0] == HEADER
    rows = [line.split(",") for line in lines[1:]]
    assert all(len(r) == 7 for r in rows)
    ms = np.array([int(r[0]) for r in rows])  # integer milliseconds, as Studio writes them
    xyz = np.array([[float(v) for v in r[1:4]] for r in rows])
    rgb = np.array([[int(v) for v in r[4:7]] for r in rows])
    return ms, xyz, rgb


def test_skybrush_csv_reads_back_in_north_west_up(show, tmp_path: Path) -> None:
    src = tmp_path / "s.json"
    write_show(show, src)
    assert main(["export", str(src), "--to", "skybrush-csv", "--out", str(tmp_path / "sb")]) == 0
    names = sorted(p.name for p in (tmp_path / "sb").iterdir())
    assert names == sorted(f"Drone {i + 1}.csv" for i in range(9))
    for d in show.drones:
        text = (tmp_path / "sb" / f"Drone {d.id + 1}.csv").read_text(encoding="ascii")
        assert not text.endswith("\n")  # lines joined by newlines, as Studio's writer does
        ms, xyz, rgb = _read_skybrush_csv(text)
        assert ms[0] == 0 and np.all(np.diff(ms) > 0) and np.all(np.diff(ms)[:-1] == 100)  # 10 per second
        assert ms[-1] == round(show.duration_s * 1000)  # the last sample is the end of the show
        t = ms / 1000.0
        pos, _, _ = d.trajectory.sample(np.minimum(t, show.duration_s))
        east, north = _true_en(pos, 30.0)
        np.testing.assert_allclose(xyz, np.stack([north, -east, pos[:, 2]], axis=1), atol=5e-4 + 1e-9)
        np.testing.assert_allclose(rgb, d.lights.sample(t), atol=0.5 + 1e-6)


def test_heading_changes_every_csv(show, tmp_path: Path) -> None:
    """A turned show exports different numbers from the same show at heading 0 (the issue's 30° bug)."""
    from shows.csvexport import drone_csv_text, skybrush_csv_text

    level = replace(show, frame=replace(show.frame, heading_deg=0.0))
    d = show.drones[4]
    assert drone_csv_text(show, d) != drone_csv_text(level, d)
    assert skybrush_csv_text(show, d) != skybrush_csv_text(level, d)
    _, xyz0, _ = _read_skybrush_csv(skybrush_csv_text(level, d))
    _, xyz30, _ = _read_skybrush_csv(skybrush_csv_text(show, d))
    np.testing.assert_allclose(np.linalg.norm(xyz0[:, :2], axis=1), np.linalg.norm(xyz30[:, :2], axis=1), atol=2e-3)


def test_dss_modes_follow_the_phases(show, tmp_path: Path) -> None:
    src = tmp_path / "s.json"
    write_show(show, src)
    assert main(["export", str(src), "--to", "dss", "--out", str(tmp_path / "dss")]) == 0
    with (tmp_path / "dss" / "Drone 1.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["t"]) for r in rows])
    mode = np.array([int(r["mode"]) for r in rows])
    seg = show.meta["segments_s"]
    descent = seg["landing"][0] + show.meta["transitions"][-1]["duration_s"]
    assert np.all(mode[t < seg["takeoff"][1]] == 10)
    assert np.all(mode[(t >= seg["takeoff"][1]) & (t < seg["landing"][0])] == 70)
    assert np.all(mode[(t >= seg["landing"][0]) & (t < descent)] == 90)
    assert np.all(mode[t >= descent] == 100)
    assert t[-1] == pytest.approx(show.duration_s, abs=5e-4)
    assert {10, 70, 90, 100} == set(mode.tolist())


def _skyc_doc(data: bytes) -> dict:
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return json.loads(zf.read("show.json"))


def test_skyc_orientation_always_origin_only_when_known(show, tmp_path: Path, capsys) -> None:
    src, out = tmp_path / "s.json", tmp_path / "s.skyc"
    write_show(show, src)
    assert main(["export", str(src), "--to", "skyc", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "no geodetic origin" in err
    loc = _skyc_doc(out.read_bytes())["environment"]["location"]
    assert loc == {"orientation": 120.0}  # the bearing of X: heading 30 + 90
    placed = replace(show, frame=Frame(origin_lat_deg=47.3977, origin_lon_deg=8.5456, origin_alt_m=488.0,
                                       heading_deg=30.0))
    write_show(placed, src)
    assert main(["export", str(src), "--to", "skyc", "--out", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err
    loc = _skyc_doc(out.read_bytes())["environment"]["location"]
    assert loc == {"origin": [473977000, 85456000, 488000], "orientation": 120.0}


def test_skyc_land_at_is_where_each_drone_lands(show) -> None:
    from shows.skyc import skyc_bytes

    drones = _skyc_doc(skyc_bytes(show))["swarm"]["drones"]
    away = 0
    for d, spec in zip(show.drones, drones, strict=True):
        s = spec["settings"]
        last = s["trajectory"]["points"][-1][1]  # the last keypoint is where the drone ends
        assert s["landAt"] == pytest.approx(last)
        assert s["landAt"] == pytest.approx(d.trajectory.pos_m[-1].tolist())
        away += s["landAt"] != s["home"]
    assert away > 0  # the test means something: some drones land on another drone's slot


def test_export_refuses_a_bad_fps(show, tmp_path: Path, capsys) -> None:
    src = tmp_path / "s.json"
    write_show(show, src)
    assert main(["export", str(src), "--to", "skybrush-csv", "--out", str(tmp_path / "o"), "--fps", "nan"]) == 2
    assert "--fps" in capsys.readouterr().err
    # a sample every 10^9 s would hold the takeoff spot and the landing spot, not the show
    assert main(["export", str(src), "--to", "skybrush-csv", "--out", str(tmp_path / "o"), "--fps", "1e-9"]) == 2
    assert "--fps: must be >= 1" in capsys.readouterr().err
    # the DSS layout is 20 Hz by its format: an --fps there would be silently ignored
    assert main(["export", str(src), "--to", "dss", "--out", str(tmp_path / "o"), "--fps", "5"]) == 2
    assert capsys.readouterr().err.strip() == "clipswarm export: --fps: applies to --to skybrush-csv only (not dss)"
    assert not (tmp_path / "o").exists()
