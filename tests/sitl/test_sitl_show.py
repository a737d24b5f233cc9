"""Skybrush's drone-show mode (custom mode 127) in the SITL, end to end over real UDP: the show file in the
vehicle's file store, MAV_CMD_USER_1 (reload) and USER_2 (origin), a DATA16 start packet as skybrush-server
sends it, the start-time wait, takeoff, the trajectory, the lights, landing and disarm, and the DATA16 status
packets decoded as skybrush-server decodes them. The world runs in lock step with a fixed GPS clock."""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.config import SimConfig
from sitl.faults import Fault
from sitl.geo import ne_to_latlon
from sitl.world import World
from tests.sitl import skybfactory as sf
from tests.sitl.conftest import Gcs, fly

EXAMPLES = Path(__file__).resolve().parents[2] / "shows" / "examples"
#: the vehicles' GPS clock: UNIX time at simulated time 0 (2027-01-15, a Friday: mid-week)
EPOCH = 1_800_000_000.0
WEEK_S = 604800


def gps_tow_s(unix_s: float) -> float:
    """GPS time of week of a UNIX time (GPS = UTC + 18 s since 2017; GPS epoch 1980-01-06)."""
    return (unix_s - 315964800 + 18) % WEEK_S


def unix_of_tow(tow_s: int, near_unix_s: float) -> float:
    """The UNIX time of a GPS time of week, in the week of ``near_unix_s``."""
    week = (near_unix_s - 315964800 + 18) // WEEK_S
    return week * WEEK_S + tow_s + 315964800 - 18


def start_packet(gcs: Gcs, start_tow_s: int | None, auth: int, keep_time: bool = False) -> None:
    """skybrush-server's start-config packet: DATA16 type 0x5C, payload 0x01 + '<iBiH' (GPS time of week or
    -2^31 to clear or 2^31-1 to keep, the authorisation scope, ms until the start, the ms of the start)."""
    if keep_time:
        start, countdown = 0x7FFFFFFF, 0x7FFFFFFF
    elif start_tow_s is None:
        start, countdown = -0x80000000, -0x80000000
    else:
        start, countdown = start_tow_s, 10000
    payload = bytes([1]) + struct.pack("<iBiH", start, auth, countdown, 0)
    gcs.mav.data16_send(0x5C, len(payload), payload.ljust(16, b"\0"))


def decode_status(m: Any) -> dict[str, Any]:
    """DATA16 type 0x5B as skybrush-server's DroneShowStatus.from_bytes reads it."""
    data = bytes(m.data[: m.len]).ljust(14, b"\0")
    start, light, flags, flags2, gps, flags3, elapsed, rtcm1, rtcm2 = struct.unpack("<IHBBBBhBB", data[:14])
    return {
        "start_time_msec": None if start == 0xFFFFFFFF else (start & 0xFFFFF) * 1000 + (start >> 20),
        "light": light, "elapsed_s": elapsed, "stage": flags2 & 0x0F, "scope": (flags3 & 0x0C) >> 2,
        "has_show": bool(flags & 0x80), "has_start": bool(flags & 0x40), "has_origin": bool(flags & 0x20),
        "has_orientation": bool(flags & 0x10), "authorized": bool(flags & 0x04),
        "misplaced": bool(flags2 & 0x80), "far_from_expected": bool(flags3 & 0x80),
        "gps_fix": gps & 0x07, "satellites": gps >> 3, "rtcm": (rtcm1, rtcm2),
    }


def param_set(gcs: Gcs, name: str, value: float) -> None:
    """PARAM_SET (REAL32, as ArduPilot's parameters travel)."""
    gcs.mav.param_set_send(1, 1, name.encode("ascii"), float(value), mavlink.MAV_PARAM_TYPE_REAL32)


def acks(gcs: Gcs, cmd: int) -> list[int]:
    """COMMAND_ACK results for one command, in order."""
    return [m.result for m in gcs.of_type("COMMAND_ACK") if m.command == cmd]


