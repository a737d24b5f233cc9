"""Test helper: ``.skyb`` files built from the format description (libskybrush), independent of shows/skyb.py.

``trajectory_block(start_mm, segments, scale)``: ``segments`` are (duration_ms, x_pts, y_pts, z_pts) with
the control points after the first (0, 1, 3 or 7 each, millimetres); ``skyb_file(blocks, crc=True)``.
Light program helpers write bytecode: ``set_color(rgb, frames)``, ``fade(rgb, frames)`` ... (20 ms frames).
"""

from __future__ import annotations

import struct

from sitl.skyb import BLOCK_LIGHT_PROGRAM, BLOCK_TRAJECTORY, ap_crc32

_COUNT_BITS = {0: 0, 1: 1, 3: 2, 7: 3}


def trajectory_block(start_mm: tuple[float, float, float], segments: list[tuple], scale: int = 1) -> bytes:
    """Body of a trajectory block (yaw unused: constant 0)."""
    out = bytearray([scale & 0x7F])
    out += struct.pack("<hhhh", *(int(round(v / scale)) for v in start_mm), 0)
    for duration_ms, xs, ys, zs in segments:
        head = _COUNT_BITS[len(xs)] | _COUNT_BITS[len(ys)] << 2 | _COUNT_BITS[len(zs)] << 4
        out += struct.pack("<BH", head, duration_ms)
        for pts in (xs, ys, zs):
            out += b"".join(struct.pack("<h", int(round(v / scale))) for v in pts)
    return bytes(out)


def skyb_file(blocks: list[tuple[int, bytes]], crc: bool = True, version: int = 2) -> bytes:
    """A whole file: header (version 2 with or without the CRC32 feature, or version 1) and blocks."""
    body = b"".join(struct.pack("<BH", kind, len(b)) + b for kind, b in blocks)
    if version == 1:
        return b"skyb\x01" + body
    if not crc:
        return b"skyb\x02\x00" + body
    head = b"skyb\x02\x01"
    value = ap_crc32(head + b"\0\0\0\0" + body)
    return head + struct.pack("<I", value) + body


def varint(n: int) -> bytes:
    """Unsigned LEB128, as the light bytecode's durations."""
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def set_color(rgb: tuple[int, int, int], frames: int) -> bytes:
    """SET_COLOR r g b, then wait ``frames`` x 20 ms."""
    return bytes([0x04, *rgb]) + varint(frames)


def fade(rgb: tuple[int, int, int], frames: int) -> bytes:
    """FADE_TO_COLOR over ``frames`` x 20 ms."""
    return bytes([0x08, *rgb]) + varint(frames)


def sleep(frames: int) -> bytes:
    """SLEEP."""
    return bytes([0x02]) + varint(frames)


def wait_until(frames: int) -> bytes:
    """WAIT_UNTIL an absolute frame."""
    return bytes([0x03]) + varint(frames)


def loop(times: int, body: bytes) -> bytes:
    """LOOP_BEGIN times ... LOOP_END."""
    return bytes([0x0C, times]) + body + bytes([0x0D])


END = b"\x00"


def gentle_show() -> tuple[bytes, list[tuple[float, tuple[int, int, int]]]]:
    """Our own show (Skybrush frame, mm): 1 s on the ground, up 5 m in 5 s, 6 m forward in 8 s, 4 m left in
    8 s, down in 5 s; lights red, green at 3 s, blue at 8 s, white at 14 s, magenta at 18 s, black at 22 s."""
    segs = [(1000, [], [], []), (5000, [], [], [5000.0]),
            (8000, [0.0, 6000.0, 6000.0], [], []), (8000, [], [0.0, 4000.0, 4000.0], []),
            (5000, [], [], [0.0])]
    steps = [(0.0, (255, 0, 0)), (3.0, (0, 255, 0)), (8.0, (0, 0, 255)), (14.0, (255, 255, 255)),
             (18.0, (255, 0, 255)), (22.0, (0, 0, 0))]
    code = b"".join(set_color(c, int(round((t1 - t0) / 0.02)))
                    for (t0, c), (t1, _) in zip(steps, steps[1:] + [(30.0, (0, 0, 0))], strict=True))
    data = skyb_file([(BLOCK_TRAJECTORY, trajectory_block((0.0, 0.0, 0.0), segs, 1)),
                      (BLOCK_LIGHT_PROGRAM, code + END)])
    return data, steps
