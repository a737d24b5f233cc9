"""Skybrush ``.skyc`` export (and the readers the tests use to compare it with the show).

A .skyc is a ZIP with ``show.json`` (``"version": 1``) at its root. Each drone carries its home,
a version-1 trajectory (``points: [[t, [x, y, z], [control points]], ...]``, the control points
belonging to the segment that ends at that keypoint: none = constant/linear, two = cubic Bézier)
and a version-1 light program (base64 Skybrush light bytecode, durations in 20 ms ticks).

Frames: our ENU show frame is right-handed with z up, which is what Skybrush expects of its local
frame; its ``orientation`` is the compass bearing of the X axis, so we write heading + 90°.
"""

from __future__ import annotations

import base64
import io
import json
import zipfile
from typing import Any

import numpy as np

from .errors import ExportError
from .model import Drone, LightProgram, Show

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


def skyc_show_json(show: Show) -> dict[str, Any]:
    """The ``show.json`` dict of the .skyc of a show."""
    env = show.safety
    drones = []
    for d in show.drones:
        drones.append({
            "type": "generic",
            "settings": {
                "name": f"Drone {d.id + 1}",
                "home": [float(x) for x in d.home_m],
                "landAt": [float(x) for x in d.trajectory.pos_m[-1]],
                "trajectory": {"version": 1, "points": trajectory_points(d), "takeoffTime": 0.0},
                "lights": {"version": 1, "data": base64.b64encode(encode_light_program(d.lights)).decode("ascii")},
            },
        })
    meta: dict[str, Any] = {"title": show.title or "clipswarm show"}
    segments = show.meta.get("segments_s")
    if isinstance(segments, dict):
        meta["segments"] = {k: list(v) for k, v in segments.items()}
    environment: dict[str, Any] = {"type": "outdoor"}
    fr = show.frame
    # orientation: the compass bearing of the X axis (ours points right of the audience, heading + 90)
    location: dict[str, Any] = {"orientation": round((fr.heading_deg + 90.0) % 360.0, 3)}
    if fr.origin_lat_deg is not None and fr.origin_lon_deg is not None:
        # as Skybrush Studio writes it: [lat x 1e7, lon x 1e7, AMSL in mm], integers
        origin = [int(round(fr.origin_lat_deg * 1e7)), int(round(fr.origin_lon_deg * 1e7))]
        if fr.origin_alt_m is not None:
            origin.append(int(round(fr.origin_alt_m * 1e3)))
        location = {"origin": origin, **location}
    environment["location"] = location
    return {
        "version": 1,
        "meta": meta,
        "environment": environment,
        "settings": {
            "cues": {"version": 1, "items": []},
            "validation": {
                "maxAltitude": env.max_altitude_m,
                "maxVelocityXY": env.max_speed_xy_m_s,
                "maxVelocityZ": env.max_speed_z_m_s,
                "maxAccelerationXY": env.max_accel_m_s2,
                "maxAccelerationZ": env.max_accel_m_s2,
                "minDistance": env.min_distance_m,
                "minNavAltitude": env.min_nav_altitude_m,
            },
        },
        "swarm": {"drones": drones},
    }


def skyc_warnings(show: Show) -> list[str]:
    """What an operator must know before flying the .skyc of a show (one line each)."""
    if show.frame.origin_lat_deg is None:
        return ["the show has no geodetic origin: the .skyc has its orientation "
                f"({(show.frame.heading_deg + 90.0) % 360.0:g} deg, the bearing of X) but no location; "
                "set the show's origin in Skybrush Live before flying"]
    return []


def skyc_bytes(show: Show) -> bytes:
    """The .skyc ZIP archive of a show, as bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("show.json", json.dumps(skyc_show_json(show), separators=(",", ":"), allow_nan=False))
    return buf.getvalue()


def read_skyc_json(data: bytes) -> dict[str, Any]:
    """The ``show.json`` of a .skyc archive (no ``$ref`` resolution: our exporter never writes any)."""
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        doc = json.loads(zf.read("show.json"))
    if doc.get("version") != 1:
        raise ExportError(f"show.json version {doc.get('version')!r} is not 1")
    return doc


def sample_skyc_trajectory(traj: dict[str, Any], t_s: np.ndarray) -> np.ndarray:
    """Evaluate a Skybrush v1 trajectory (Bézier segments) at times t_s: positions (T, 3)."""
    pts = traj["points"]
    times = np.array([p[0] for p in pts], dtype=np.float64) + float(traj.get("takeoffTime", 0.0))
    out = np.empty((len(t_s), 3))
    for n, t in enumerate(np.asarray(t_s, dtype=np.float64)):
        k = int(np.clip(np.searchsorted(times, t, side="right"), 1, len(pts) - 1)) if len(pts) > 1 else 0
        if len(pts) == 1 or t <= times[0]:
            out[n] = pts[0][1]
            continue
        if t >= times[-1]:
            out[n] = pts[-1][1]
            continue
        ctrl = [np.asarray(pts[k - 1][1]), *[np.asarray(c) for c in pts[k][2]], np.asarray(pts[k][1])]
        s = (t - times[k - 1]) / (times[k] - times[k - 1])
        while len(ctrl) > 1:  # de Casteljau
            ctrl = [(1 - s) * a + s * b for a, b in zip(ctrl[:-1], ctrl[1:], strict=True)]
        out[n] = ctrl[0]
    return out
