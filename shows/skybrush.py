"""What Skybrush's formats share: the light program bytecode, the Bézier keypoints of a trajectory and
the orientation of the show frame. Used by the ``.skyc`` exporter (:mod:`shows.skyc`) and the ``.skyb``
exporter (:mod:`shows.skyb`), so a drone's trajectory and lights are the same bytes in both.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import ExportError
from .model import Drone, Frame, LightProgram

#: Skybrush light bytecode opcodes (libskybrush ``src/lights/commands.h``).
CMD_END, CMD_NOP, CMD_SLEEP, CMD_WAIT_UNTIL, CMD_SET_COLOR = 0x00, 0x01, 0x02, 0x03, 0x04
CMD_FADE_TO_COLOR = 0x08
#: Light program time unit.
TICK_S = 0.02


def _varint(n: int) -> bytes:
    if n < 0:
        raise ExportError(f"negative light duration {n}")
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def encode_light_program(lights: LightProgram) -> bytes:
    """Compile timed RGB keyframes to Skybrush light bytecode (times rounded to 20 ms ticks)."""
    ticks = np.round(lights.t_s / TICK_S).astype(np.int64)
    out = bytearray()
    if ticks[0] > 0:
        out += bytes([CMD_SET_COLOR, *[int(c) for c in lights.rgb[0]]]) + _varint(int(ticks[0]))
    out += bytes([CMD_SET_COLOR, *[int(c) for c in lights.rgb[0]]]) + _varint(0)
    for k in range(1, len(ticks)):
        dur = int(ticks[k] - ticks[k - 1])
        rgb = [int(c) for c in lights.rgb[k]]
        if lights.fade[k] and dur > 0:
            out += bytes([CMD_FADE_TO_COLOR, *rgb]) + _varint(dur)
        else:
            if dur > 0:
                out += bytes([CMD_SLEEP]) + _varint(dur)
            out += bytes([CMD_SET_COLOR, *rgb]) + _varint(0)
    out.append(CMD_END)
    return bytes(out)


def decode_light_program(code: bytes) -> list[tuple[float, tuple[int, int, int], bool]]:
    """Decode bytecode written by :func:`encode_light_program` into ``(t_s, rgb, fade)`` keyframes.

    Supports END, NOP, SLEEP, SET_COLOR and FADE_TO_COLOR; anything else raises ExportError.
    """
    pos, tick, frames = 0, 0, []

    def varint() -> int:
        nonlocal pos
        value, shift = 0, 0
        while True:
            byte = code[pos]
            pos += 1
            value |= (byte & 0x7F) << shift
            shift += 7
            if not byte & 0x80:
                return value

    while pos < len(code):
        op = code[pos]
        pos += 1
        if op == CMD_END:
            break
        if op == CMD_NOP:
            continue
        if op == CMD_SLEEP:
            tick += varint()
        elif op in (CMD_SET_COLOR, CMD_FADE_TO_COLOR):
            rgb = (code[pos], code[pos + 1], code[pos + 2])
            pos += 3
            dur = varint()
            if op == CMD_SET_COLOR:
                frames.append((tick * TICK_S, rgb, False))
                tick += dur
            else:
                tick += dur
                frames.append((tick * TICK_S, rgb, True))
        else:
            raise ExportError(f"unsupported light opcode 0x{op:02x} at byte {pos - 1}")
    return frames


def trajectory_points(drone: Drone) -> list[list[Any]]:
    """Skybrush v1 trajectory points ``[t, [x,y,z], [cp1, cp2] or []]`` of one drone."""
    tr = drone.trajectory
    pts: list[list[Any]] = [[float(tr.t_s[0]), tr.pos_m[0].tolist(), []]]
    if len(tr.t_s) > 1:
        cps = tr.bezier_control_points()
        for k in range(1, len(tr.t_s)):
            still = (
                np.array_equal(tr.pos_m[k], tr.pos_m[k - 1])
                and not np.any(tr.vel_m_s[k])
                and not np.any(tr.vel_m_s[k - 1])
            )
            pts.append([float(tr.t_s[k]), tr.pos_m[k].tolist(), [] if still else cps[k - 1].tolist()])
    return pts


def orientation_deg(frame: Frame) -> float:
    """Skybrush's show orientation: the compass bearing of the show frame's X axis (ours points right of
    the audience: heading + 90), in [0, 360) degrees, rounded to 1e-3 (what .skyc writes and what the
    firmware's ``SHOW_ORIENTATION`` / MAV_CMD_USER_2 take)."""
    return round((frame.heading_deg + 90.0) % 360.0, 3)