class Rig:
    """One vehicle in a lock-step world with a fixed GPS clock, a GCS on UDP, and helpers."""

    def __init__(self, world: World, gcs: Gcs) -> None:
        self.world, self.gcs = world, gcs
        self.v = world.vehicles[1]

    def unix_s(self) -> float:
        return EPOCH + self.world.time_s

    def fly(self, seconds: float, each: Callable[[], None] | None = None, chunk_s: float = 0.1) -> None:
        fly(self.world, self.gcs, seconds, each, chunk_s)

    def statuses(self) -> list[dict[str, Any]]:
        return [decode_status(m) for m in self.gcs.of_type("DATA16") if m.type == 0x5B]

    def upload_and_configure(self, data: bytes, home_show_m: tuple[float, float], orientation_deg: float) -> None:
        """File into the store (FTP has its own tests), USER_1 reload, USER_2 origin so that the show's
        takeoff point ``home_show_m`` (east, north of the show origin) is where the vehicle stands."""
        g, v = self.gcs, self.v
        assert v.files.write("/collmot/show.skyb", data) == 0
        g.mav.command_long_send(1, 1, mavlink.MAV_CMD_USER_1, 0, 0, 0, 0, 0, 0, 0, 0)
        lat, lon = ne_to_latlon(v.origin_lat_deg, v.origin_lon_deg, -home_show_m[1], -home_show_m[0])
        g.mav.command_int_send(1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_USER_2, 0, 0, 0, 0, 0,
                               orientation_deg, int(round(lat * 1e7)), int(round(lon * 1e7)), -32768000)
        self.fly(0.3)
        assert acks(g, mavlink.MAV_CMD_USER_1) == [mavlink.MAV_RESULT_ACCEPTED]
        assert acks(g, mavlink.MAV_CMD_USER_2) == [mavlink.MAV_RESULT_ACCEPTED]

    def start_in(self, seconds: int, auth: int = 1) -> float:
        """Schedule the start ``seconds`` (at least) from now at a whole GPS second; its UNIX time."""
        tow = int(math.ceil(gps_tow_s(self.unix_s()))) + seconds
        start_packet(self.gcs, tow, auth)
        return unix_of_tow(tow, self.unix_s())


@pytest.fixture
def rig(world_factory: Callable[..., tuple[World, int]], make_gcs: Callable[..., Gcs]) -> Rig:
    world, port = world_factory(1, sim=SimConfig(gps_epoch_unix_s=EPOCH))
    g = make_gcs(port)
    g.hello()
    g.ask_streams()
    g.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_DATA16, 500000)  # the fork's 2 Hz
    # what a ground station sets for a show (as the stream-mode pre-flight): the GUIDED controller's limits
    for name, value in (("WPNAV_SPEED_DN", 250), ("WPNAV_ACCEL", 300), ("WPNAV_ACCEL_Z", 200),
                        ("PSC_JERK_XY", 10), ("PSC_JERK_Z", 20)):
        param_set(g, name, value)
    fly(world, g, 0.3)
    return Rig(world, g)


