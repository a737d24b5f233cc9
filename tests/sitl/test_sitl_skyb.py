"""The vehicle-side .skyb reader (sitl/skyb.py): files built from the format description, and the files our
exporter (shows/skyb.py) writes, played back against the show they came from."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sitl.errors import ShowFileError
from sitl.skyb import (
    BLOCK_COMMENT,
    BLOCK_LIGHT_PROGRAM,
    BLOCK_TRAJECTORY,
    LightPlayer,
    ap_crc32,
    parse_skyb,
    trajectory_stats,
    travel_time_s,
)
from tests.sitl import skybfactory as sf

EXAMPLES = Path(__file__).resolve().parents[2] / "shows" / "examples"


def _bezier(pts: list[float], u: float) -> float:
    n = len(pts) - 1
    return sum(math.comb(n, k) * (1 - u) ** (n - k) * u ** k * p for k, p in enumerate(pts))


def test_ap_crc32_is_ardupilots():
    # ArduPilot's crc_crc32(0, "123456789"): the reflected CRC-32 without its pre- and post-inversion
    assert ap_crc32(b"123456789") == 0x2DFD2D88
    assert ap_crc32(b"") == 0


def test_trajectory_segments_played_as_libskybrush_plays_them():
    # rise 0 -> 3 m linearly in 2 s, a cubic move 2 m east-ish in 4 s, then hold
    start = (1000.0, -500.0, 0.0)
    segs = [
        (2000, [], [], [3000.0]),
        (4000, [1500.0, 2500.0, 3000.0], [], [3000.0, 3500.0, 3000.0]),
        (1000, [], [], []),
    ]
    f = parse_skyb(sf.skyb_file([(BLOCK_COMMENT, b"hello"), (BLOCK_TRAJECTORY, sf.trajectory_block(start, segs, 2))]))
    assert f.version == 2 and f.crc_checked and f.light_program is None
    tr = f.trajectory
    assert tr is not None and tr.scale == 2 and tr.start_mm == start and len(tr.segments) == 3
    assert tr.duration_s == pytest.approx(7.0)
    assert tr.position_mm(-5.0) == pytest.approx(start)  # before the start: the start point
    assert tr.position_mm(1.0) == pytest.approx((1000.0, -500.0, 1500.0))
    assert tr.velocity_mm_s(1.0) == pytest.approx((0.0, 0.0, 1500.0))
    # a boundary time belongs to the earlier segment: its end velocity, not the next one's start velocity
    assert tr.velocity_mm_s(2.0) == pytest.approx((0.0, 0.0, 1500.0))
    u = 0.3
    t = 2.0 + 4.0 * u
    xs, zs = [1000.0, 1500.0, 2500.0, 3000.0], [3000.0, 3000.0, 3500.0, 3000.0]
    assert tr.position_mm(t) == pytest.approx((_bezier(xs, u), -500.0, _bezier(zs, u)))
    dx = [3 * (xs[i + 1] - xs[i]) for i in range(3)]
    assert tr.velocity_mm_s(t)[0] == pytest.approx(_bezier(dx, u) / 4.0)
    ddx = [2 * (dx[i + 1] - dx[i]) for i in range(2)]
    assert tr.acceleration_mm_s2(t)[0] == pytest.approx(_bezier(ddx, u) / 16.0)
    assert tr.position_mm(100.0) == pytest.approx((3000.0, -500.0, 3000.0))  # after the end: held
    assert tr.velocity_mm_s(100.0) == (0.0, 0.0, 0.0)


def test_bad_files_are_refused_with_a_reason():
    good = sf.skyb_file([(BLOCK_TRAJECTORY, sf.trajectory_block((0, 0, 0), [(1000, [], [], [1000.0])]))])
    parse_skyb(good)
    assert parse_skyb(sf.skyb_file([(BLOCK_TRAJECTORY, sf.trajectory_block((0, 0, 0), []))], version=1)).version == 1
    bad = bytearray(good)
    bad[-1] ^= 0x01
    with pytest.raises(ShowFileError, match="CRC32 mismatch"):
        parse_skyb(bytes(bad))
    with pytest.raises(ShowFileError, match="no 'skyb' header"):
        parse_skyb(b"SKYB\x02\x00")
    with pytest.raises(ShowFileError, match="version 3"):
        parse_skyb(b"skyb\x03")
    with pytest.raises(ShowFileError, match="needs 10 bytes"):
        parse_skyb(b"skyb\x02\x00" + bytes([1, 10, 0]) + b"abc")
    truncated = sf.skyb_file([(BLOCK_TRAJECTORY, sf.trajectory_block((0, 0, 0), [(1000, [], [], [1000.0])])[:-1])],
                             crc=False)
    with pytest.raises(ShowFileError, match="segment 0"):
        parse_skyb(truncated)


def test_light_bytecode_timing_as_libskybrush():
    red, green, blue = (255, 0, 0), (0, 255, 0), (0, 0, 255)
    code = (sf.set_color(red, 50) + sf.fade(green, 50) + sf.loop(2, sf.set_color(blue, 5) + sf.set_color(red, 5))
            + sf.wait_until(500) + sf.set_color((9, 9, 9), 0) + sf.END)
    p = LightPlayer(code)
    assert p.color_at(0) == red and p.color_at(999) == red
    assert p.color_at(1000) == red  # the fade starts from red at 1.0 s ...
    assert p.color_at(1500) == (127, 127, 0)  # ... linearly, truncated
    assert p.color_at(2000) == green
    # the loop's bookkeeping commands take 1 ms of the player's clock each (libskybrush's player does the same)
    assert p.color_at(2000 + 1 + 50) == blue and p.color_at(2001 + 100 + 5) == red
    assert p.color_at(2001 + 200 + 5) == blue  # second iteration
    assert p.color_at(2500) == red
    assert p.color_at(9999) == red and p.color_at(10000) == (9, 9, 9)  # WAIT_UNTIL 10 s (absolute) ...
    assert p.color_at(60000) == (9, 9, 9)  # ... then END: the last colour holds
    assert p.color_at(1500) == (127, 127, 0)  # seeking back rewinds
    assert LightPlayer(b"").color_at(5000) == (0, 0, 0)


def test_takeoff_and_landing_times_as_the_firmware_derives_them():
    assert travel_time_s(2500, 2500, 1000) == pytest.approx(2 * math.sqrt(2.5))  # never at full speed
    assert travel_time_s(10000, 2000, 1000) == pytest.approx(2 * 2 + 6000 / 2000)
    # wait 5 s on the ground, rise 10 m in 10 s, move 20 m east in 10 s, descend 10 m in 10 s
    segs = [(5000, [], [], []), (10000, [], [], [10000.0]), (10000, [20000.0], [], []), (10000, [], [], [0.0])]
    tr = parse_skyb(sf.skyb_file([(BLOCK_TRAJECTORY, sf.trajectory_block((0, 0, 0), segs, 1))])).trajectory
    assert tr is not None
    st = trajectory_stats(tr, 2500.0, 2500.0, 1000.0)
    # 2.5 m above the start at 7.5 s, minus the climb time of 2.5 m at 2.5 m/s, 1 m/s^2
    assert st.takeoff_time_s == pytest.approx(7.5 - 2 * math.sqrt(2.5), abs=1e-6)
    # the final vertical descent of 10 m: land when 2.5 m are left, 7.5 s into it
    assert st.landing_time_s == pytest.approx(25.0 + 7.5, abs=1e-6)
    assert st.duration_s == pytest.approx(35.0) and st.start_to_end_xy_mm == pytest.approx(20000.0)
    never = parse_skyb(sf.skyb_file([(BLOCK_TRAJECTORY, sf.trajectory_block((0, 0, 0), [(1000, [], [], [1000.0])]))]))
    assert never.trajectory is not None and trajectory_stats(never.trajectory, 2500, 2500, 1000).takeoff_time_s == math.inf


def test_our_exporters_files_play_back_the_show():
    from shows.io import read_show
    from shows.skyb import encode_drone

    show = read_show(EXAMPLES / "demo_5.json")
    for i in (0, 3):
        f = parse_skyb(encode_drone(show, i))
        assert f.crc_checked and f.trajectory is not None and f.light_program is not None
        drone = show.drones[i]
        t = np.linspace(0.0, show.duration_s, 700)
        want, _, _ = drone.trajectory.sample(t)
        got = np.array([f.trajectory.position_mm(float(x)) for x in t]) / 1000.0
        assert np.abs(got - want).max() < 0.005  # mm steps of the file
        player = LightPlayer(f.light_program)
        ticks = np.arange(0.0, show.duration_s, 0.02)
        want_rgb = drone.lights.sample(ticks)
        got_rgb = np.array([player.color_at(int(round(x * 1000))) for x in ticks])
        assert np.abs(got_rgb.astype(int) - want_rgb.astype(int)).max() <= 2
    st = trajectory_stats(parse_skyb(encode_drone(show, 0)).trajectory, 2500, 2500, 1000)  # type: ignore[arg-type]
    assert st.takeoff_time_s < 3.0 and st.takeoff_time_s < st.landing_time_s <= show.duration_s  # the firmware clips at 0
    assert parse_skyb(encode_drone(show, 0)).block(BLOCK_LIGHT_PROGRAM) is not None
