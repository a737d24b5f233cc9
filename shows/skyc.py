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
from .model import Show
from .skybrush import TICK_S, decode_light_program, encode_light_program, orientation_deg, trajectory_points

__all__ = ["TICK_S", "decode_light_program", "encode_light_program", "read_skyc_json", "sample_skyc_trajectory",
           "skyc_bytes", "skyc_show_json", "skyc_warnings", "trajectory_points"]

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
    location: dict[str, Any] = {"orientation": orientation_deg(fr)}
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
                f"({orientation_deg(show.frame):g} deg, the bearing of X) but no location; "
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