def test_a_show_from_our_exporter_is_flown_onboard(rig: Rig):
    from shows.io import read_show
    from shows.skyb import encode_drone
    from shows.skybrush import orientation_deg

    show = read_show(EXAMPLES / "demo_5.json")
    drone = show.drones[0]
    home = (float(drone.home_m[0]), float(drone.home_m[1]))
    rig.upload_and_configure(encode_drone(show, 0), home, orientation_deg(show.frame))
    v, g = rig.v, rig.gcs
    st = rig.statuses()[-1]
    assert st["has_show"] and st["has_origin"] and st["has_orientation"] and not st["has_start"]
    assert st["stage"] == 0 and st["elapsed_s"] == -32768 and st["start_time_msec"] is None
    start_unix = rig.start_in(12)
    rig.fly(1.2)
    # authorised (SHOW_MODE_BOOT 2): the vehicle switches itself to mode 127 and waits
    assert g.last("HEARTBEAT").custom_mode == 127 and v.show.stage.name == "WAIT_FOR_START_TIME"
    st = rig.statuses()[-1]
    assert st["authorized"] and st["scope"] == 1 and st["has_start"] and st["stage"] == 2
    assert st["start_time_msec"] == round(gps_tow_s(start_unix)) * 1000
    events: dict[str, float] = {}
    err: list[float] = []
    rgb_err: list[float] = []

    def each() -> None:
        t = rig.unix_s() - start_unix
        events.setdefault("armed", t) if v.armed else None
        events.setdefault(v.show.stage.name, t)
        if v.show.stage.name == "PERFORMING":
            p, _, _ = drone.trajectory.sample(np.array([t]))
            east, north, up = p[0][0] - home[0], p[0][1] - home[1], p[0][2]
            err.append(math.dist((north, east, -up), v.true_pos_ned_m()))
            want = drone.lights.sample(np.array([t]))[0].astype(float)
            rgb_err.append(float(np.abs(np.asarray(v.led_rgb, dtype=float) - want).max()))

    rig.fly(12.0 + show.duration_s + 8.0, each, chunk_s=0.02)
    takeoff = v.show.takeoff_time_s
    assert events["armed"] == pytest.approx(takeoff - 8.0, abs=0.05)  # motors start 8 s before the takeoff
    assert events["TAKEOFF"] == pytest.approx(takeoff, abs=0.05)
    assert events["PERFORMING"] < takeoff + 6.0
    assert events["LANDING"] == pytest.approx(v.show.landing_time_s, abs=0.05)
    assert "LANDED" in events and not v.armed and v.phase.name == "ON_GROUND" and not v.crashed
    rms = math.sqrt(sum(e * e for e in err) / len(err))
    print(f"demo_5 drone 1 onboard: tracking RMS {rms:.3f} m, max {max(err):.3f} m; light error max {max(rgb_err):.0f}, "
          f"mean {np.mean(rgb_err):.2f} (0-255); armed at {events['armed']:+.2f} s, takeoff {events['TAKEOFF']:+.2f} s")
    assert rms <= 0.5, f"tracking RMS {rms:.3f} m"
    assert max(rgb_err) <= 24 and float(np.mean(rgb_err)) <= 3.0  # the light program, on time
    landed = rig.statuses()[-1]
    assert landed["stage"] == 8 and landed["elapsed_s"] >= show.duration_s
    assert landed["gps_fix"] == 3 and landed["satellites"] == 12 and landed["rtcm"] == (0, 0)
    texts = [m.text for m in g.of_type("STATUSTEXT")]
    assert "Arming motors" in texts and "Disarming motors" in texts
    # every DATA16 at the fork's 2 Hz while it waited and flew
    assert len(rig.statuses()) >= 2 * (12 + show.duration_s)


def test_lights_change_at_the_programmed_times(rig: Rig):
    data, steps = sf.gentle_show()
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    v = rig.v
    start_unix = rig.start_in(11)
    seen: list[tuple[float, tuple[int, int, int]]] = []
    err: list[float] = []
    heading: list[float] = []

    def each() -> None:
        t = rig.unix_s() - start_unix
        if v.show.stage.name in ("TAKEOFF", "PERFORMING") and (not seen or seen[-1][1] != v.led_rgb):
            seen.append((t, v.led_rgb))
        if v.show.stage.name == "PERFORMING" and v.show.trajectory is not None:
            x, y, z = (c / 1000.0 for c in v.show.trajectory.position_mm(t))
            err.append(math.dist((x, -y, -z), v.true_pos_ned_m()))  # orientation 0: x north, y west
            heading.append(v.dyn.state.yaw_rad)

    rig.fly(12.0 + 36.0, each, chunk_s=0.02)
    changes = {c: t for t, c in seen}
    for t_prog, colour in steps[1:5]:  # 3 s (taking off), 8, 14 and 18 s (performing)
        assert colour in changes, f"{colour} never shown (seen {seen})"
        assert abs(changes[colour] - t_prog) <= 0.1, f"{colour} at {changes[colour]:.3f} s, programmed {t_prog} s"
    rms = math.sqrt(sum(e * e for e in err) / len(err))
    late = [changes[c] - t for t, c in steps[1:5]]
    print(f"gentle show: tracking RMS {rms:.3f} m, max {max(err):.3f} m; light changes late by "
          + ", ".join(f"{x * 1000:.0f}" for x in late) + " ms")
    assert rms <= 0.5, f"tracking RMS {rms:.3f} m"
    assert max(heading) - min(heading) < math.radians(3)  # the heading it armed with is held
    assert v.show.stage.name == "LANDED" and not v.armed
    # on the ground after the show, the status light: dim green (SHOW_PRE_LIGHTS 2 halves it)
    assert v.led_rgb == (0, 64, 0)


