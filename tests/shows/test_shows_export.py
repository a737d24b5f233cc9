"""Exporters read back and compared with the show: Skybrush .skyc (Bézier trajectories, light bytecode)
and per-drone DSS CSV at 20 Hz."""

from __future__ import annotations

import base64
import csv
from pathlib import Path

import numpy as np
import pytest

from shows.csvexport import CSV_COLUMNS, write_csv_dir
from shows.errors import ExportError
from shows.model import LightProgram
from shows.skyc import (
    TICK_S,
    decode_light_program,
    encode_light_program,
    read_skyc_json,
    sample_skyc_trajectory,
    skyc_bytes,
)

from .showfactory import golden_show


def _composed_show():
    from planner.compose import FormationInput, compose_show
    from planner.compose.synthetic import SHAPE_RGB, synthetic_points

    forms = [FormationInput(w, synthetic_points(w, 9), w, SHAPE_RGB[w]) for w in ("circle", "heart")]
    return compose_show(forms, 9).show


@pytest.mark.parametrize("make", [golden_show, _composed_show])
def test_skyc_trajectories_match_the_show(make) -> None:
    show = make()
    doc = read_skyc_json(skyc_bytes(show))
    assert doc["version"] == 1
    drones = doc["swarm"]["drones"]
    assert len(drones) == show.drone_count
    t = np.linspace(0.0, show.duration_s, 777)
    for d, spec in zip(show.drones, drones, strict=True):
        settings = spec["settings"]
        assert settings["home"] == list(d.home_m)
        assert settings["trajectory"]["points"][0][2] == []  # first keypoint: no control points
        expected, _, _ = d.trajectory.sample(t)
        np.testing.assert_allclose(sample_skyc_trajectory(settings["trajectory"], t), expected, atol=1e-9)
    v = doc["settings"]["validation"]
    assert v["minDistance"] == show.safety.min_distance_m and v["maxVelocityZ"] == show.safety.max_speed_z_m_s


@pytest.mark.parametrize("make", [golden_show, _composed_show])
def test_skyc_lights_match_the_show(make) -> None:
    show = make()
    doc = read_skyc_json(skyc_bytes(show))
    t = np.linspace(0.0, show.duration_s, 500)
    for d, spec in zip(show.drones, doc["swarm"]["drones"], strict=True):
        frames = decode_light_program(base64.b64decode(spec["settings"]["lights"]["data"]))
        back = LightProgram([f[0] for f in frames], [f[1] for f in frames], [f[2] for f in frames])
        # times are quantised to 20 ms ticks: compare away from the keyframes by more than a tick
        away = np.min(np.abs(t[:, None] - d.lights.t_s[None, :]), axis=1) > TICK_S
        np.testing.assert_allclose(back.sample(t)[away], d.lights.sample(t)[away], atol=255 * TICK_S / 1.0)


def test_skyc_location_and_settings_follow_skybrush() -> None:
    doc = read_skyc_json(skyc_bytes(golden_show()))
    # origin [lat x 1e7, lon x 1e7, AMSL mm]; orientation: bearing of +x = heading (of +y) + 90
    assert doc["environment"]["location"] == {"origin": [473977000, 85456000, 488000], "orientation": 105.0}
    assert doc["settings"]["cues"] == {"version": 1, "items": []}
    assert doc["meta"]["segments"] == {"takeoff": [0.0, 7.0], "show": [7.0, 22.0], "landing": [22.0, 30.0]}


def test_light_bytecode_layout() -> None:
    lp = LightProgram([0.0, 1.0, 3.0], [[0, 0, 0], [255, 0, 0], [0, 0, 255]], [False, True, False])
    code = encode_light_program(lp)
    # SET_COLOR black 0; FADE_TO_COLOR red 50 ticks; SLEEP 100 ticks; SET_COLOR blue 0; END
    assert code == bytes([0x04, 0, 0, 0, 0, 0x08, 255, 0, 0, 50, 0x02, 100, 0x04, 0, 0, 255, 0, 0x00])
    long = LightProgram([0.0, 10.0], [[0, 0, 0], [1, 2, 3]], [False, True])
    assert encode_light_program(long)[5:11] == bytes([0x08, 1, 2, 3, 0xF4, 0x03])  # 500 ticks as varint
    with pytest.raises(ExportError):
        decode_light_program(bytes([0x0C, 3]))


def test_dss_csv_matches_the_show(tmp_path: Path) -> None:
    """Read back as DSS reads its processed files (csv.DictReader by column name), NED with true north:
    the golden show's frame is turned 15 degrees, so east/north are the show's x/y rotated."""
    show = golden_show()
    assert show.frame.heading_deg == 15.0
    paths = write_csv_dir(show, tmp_path)
    assert [p.name for p in paths] == ["Drone 1.csv", "Drone 2.csv", "Drone 3.csv"]
    h = np.radians(show.frame.heading_deg)
    for d, path in zip(show.drones, paths, strict=True):
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
            rows = list(reader)
        t = np.array([float(r["t"]) for r in rows])
        np.testing.assert_allclose(np.diff(t)[:-1], 0.05, atol=1e-9)
        assert t[-1] == pytest.approx(show.duration_s, abs=5e-4)  # the final sample is the end itself
        pos, vel, acc = d.trajectory.sample(t)
        for cols, vec in ((("px", "py", "pz"), pos), (("vx", "vy", "vz"), vel), (("ax", "ay", "az"), acc)):
            got = np.array([[float(r[c]) for c in cols] for r in rows])
            # show frame -> true east/north: +y lies at bearing h, so (x + iy) turns clockwise by h
            true = (vec[:, 0] + 1j * vec[:, 1]) * np.exp(-1j * h)
            np.testing.assert_allclose(got, np.stack([true.imag, true.real, -vec[:, 2]], axis=1), atol=1e-4)
        rgb = np.array([[int(r[c]) for c in ("ledr", "ledg", "ledb")] for r in rows])
        np.testing.assert_allclose(rgb, d.lights.sample(t), atol=0.5 + 1e-6)
        modes = [int(r["mode"]) for r in rows]
        # DSS TrajectoryState: 10 initial climb, 70 maneuvering, 90 returning home, 100 landing; in that order
        assert modes[0] == 10 and modes[-1] == 100 and set(modes) <= {10, 70, 90, 100}
        assert modes == sorted(modes)
