"""The .skyb export (Skybrush binary show, one per drone), read back with a reader written here from the
format's description (skybrush-server's formats.py, libskybrush's binary.c), not with the exporter's
decoder; the exporter's own decoder is tested for what it refuses. The peers' own code reads these
files in bench/peer_skyb.py."""

from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest

from clipswarm.cli import main
from shows.errors import ExportError, SkybFormatError
from shows.io import show_to_dict, write_show
from shows.model import Drone, LightProgram, Show, Trajectory
from shows.skyb import crc32_ap, decode_trajectory_block, encode_drone, read_skyb, write_skyb_dir
from shows.skybrush import encode_light_program

from .showfactory import golden_show


def _composed_show() -> Show:
    from planner.compose import FormationInput, compose_show
    from planner.compose.synthetic import SHAPE_RGB, synthetic_points

    forms = [FormationInput(w, synthetic_points(w, 9), w, SHAPE_RGB[w]) for w in ("circle", "heart")]
    return compose_show(forms, 9).show


def _crc(data: bytes) -> int:
    """ArduPilot's CRC32, bit by bit: reflected polynomial 0x04C11DB7 (0xEDB88320), init 0, no final xor."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
    return crc


def _parse(data: bytes) -> tuple[dict[int, bytes], int]:
    """Header checked (marker, version 2, CRC32 feature, CRC over the file with its CRC zeroed); blocks."""
    assert data[:4] == b"skyb" and data[4] == 2 and data[5] == 1
    (crc,) = struct.unpack_from("<I", data, 6)
    assert crc == _crc(data[:6] + b"\0\0\0\0" + data[10:])
    blocks, pos, order = {}, 10, []
    while pos < len(data):
        kind, length = struct.unpack_from("<BH", data, pos)
        blocks[kind] = data[pos + 3:pos + 3 + length]
        order.append(kind)
        pos += 3 + length
    assert pos == len(data) and order == [1, 2]
    return blocks, crc


def _play(body: bytes, t_s: np.ndarray) -> tuple[np.ndarray, int, list[int]]:
    """Positions (T, 3) m of a trajectory block at t_s, its scale, and the segment durations (ms)."""
    scale = body[0]
    assert scale & 0x80 == 0 and scale >= 1
    mm = scale / 1000.0
    x, y, z, yaw = struct.unpack_from("<4h", body, 1)
    assert yaw == 0
    cur, pos, t0, segs = [x * mm, y * mm, z * mm], 9, 0, []
    while pos < len(body):
        fmt, dur = struct.unpack_from("<BH", body, pos)
        pos += 3
        assert fmt >> 6 == 0  # no yaw
        axes = []
        for a in range(3):
            n = {0: 0, 1: 1, 2: 3}[(fmt >> (2 * a)) & 3]
            vals = struct.unpack_from(f"<{n}h", body, pos)
            pos += 2 * n
            axes.append([cur[a], *[v * mm for v in vals]])
        segs.append((t0, dur, axes))
        cur = [ax[-1] for ax in axes]
        t0 += dur
    out = np.empty((len(t_s), 3))
    for i, t in enumerate(np.asarray(t_s) * 1000.0):
        p = [segs[0][2][a][0] for a in range(3)] if segs else cur
        for s0, dur, axes in segs:
            if t >= s0 + dur:
                p = [ax[-1] for ax in axes]
            elif t >= s0:
                u = (t - s0) / dur
                p = [sum(math.comb(len(ax) - 1, k) * (1 - u) ** (len(ax) - 1 - k) * u ** k * c
                         for k, c in enumerate(ax)) for ax in axes]
                break
        out[i] = p
    return out, scale, [s[1] for s in segs]


def _speed_max(show: Show) -> float:
    t = np.linspace(0.0, show.duration_s, 2000)
    return float(np.linalg.norm(show.sample_positions(t)[1], axis=2).max())


@pytest.mark.parametrize("make", [golden_show, _composed_show])
def test_each_drone_reads_back_as_the_show(make) -> None:
    show = make()
    t = np.linspace(0.0, show.duration_s + 3.0, 700)
    tol_time_m = 0.0005 * _speed_max(show) + 1e-9  # keyframes on whole ms
    for i, d in enumerate(show.drones):
        blocks, _ = _parse(encode_drone(show, i))
        got, scale, _ = _play(blocks[1], t)
        want, _, _ = d.trajectory.sample(t)
        assert np.abs(got - want).max() <= scale / 1000.0 + tol_time_m
        assert blocks[2] == encode_light_program(d.lights)  # the same bytecode as the .skyc


def test_header_layout_and_checksum_vector() -> None:
    data = encode_drone(golden_show(), 0)
    assert data[:6] == b"skyb\x02\x01"
    assert crc32_ap(b"hello-world") == 0xDA53B3B7 == _crc(b"hello-world")  # libskybrush's own test vector
    assert struct.unpack_from("<I", data, 6)[0] == _crc(data[:6] + bytes(4) + data[10:])


def test_scale_is_the_smallest_that_fits() -> None:
    def one(x_far: float) -> int:
        tr = Trajectory([0.0, 10.0], [[0, 0, 0], [x_far, 0, 10]], [[0, 0, 0], [0, 0, 0]])
        lights = LightProgram([0.0], [[1, 2, 3]], [False])
        show = Show(drones=(Drone(0, (0.0, 0.0, 0.0), tr, lights),))
        blocks, _ = _parse(encode_drone(show, 0))
        got, scale, _ = _play(blocks[1], np.array([10.0]))
        assert abs(got[0, 0] - x_far) <= scale / 1000.0
        return scale

    assert one(32.5) == 1 and one(33.0) == 2 and one(135.0) == 5  # 1 mm, 2 mm, 5 mm steps
    assert one(-4000.0) == 123


def test_long_segments_are_split_and_late_starts_wait() -> None:
    tr = Trajectory([2.5, 150.0], [[0, 0, 5], [30, 0, 5]], [[0, 0, 0], [0, 0, 0]])
    show = Show(drones=(Drone(0, (0.0, 0.0, 0.0), tr, LightProgram([0.0], [[9, 9, 9]], [False])),))
    blocks, _ = _parse(encode_drone(show, 0))
    t = np.linspace(0.0, 155.0, 3101)
    got, scale, durations = _play(blocks[1], t)
    assert durations[0] == 2500 and sum(durations) == 150000 and max(durations) <= 65535 and len(durations) == 4
    assert np.abs(got - tr.sample(t)[0]).max() <= scale / 1000.0 + 1e-9


def test_folder_of_files_one_per_drone(tmp_path: Path) -> None:
    show = _composed_show()
    src = tmp_path / "s.json"
    write_show(show, src)
    out = tmp_path / "skyb"
    assert main(["export", str(src), "--to", "skyb", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(f"Drone {i + 1}.skyb" for i in range(show.drone_count))
    for i in range(show.drone_count):
        assert (out / f"Drone {i + 1}.skyb").read_bytes() == encode_drone(show, i)


def test_bad_input_is_one_line_and_changes_nothing(tmp_path: Path, capsys) -> None:
    good = golden_show()
    out = tmp_path / "skyb"
    write_skyb_dir(good, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    d = good.drones[1]
    close = Trajectory([0.0, 5.0, 5.0004, 9.0], [[0, 0, 0], [0, 0, 5], [0, 0, 5.0001], [0, 0, 6]], np.zeros((4, 3)))
    bad = Show(drones=(good.drones[0], Drone(1, d.home_m, close, d.lights), good.drones[2]))
    src = tmp_path / "bad.json"
    src.write_text(json.dumps(show_to_dict(bad)), encoding="utf-8")  # write_show refuses it: the writer reads back
    assert main(["export", str(src), "--to", "skyb", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    # the reader refuses it before the exporter sees it; the exporter's own check guards shows built in memory
    assert err.count("\n") == 0 and "drones[1].trajectory.t_s" in err and "at least 1 ms apart (index 2)" in err
    with pytest.raises(ExportError, match="drone 2: trajectory keyframes 1 and 2 .*less than 1 ms apart"):
        encode_drone(bad, 1)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # all or nothing
    assert sorted(os.listdir(tmp_path)) == ["bad.json", "skyb"]  # no temp left behind
    far = Trajectory([0.0, 10.0], [[0, 0, 0], [5000.0, 0, 10]], np.zeros((2, 3)))
    with pytest.raises(ExportError, match="drone 1: the trajectory reaches"):
        encode_drone(Show(drones=(Drone(0, (0.0, 0.0, 0.0), far, d.lights),)), 0)
    with pytest.raises(IndexError):
        encode_drone(good, 3)


def test_folder_with_other_files_is_refused(tmp_path: Path, capsys) -> None:
    src = tmp_path / "s.json"
    write_show(golden_show(), src)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me", encoding="utf-8")
    assert main(["export", str(src), "--to", "skyb", "--out", str(out)]) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_decoder_refuses_what_is_malformed() -> None:
    data = encode_drone(golden_show(), 0)
    f = read_skyb(data)
    assert (f.version, f.features, [k for k, _ in f.blocks]) == (2, 1, [1, 2])
    tr = decode_trajectory_block(f.block(1))
    t = np.linspace(0.0, 31.0, 200)
    assert np.abs(tr.sample(t) - golden_show().drones[0].trajectory.sample(t)[0]).max() < 2e-3
    flipped = bytearray(data)
    flipped[20] ^= 1
    with pytest.raises(SkybFormatError, match="CRC32"):
        read_skyb(bytes(flipped))
    with pytest.raises(SkybFormatError, match="marker"):
        read_skyb(b"skyc" + data[4:])
    with pytest.raises(SkybFormatError, match="version 3"):
        read_skyb(data[:4] + b"\x03" + data[5:])
    v1 = b"skyb\x01" + data[10:-5]  # version 1 has no CRC: a cut-short last block is found by its length
    with pytest.raises(SkybFormatError, match="says"):
        read_skyb(v1)