def test_a_late_authorisation_is_a_missed_start_held_on_the_ground(rig: Rig):
    data, _ = sf.gentle_show()
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    v = rig.v
    start_unix = rig.start_in(3, auth=0)
    rig.fly(0.6)
    assert v.mode == 0 and rig.statuses()[-1]["has_start"]  # not authorised: not even in show mode
    g = rig.gcs
    g.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 127)
    rig.fly(0.3)
    assert v.mode == 127 and v.show.stage.name == "WAIT_FOR_START_TIME"
    rig.fly(start_unix + 7.0 - rig.unix_s())  # the start and the 5 s grace pass without authorisation
    start_packet(g, None, 1, keep_time=True)  # authorised, too late
    rig.fly(3.0)
    assert v.show.stage.name == "LANDED" and not v.armed and not v.is_flying()
    st = rig.statuses()[-1]
    assert st["stage"] == 8 and st["authorized"] and 7 <= st["elapsed_s"] <= 11


def test_a_misplaced_vehicle_never_starts_its_motors(rig: Rig):
    data, _ = sf.gentle_show()
    rig.upload_and_configure(data, (20.0, 0.0), 0.0)  # its takeoff point is 20 m away (SHOW_TAKEOFF_ERR 3 m)
    v = rig.v
    start_unix = rig.start_in(10)
    armed = []
    rig.fly(start_unix + 7.0 - rig.unix_s(), lambda: armed.append(v.armed))
    assert not any(armed)
    assert v.show.stage.name == "ERROR" and rig.statuses()[-1]["stage"] == 9
    assert any(s["misplaced"] for s in rig.statuses())  # skybrush-server: IS_MISPLACED_BEFORE_TAKEOFF
    assert "Failed to start motors, giving up" in [m.text for m in rig.gcs.of_type("STATUSTEXT")]


def test_withdrawn_authorisation_stops_the_motors(rig: Rig):
    data, _ = sf.gentle_show()
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    v = rig.v
    start_unix = rig.start_in(12)
    rig.fly(start_unix - 5.0 - rig.unix_s())
    assert v.armed and not v.is_flying()  # armed 8 s before the takeoff
    start_packet(rig.gcs, None, 0, keep_time=True)  # revoked
    rig.fly(0.2)
    assert not v.armed and v.show.stage.name == "WAIT_FOR_START_TIME"
    rig.fly(start_unix + 8.0 - rig.unix_s())
    assert not v.armed and not v.is_flying() and v.show.stage.name == "LANDED"


def test_a_lost_link_mid_show_leaves_it_flying_its_show(rig: Rig):
    data, _ = sf.gentle_show()
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    v, w = rig.v, rig.world
    start_unix = rig.start_in(10)
    rig.fly(start_unix + 6.0 - rig.unix_s())
    assert v.show.stage.name == "PERFORMING"
    w.inject(Fault("link_loss", sysid=1, duration_s=12.0))
    stages: set[str] = set()
    err: list[float] = []

    def each() -> None:
        stages.add(v.show.stage.name)
        if v.show.stage.name == "PERFORMING" and v.show.trajectory is not None:
            t = rig.unix_s() - start_unix
            x, y, z = (c / 1000.0 for c in v.show.trajectory.position_mm(t))
            err.append(math.dist((x, -y, -z), v.true_pos_ned_m()))

    n_before = len(rig.statuses())
    rig.fly(11.5, each)
    assert stages == {"PERFORMING"} and v.mode == 127 and len(rig.statuses()) == n_before  # nothing heard
    assert max(err) < 1.0
    rig.fly(14.0)
    assert v.show.stage.name == "LANDED" and not v.armed
    assert len(rig.statuses()) > n_before  # the link is back: it reports again


