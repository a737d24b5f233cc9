"""Pure parts: fault specs, homes files, grid, parameters, controller helpers."""

from __future__ import annotations

import dataclasses
import json

import pytest

from sitl.config import VehicleConfig
from sitl.control import sqrt_controller, wrap_pi
from sitl.errors import ConfigError, FaultSpecError, ParamRefused
from sitl.faults import Fault, parse_fault_line, parse_fault_spec
from sitl.fleet import FleetConfig, grid_homes, make_specs
from sitl.homes import read_homes
from sitl.params import get_param, param_names, set_param


def test_fault_specs_cli_and_json():
    f = parse_fault_spec("gps_glitch:sysid=3,at=12.5,duration=4,offset_m=1/2/0")
    assert f == Fault("gps_glitch", sysid=3, at_s=12.5, duration_s=4.0, offset_m=(1.0, 2.0, 0.0))
    assert parse_fault_spec("gust").sysid is None  # every vehicle, now
    assert parse_fault_line('{"kind": "motor", "sysid": 2, "motor": 3}') == Fault("motor", sysid=2, motor=3)
    assert parse_fault_line("# comment") is None and parse_fault_line("  ") is None
    for bad in ("meteor", "motor:motor=7", "gust:gust_m_s=1/2", "link_loss:at=-1", "link_loss:colour=red",
                "link_loss:sysid"):
        with pytest.raises(FaultSpecError):
            parse_fault_spec(bad)
    with pytest.raises(FaultSpecError):
        parse_fault_line("{not json")


def test_homes_from_show_file_with_heading(tmp_path):
    show = {"frame": {"heading_deg": 90.0, "origin": {"lat_deg": 1.0, "lon_deg": 2.0, "alt_m": 3.0}},
            "drones": [{"id": 1, "home_m": [0.0, 5.0, 0.0]}, {"id": 0, "home_m": [2.0, 0.0, 0.0]}]}
    p = tmp_path / "show.json"
    p.write_text(json.dumps(show))
    homes, origin = read_homes(p)
    # heading 90: the show's +y points east, +x points south; drones sorted by id
    assert homes[0] == pytest.approx((-2.0, 0.0), abs=1e-9)
    assert homes[1] == pytest.approx((0.0, 5.0), abs=1e-9)
    assert (origin.lat_deg, origin.lon_deg, origin.alt_amsl_m) == (1.0, 2.0, 3.0)


def test_homes_list_and_bad_files(tmp_path):
    p = tmp_path / "homes.json"
    p.write_text(json.dumps({"homes": [[1, 2], [3, 4]]}))
    assert read_homes(p) == ([(2.0, 1.0), (4.0, 3.0)], None)
    p.write_text("[[0, 0], [\"x\", 1]]")
    with pytest.raises(ConfigError, match="home 1"):
        read_homes(p)
    p.write_text("{\"title\": 1}")
    with pytest.raises(ConfigError):
        read_homes(p)
    p.write_text("nope")
    with pytest.raises(ConfigError, match="not JSON"):
        read_homes(p)


def test_grid_and_specs():
    homes = grid_homes(5, 3.0)
    assert homes == [(0.0, 0.0), (0.0, 3.0), (0.0, 6.0), (3.0, 0.0), (3.0, 3.0)]
    specs = make_specs(FleetConfig(drones=5, base_port=20000), None)
    assert [(s.sysid, s.port) for s in specs] == [(i + 1, 20000 + i) for i in range(5)]
    with pytest.raises(ConfigError):
        make_specs(FleetConfig(drones=10_001), None)  # past 250: several networks (tests/gcs/test_gcs_networks.py)
    with pytest.raises(ConfigError):
        make_specs(FleetConfig(drones=3), [(0.0, 0.0)])
    with pytest.raises(ConfigError):
        make_specs(FleetConfig(drones=3, base_port=65534), None)


def test_params_round_trip_units():
    cfg = VehicleConfig()
    assert get_param(cfg, "WPNAV_SPEED", 7) == pytest.approx(100 * cfg.max_speed_xy_m_s)
    assert get_param(cfg, "SYSID_THISMAV", 7) == 7.0 and get_param(cfg, "NOPE", 7) is None
    new = set_param(cfg, "RTL_ALT", 2500)
    assert new.rtl_alt_m == pytest.approx(25.0)
    assert set_param(cfg, "FENCE_ENABLE", 0).fence_enable is False
    assert set_param(cfg, "NOPE", 3) is None  # unknown: no answer, as ArduPilot
    for name, value, why in (("SYSID_THISMAV", 3, "read-only"), ("RTL_ALT", float("nan"), "not finite"),
                             ("WPNAV_SPEED", -1000, "range 10..2000 cm/s"), ("WPNAV_ACCEL", -500, "range 50..500"),
                             ("SIM_WIND_SPD", 1e9, "range 0..40"), ("SIM_GPS_NOISE", 1e9, "range 0..20"),
                             ("FENCE_RADIUS", float("inf"), "not finite")):
        with pytest.raises(ParamRefused) as err:
            set_param(cfg, name, value)
        assert str(err.value) == f"Param denied {name}: {why}" or why in str(err.value)
        assert len(str(err.value)) <= 50  # it goes out as one STATUSTEXT
    assert len(set(param_names())) == len(param_names())


