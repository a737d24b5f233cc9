"""A bad value never reaches a simulated flight: PARAM_SETs refused the way ArduPilot refuses a write
(old value echoed, a STATUSTEXT says why, the vehicle flies on), and every ``clipswarm sitl`` flag at
NaN, infinity, zero, negative or huge refused with one line and exit 2 before any vehicle starts."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.params import PARAMS
from tests.sitl.conftest import airborne, fly

#: the probes of issue 12 (a vehicle died on each), then the other ways a number can be wrong
BAD_PARAMS = [("WPNAV_SPEED", -1000.0), ("WPNAV_ACCEL", -500.0), ("SIM_WIND_SPD", 1e9), ("SIM_GPS_NOISE", 1e9),
              ("WPNAV_SPEED", 0.0), ("WPNAV_ACCEL_Z", 0.0), ("LAND_SPEED", -1.0), ("SR0_POSITION", 1e6),
              ("GUID_TIMEOUT", math.inf), ("RTL_ALT", -math.inf), ("FENCE_RADIUS", math.nan),
              ("SIM_WIND_TURB", 99.0), ("SYSID_THISMAV", 7.0)]


def test_every_bad_param_set_is_refused_with_the_old_value_and_a_reason(one):
    world, gcs = one
    v = world.vehicles[1]
    before = v.cfg
    for name, value in BAD_PARAMS:
        gcs.log.clear()
        gcs.mav.param_set_send(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
        fly(world, gcs, 0.2)
        echo = [m for m in gcs.of_type("PARAM_VALUE") if m.param_id == name]
        old = 1.0 if name == "SYSID_THISMAV" else getattr(before, PARAMS[name].field) * PARAMS[name].scale
        assert len(echo) == 1 and echo[0].param_value == pytest.approx(old), (name, value, echo)
        said = [m.text for m in gcs.of_type("STATUSTEXT")]
        assert any(t.startswith(f"Param denied {name}: ") for t in said), (name, said)
        assert v.cfg == before and world.failed == {}
    # and the vehicle still flies, with its old limits
    airborne(world, gcs, 4.0)
    assert world.failed == {} and math.isfinite(v.true_pos_ned_m()[2])
    gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 350.0, mavlink.MAV_PARAM_TYPE_REAL32)
    fly(world, gcs, 0.2)
    assert v.cfg.max_speed_xy_m_s == pytest.approx(3.5)  # a good value still goes through


@pytest.mark.parametrize("args, flag", [
    (["--wind", "nan"], "--wind"), (["--wind", "1e9"], "--wind"), (["--wind", "-1"], "--wind"),
    (["--wind-dir", "inf"], "--wind-dir"), (["--gps-noise", "1e9"], "--gps-noise"),
    (["--turbulence", "99"], "--turbulence"), (["--origin", "nan,nan,nan"], "--origin"),
    (["--origin", "999,0,0"], "--origin: latitude"), (["--origin", "0,0,1e9"], "--origin: ground altitude"),
    (["--duration", "nan"], "--duration"), (["--duration", "-5"], "--duration"), (["--speedup", "nan"], "--speedup"),
    (["--speedup", "inf"], "--speedup"), (["--telemetry-hz", "nan"], "--telemetry-hz"),
    (["--spacing", "0"], "--spacing"), (["--spacing", "nan"], "--spacing"), (["--workers", "-1"], "--workers"),
    (["--drones", "0"], "--drones"), (["--drones", "100000"], "--drones"), (["--base-port", "0"], "ports"),
])
def test_sitl_flags_refused_before_anything_starts(args, flag, capsys):
    from sitl.cli import main

    assert main(["--drones", "1", *args] if "--drones" not in args else args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("clipswarm sitl: ") and flag in err[0], err


def test_sitl_bad_files_refused_with_one_line(tmp_path, capsys):
    from sitl.cli import main

    binary = tmp_path / "faults.bin"
    binary.write_bytes(b"\xff\xfe\x00\x01\n" * 10)
    homes = tmp_path / "homes.json"
    homes.write_text('{"homes": [[0, 0]], "origin": {"lat_deg": 999, "lon_deg": 0}}')
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    nan_home = tmp_path / "nan.json"
    nan_home.write_text('[[NaN, 0]]')
    for args, says in ((["--faults", str(tmp_path)], "not a regular file"), (["--faults", str(binary)], "not UTF-8"),
                       (["--homes", str(homes)], "latitude 999"), (["--homes", str(deep)], "not JSON"),
                       (["--homes", str(nan_home)], "home 0 must be finite"),
                       (["--homes", str(tmp_path)], "cannot read")):
        assert main(["--drones", "1", *args]) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], (args, err)