def test_reload_and_clear_are_refused_while_armed(rig: Rig):
    data, _ = sf.gentle_show()
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    g, v = rig.gcs, rig.v
    start_unix = rig.start_in(12)
    rig.fly(start_unix - 6.0 - rig.unix_s())
    assert v.armed
    g.mav.command_long_send(1, 1, mavlink.MAV_CMD_USER_1, 0, 1, 0, 0, 0, 0, 0, 0)
    rig.fly(0.2)
    assert acks(g, mavlink.MAV_CMD_USER_1)[-1] == mavlink.MAV_RESULT_FAILED and v.show.loaded()
    start_packet(g, None, 0)  # revoke and clear the start time: it disarms
    rig.fly(0.3)
    assert not v.armed
    g.mav.command_long_send(1, 1, mavlink.MAV_CMD_USER_1, 0, 1, 0, 0, 0, 0, 0, 0)  # clear
    g.mav.command_long_send(1, 1, mavlink.MAV_CMD_USER_1, 0, 7, 0, 0, 0, 0, 0, 0)  # no such code
    rig.fly(0.6)
    assert acks(g, mavlink.MAV_CMD_USER_1)[-2:] == [mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_UNSUPPORTED]
    assert v.files.read("/collmot/show.skyb") is None and not v.show.loaded()
    assert not rig.statuses()[-1]["has_show"]
    v.files.write("/collmot/show.skyb", b"skyb\x02\x01garbage")
    g.mav.command_long_send(1, 1, mavlink.MAV_CMD_USER_1, 0, 0, 0, 0, 0, 0, 0, 0)
    rig.fly(0.2)
    assert acks(g, mavlink.MAV_CMD_USER_1)[-1] == mavlink.MAV_RESULT_FAILED


def test_parameters_are_the_fallback_for_origin_start_and_authorisation(rig: Rig):
    data, _ = sf.gentle_show()
    g, v = rig.gcs, rig.v
    assert v.files.write("/collmot/show.skyb", data) == 0
    g.mav.command_long_send(1, 1, mavlink.MAV_CMD_USER_1, 0, 0, 0, 0, 0, 0, 0, 0)
    g.mav.param_request_read_send(1, 1, b"SHOW_START_TIME", -1)
    g.mav.param_request_read_send(1, 1, b"SHOW_ORIGIN_AMSL", -1)
    rig.fly(0.3)
    values = {m.param_id: m.param_value for m in g.of_type("PARAM_VALUE")}
    assert values["SHOW_START_TIME"] == -1 and values["SHOW_ORIGIN_AMSL"] == -10000000
    # as skybrush-server's fallback: SHOW_ORIGIN_LAT/LNG (1e-7 deg; a REAL32 keeps ~7 digits, as in ArduPilot)
    param_set(g, "SHOW_ORIGIN_LAT", round(v.origin_lat_deg * 1e7))
    param_set(g, "SHOW_ORIGIN_LNG", round(v.origin_lon_deg * 1e7))
    param_set(g, "SHOW_ORIENTATION", 0)
    tow = int(math.ceil(gps_tow_s(rig.unix_s()))) + 11
    param_set(g, "SHOW_START_TIME", tow)
    param_set(g, "SHOW_START_AUTH", 1)
    rig.fly(0.5)
    assert v.mode == 127 and rig.statuses()[-1]["start_time_msec"] == tow * 1000
    rig.fly(11.0 + 3.0)
    assert v.armed and v.is_flying() and v.show.stage.name in ("TAKEOFF", "PERFORMING")
    param_set(g, "SHOW_START_AUTH", 7)  # refused: 0..3
    rig.fly(0.2)
    assert v.cfg.show.start_auth == 1