def test_every_parameter_has_a_range_that_holds_its_default():
    from sitl.params import PARAMS, config_refusals, refusal

    assert config_refusals(VehicleConfig()) == []
    for name, spec in PARAMS.items():
        assert spec.lo < spec.hi and refusal(name, spec.lo) == "" and refusal(name, spec.hi) == ""
        assert refusal(name, spec.lo - 1) and refusal(name, spec.hi + 1) and refusal(name, float("nan"))
        assert len(f"Param denied {name}: {refusal(name, spec.hi + 1)}") <= 50
    windy = dataclasses.replace(VehicleConfig(), wind_speed_m_s=1e9)
    assert config_refusals(windy) == ["SIM_WIND_SPD = 1e+09: range 0..40 m/s"]


def test_sqrt_controller_and_wrap():
    assert sqrt_controller(0.1, 1.0, 5.0) == pytest.approx(0.1)  # linear near the target
    far = sqrt_controller(50.0, 1.0, 5.0)
    assert far == pytest.approx((2 * 5.0 * (50.0 - 2.5)) ** 0.5)  # braking at 5 m/s^2 from 50 m
    assert sqrt_controller(-50.0, 1.0, 5.0) == pytest.approx(-far)
    assert wrap_pi(3 * 3.141592653589793) == pytest.approx(-3.141592653589793)


def test_rerun_recorder_logs_and_a_failure_warns_once(tmp_path):
    import warnings

    import rerun as rr

    from sitl.recorder import RerunRecorder

    path = tmp_path / "r.rrd"
    rec = RerunRecorder(path)
    z = (0.0, 0.0, 0.0)
    rec.log(0.1, [(2, (3.0, 0.0, 5.0), (0, 0, 255), True, 4, False, (1.0, 0.0, 0.0), (0.0, 0.0, 90.0)),
                  (1, (0.0, 0.0, 1.0), (0, 0, 0), True, 4, False, z, z)])
    with pytest.warns(RuntimeWarning, match="Rerun logging failed"):
        rec.log(0.2, [(1, ("not", "a", "number"), (0, 0, 0), True, 4, False, z, z)])
    assert rec.failed
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec.log(0.3, [(1, (0.0, 0.0, 1.0), (0, 0, 0), True, 4, False, z, z)])  # silent: recording stopped
    rec.close()
    chunks = list(rr.chunk.RrdReader(str(path)).stream().to_chunks())
    drones = [c for c in chunks if c.entity_path == "/sitl/drones"][0].to_record_batch()
    pos = drones.column("Points3D:positions").to_pylist()[0]
    assert [list(p) for p in pos] == [[0.0, 0.0, 1.0], [3.0, 0.0, 5.0]]  # sorted by sysid
    assert drones.column("Points3D:colors").to_pylist()[0] == [0x5A5A5AFF, 0x0000FFFF]  # unlit -> grey
    state = [c for c in chunks if c.entity_path == "/sitl/vehicles/2/state"]
    batches = [c.to_record_batch() for c in state]
    values = [v for b in batches if "Scalars:scalars" in b.schema.names for v in b.column("Scalars:scalars").to_pylist()]
    assert values[0] == [3.0, 0.0, 5.0, 1.0, 0.0, 0.0, 0.0, 0.0, 90.0]


def test_homes_from_the_golden_show_file():
    """The show format's own example (tests/shows/golden) is read without importing shows/."""
    import math
    from pathlib import Path

    golden = Path(__file__).resolve().parents[1] / "shows" / "golden" / "show_v1.json"
    assert golden.is_file(), f"{golden}: the tracked golden show file is missing"
    data = json.loads(golden.read_text())
    homes, origin = read_homes(golden)
    assert len(homes) == len(data["drones"])
    h = math.radians(data["frame"].get("heading_deg") or 0.0)
    for (north, east), d in zip(homes, sorted(data["drones"], key=lambda d: d["id"]), strict=True):
        x, y = d["home_m"][0], d["home_m"][1]
        assert math.hypot(north, east) == pytest.approx(math.hypot(x, y))
        assert north == pytest.approx(-x * math.sin(h) + y * math.cos(h))
    if data["frame"].get("origin"):
        assert origin.lat_deg == data["frame"]["origin"]["lat_deg"]