def test_fleet_gps_clock_is_the_wall_clock_and_skybrush_streams(tmp_path: Path):
    """``clipswarm sitl --skybrush-streams``: the DATA16 status comes unasked at 2 Hz, as from the fork, and
    vehicles in two worker processes share one GPS clock that reads the wall clock at --speedup 1."""
    import signal
    import time

    from tests.sitl.conftest import free_port
    from tests.sitl.test_sitl_fleet import Run

    base = free_port(2)
    run = Run(tmp_path, "--drones", "2", "--workers", "2", "--base-port", str(base), "--skybrush-streams")
    gcss = [Gcs(base + i) for i in range(2)]
    try:
        run.wait_for(r"2 vehicles on udp")
        for g in gcss:
            g.hello()
        end = time.monotonic() + 2.5
        while time.monotonic() < end:
            for g in gcss:
                g.log.extend(g.drain())
            time.sleep(0.02)
        offsets = []
        for i, g in enumerate(gcss):
            status = [m for m in g.of_type("DATA16") if m.type == 0x5B]
            assert 3 <= len(status) <= 7 and decode_status(status[-1])["stage"] == 0  # 2 Hz for 2.5 s
            assert g.of_type("GLOBAL_POSITION_INT") and not g.of_type("LOCAL_POSITION_NED")
            g.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, target=i + 1)
            sent = time.time()
            while not g.of_type("SYSTEM_TIME") and time.time() < sent + 2.0:
                g.log.extend(g.drain())
                time.sleep(0.005)
            offsets.append(g.last("SYSTEM_TIME").time_unix_usec / 1e6 - sent)
        assert all(abs(o) < 0.3 for o in offsets), offsets  # the GPS clock is the wall clock
        assert abs(offsets[0] - offsets[1]) < 0.1, offsets  # one clock for both workers
    finally:
        for g in gcss:
            g.close()
        assert run.stop(signal.SIGINT) == 0


def test_lights_only_authorisation_plays_the_lights_on_the_ground(rig: Rig):
    data, steps = sf.gentle_show()
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    v = rig.v
    start_unix = rig.start_in(5, auth=3)
    rig.fly(start_unix + 8.5 - rig.unix_s())
    assert v.mode == 127 and v.show.stage.name == "TESTING_LIGHTS" and not v.armed and not v.is_flying()
    # the program's blue (from 8 s), halved by SHOW_PRE_LIGHTS 2 on the ground
    assert v.led_rgb == (0, 0, 127) and rig.statuses()[-1]["scope"] == 3
    start_packet(rig.gcs, None, 0, keep_time=True)  # revoked: initialised again, and the start is long past
    rig.fly(0.5)
    assert v.show.stage.name == "LANDED" and not v.armed


def test_led0_type_mavlink_sends_each_colour_change_as_debug_vect_rgb(rig: Rig):
    """SHOW_LED0_TYPE 1 (DroneShowLED_MAVLink): every change of the light, gamma-corrected
    (SHOW_LED0_GAMMA), goes out once as DEBUG_VECT "rgb" with the boot clock in ms in time_usec."""
    param_set(rig.gcs, "SHOW_LED0_GAMMA", 2.0)
    rig.fly(0.2)
    assert not rig.gcs.of_type("DEBUG_VECT")  # type 0 (the default): no MAVLink light
    param_set(rig.gcs, "SHOW_LED0_TYPE", 1)
    data, _ = sf.gentle_show()
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    v = rig.v
    start_unix = rig.start_in(5, auth=3)
    rig.fly(start_unix + 8.5 - rig.unix_s())
    assert v.show.stage.name == "TESTING_LIGHTS"
    rgb = [m for m in rig.gcs.of_type("DEBUG_VECT") if m.name == "rgb"]
    assert len(rgb) >= 3
    colours = [tuple(round(c * 255) for c in (m.x, m.y, m.z)) for m in rgb]
    assert all(a != b for a, b in zip(colours, colours[1:], strict=False))  # changes only
    assert colours[-1] == (0, 0, round((127 / 255) ** 2 * 255))  # the program's halved blue, gamma 2
    stamps = [m.time_usec for m in rgb]
    assert stamps == sorted(stamps) and abs(stamps[-1] - v.time_s * 1000) < 8500  # milliseconds of boot


def test_mode_127_again_mid_show_changes_nothing(rig: Rig):
    data, _ = sf.gentle_show()
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    v, g = rig.v, rig.gcs
    start_unix = rig.start_in(10)
    rig.fly(start_unix + 8.0 - rig.unix_s())
    assert v.show.stage.name == "PERFORMING"
    g.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 127)  # a GCS's retry
    rig.fly(0.5)
    assert acks(g, mavlink.MAV_CMD_DO_SET_MODE)[-1] == mavlink.MAV_RESULT_ACCEPTED
    assert v.show.stage.name == "PERFORMING"
    g.command(mavlink.MAV_CMD_NAV_LAND)  # the operator's abort: LAND leaves the show
    rig.fly(0.5)
    assert v.mode == 9 and v.show.stage.name == "OFF" and v.phase.name == "LANDING"


def test_random_show_packets_never_break_the_vehicle(rig: Rig):
    """DATA16/32 of both types with random bodies, USER_1/USER_2 with random (also NaN, huge) parameters, and
    LED_CONTROL 42/42 of every length: each is handled without an exception (none counted as malformed),
    and the vehicle goes on answering."""
    import random

    rng = random.Random(7)
    g, v = rig.gcs, rig.v
    ep = rig.world.endpoints[1]
    floats = [0.0, 1.0, -1.0, float("nan"), float("inf"), 1e30, -1e30, 2.0, 90.0, 400.0]
    for _ in range(300):
        kind = rng.randrange(4)
        if kind == 0:
            body = bytes(rng.randrange(256) for _ in range(rng.randrange(17)))
            g.mav.data16_send(rng.choice((0x5C, 0x5B, 0)), rng.randrange(256), body.ljust(16, b"\0"))
        elif kind == 1:
            body = bytes([1]) + bytes(rng.randrange(256) for _ in range(rng.randrange(31)))
            g.mav.data32_send(0x5C, len(body), body.ljust(32, b"\0"))
        elif kind == 2:
            cmd = rng.choice((mavlink.MAV_CMD_USER_1, mavlink.MAV_CMD_USER_2))
            p = [rng.choice(floats) for _ in range(7)]
            if rng.random() < 0.5:
                g.mav.command_long_send(1, 1, cmd, 0, *p)
            else:
                g.mav.command_int_send(1, 1, 0, cmd, 0, 0, p[0], p[1], p[2], p[3], rng.randrange(-2**31, 2**31),
                                       rng.randrange(-2**31, 2**31), p[6])
        else:
            n = rng.randrange(25)
            g.mav.led_control_send(1, 1, 42, 42, n, bytes(rng.randrange(256) for _ in range(24)))
        if rng.random() < 0.2:
            rig.fly(0.02)
    rig.fly(1.0)
    assert ep.counters.bad == 0 and rig.world.failed == {}
    assert not v.armed and not v.is_flying()
    n = len(g.of_type("HEARTBEAT"))
    rig.fly(1.2)
    assert len(g.of_type("HEARTBEAT")) > n


@pytest.mark.parametrize("action, stage", [(0, "LOITER"), (2, "RTL"), (3, "LANDING")])
def test_post_action_at_the_end_of_the_show(rig: Rig, action: int, stage: str):
    data, _ = sf.gentle_show()
    param_set(rig.gcs, "SHOW_POST_ACTION", action)
    rig.upload_and_configure(data, (0.0, 0.0), 0.0)
    v = rig.v
    start_unix = rig.start_in(10)
    rig.fly(start_unix + 25.5 - rig.unix_s())  # the landing time is 24.5 s (2.5 m of the final descent left)
    assert v.show.stage.name == stage and v.is_flying()  # 3: the show does not end over its takeoff point
    if action == 2:
        rig.fly(60.0)
        assert v.show.stage.name == "LANDED" and not v.armed
        assert math.hypot(*v.true_pos_ned_m()[:2]) < 1.0  # RTL brought it home
    if action == 0:
        rig.fly(5.0)
        assert v.show.stage.name == "LOITER" and v.is_flying() and v.led_rgb == (255, 255, 255)
