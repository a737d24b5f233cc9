"""Show files: JSON (de)serialisation with strict validation, and atomic writes.

The reader rejects unknown formats and versions and every malformed field (missing, wrong type,
NaN/infinite, non-increasing times, wrong drone counts) with a :class:`ShowFileError` whose one-line
message names the field, e.g. ``drones[3].trajectory.t_s: times must be strictly increasing (index 5)``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ShowFileError, UnsupportedVersionError
from .model import (
    FORMAT_ID,
    FORMAT_VERSION,
    SUPPORTED_VERSIONS,
    Drone,
    Formation,
    Frame,
    LightProgram,
    SafetyEnvelope,
    Show,
    Trajectory,
)

#: Units and frame description written into (and required in) every version-1 file.
UNITS_V1 = {"length": "m", "time": "s", "velocity": "m/s", "colour": "rgb8"}
FRAME_TYPE_V1 = "ENU"
FRAME_AXES_V1 = "x east, y north, z up; metres from the origin on the ground"
INTERPOLATION_V1 = "cubic-hermite"


# ----------------------------------------------------------------------------- writing


def _floats(a: np.ndarray) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def show_to_dict(show: Show) -> dict[str, Any]:
    """The JSON-ready dict of a show (the current format version)."""
    fr = show.frame
    origin = None
    if fr.origin_lat_deg is not None:
        origin = {"lat_deg": fr.origin_lat_deg, "lon_deg": fr.origin_lon_deg, "alt_m": fr.origin_alt_m}
    return {
        "format": FORMAT_ID,
        "version": FORMAT_VERSION,
        "title": show.title,
        "units": dict(UNITS_V1),
        "frame": {"type": FRAME_TYPE_V1, "axes": FRAME_AXES_V1, "origin": origin, "heading_deg": fr.heading_deg},
        "safety": {k: float(v) for k, v in vars(show.safety).items()},
        "duration_s": show.duration_s,
        "drone_count": show.drone_count,
        "meta": show.meta,
        "formations": [
            {
                "word": f.word,
                "prompt": f.prompt,
                "colour": f.colour,
                "colour_rgb": [int(c) for c in f.colour_rgb],
                "scorer": f.scorer,
                "score": float(f.score),
                "t_start_s": float(f.t_start_s),
                "t_end_s": float(f.t_end_s),
                "contour": _floats(f.contour),
            }
            for f in show.formations
        ],
        "drones": [
            {
                "id": d.id,
                "home_m": [float(x) for x in d.home_m],
                "trajectory": {
                    "interpolation": INTERPOLATION_V1,
                    "t_s": _floats(d.trajectory.t_s),
                    "pos_m": _floats(d.trajectory.pos_m),
                    "vel_m_s": _floats(d.trajectory.vel_m_s),
                },
                "lights": {
                    "t_s": _floats(d.lights.t_s),
                    "rgb": d.lights.rgb.astype(int).tolist(),
                    "fade": d.lights.fade.astype(bool).tolist(),
                },
            }
            for d in show.drones
        ],
    }


def show_to_json(show: Show) -> str:
    """The show file text: one top-level key, formation or drone per line (diff-friendly, compact)."""
    d = show_to_dict(show)
    dumps = lambda v: json.dumps(v, separators=(",", ":"), allow_nan=False)  # noqa: E731
    lines = []
    for key, value in d.items():
        if key in ("formations", "drones"):
            inner = ",\n".join("  " + dumps(item) for item in value)
            lines.append(f'"{key}":[\n{inner}\n]' if value else f'"{key}":[]')
        else:
            lines.append(f"{json.dumps(key)}:{dumps(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write bytes to path via a temp file in the same folder and a rename (never half-written)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual permissions
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_show(show: Show, path: str | Path) -> None:
    """Write the show file atomically (validating it first by reading its own dict back)."""
    text = show_to_json(show)
    show_from_dict(json.loads(text))  # never write a file our reader would reject
    write_atomic(path, text.encode("utf-8"))


# ----------------------------------------------------------------------------- reading


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def read_show(path: str | Path) -> Show:
    """Read and validate a show file; raises ShowFileError naming the bad field."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ShowFileError(str(path), "no such file") from None
    except UnicodeDecodeError:
        raise ShowFileError(str(path), "not UTF-8 text") from None
    return show_from_json(text)


def show_from_json(text: str) -> Show:
    """Parse and validate show-file text."""
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:  # JSONDecodeError is a ValueError
        raise ShowFileError("file", f"not valid JSON ({exc})") from None
    return show_from_dict(data)


def _get(d: Any, key: str, where: str, kind: type | tuple[type, ...]) -> Any:
    if not isinstance(d, dict):
        raise ShowFileError(where, "must be an object")
    name = f"{where}.{key}" if where else key
    if key not in d:
        raise ShowFileError(name, "missing")
    v = d[key]
    if kind is float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ShowFileError(name, f"must be a number, got {type(v).__name__}")
        if not math.isfinite(v):
            raise ShowFileError(name, "must be finite")
        return float(v)
    if kind is int and (isinstance(v, bool) or not isinstance(v, int)):
        raise ShowFileError(name, f"must be an integer, got {type(v).__name__}")
    if not isinstance(v, kind):
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise ShowFileError(name, f"must be {names}, got {type(v).__name__}")
    return v


def _array(v: Any, name: str, cols: int | None, dtype: type = np.float64) -> np.ndarray:
    if not isinstance(v, list):
        raise ShowFileError(name, "must be an array")
    for i, row in enumerate(v):
        items = row if cols is not None else [row]
        if cols is not None and (not isinstance(row, list) or len(row) != cols):
            raise ShowFileError(f"{name}[{i}]", f"must be an array of {cols} numbers")
        for x in items:
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise ShowFileError(f"{name}[{i}]", "must hold finite numbers")
            if dtype is int and not isinstance(x, int):
                raise ShowFileError(f"{name}[{i}]", "must hold integers")
    a = np.asarray(v, dtype=dtype)
    return a.reshape(-1, cols) if cols is not None else a.reshape(-1)


def _times(v: Any, name: str) -> np.ndarray:
    t = _array(v, name, None)
    if len(t) == 0:
        raise ShowFileError(name, "needs at least one time")
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if len(bad):
        raise ShowFileError(name, f"times must be strictly increasing (index {int(bad[0]) + 1})")
    if t[0] < 0:
        raise ShowFileError(name, "times must be >= 0")
    return t


def _frame(d: Any) -> Frame:
    fr = _get(d, "frame", "", dict)
    if _get(fr, "type", "frame", str) != FRAME_TYPE_V1:
        raise ShowFileError("frame.type", f"must be {FRAME_TYPE_V1!r}, got {fr['type']!r}")
    heading = _get(fr, "heading_deg", "frame", float)
    origin = _get(fr, "origin", "frame", (dict, type(None)))
    if origin is None:
        return Frame(heading_deg=heading)
    return Frame(
        origin_lat_deg=_get(origin, "lat_deg", "frame.origin", float),
        origin_lon_deg=_get(origin, "lon_deg", "frame.origin", float),
        origin_alt_m=_get(origin, "alt_m", "frame.origin", float),
        heading_deg=heading,
    )


def _safety(d: Any) -> SafetyEnvelope:
    sd = _get(d, "safety", "", dict)
    values = {}
    for key in vars(SafetyEnvelope()):
        v = _get(sd, key, "safety", float)
        if v < 0:
            raise ShowFileError(f"safety.{key}", "must be >= 0")
        values[key] = v
    return SafetyEnvelope(**values)


def _formation(fd: Any, where: str, n: int) -> Formation:
    rgb = _array(_get(fd, "colour_rgb", where, list), f"{where}.colour_rgb", None, int)
    if len(rgb) != 3 or rgb.min() < 0 or rgb.max() > 255:
        raise ShowFileError(f"{where}.colour_rgb", "must be 3 integers in 0..255")
    contour = _array(_get(fd, "contour", where, list), f"{where}.contour", 2)
    if len(contour) != n:
        raise ShowFileError(f"{where}.contour", f"has {len(contour)} points, the show has {n} drones")
    t0, t1 = _get(fd, "t_start_s", where, float), _get(fd, "t_end_s", where, float)
    if t1 < t0:
        raise ShowFileError(f"{where}.t_end_s", "must be >= t_start_s")
    return Formation(
        word=_get(fd, "word", where, str),
        prompt=_get(fd, "prompt", where, str),
        colour=_get(fd, "colour", where, str),
        colour_rgb=(int(rgb[0]), int(rgb[1]), int(rgb[2])),
        scorer=_get(fd, "scorer", where, str),
        score=_get(fd, "score", where, float),
        contour=contour,
        t_start_s=t0,
        t_end_s=t1,
    )


def _drone(dd: Any, where: str, index: int) -> Drone:
    did = _get(dd, "id", where, int)
    if did != index:
        raise ShowFileError(f"{where}.id", f"must be {index} (drones are listed in id order)")
    home = _array(_get(dd, "home_m", where, list), f"{where}.home_m", None)
    if len(home) != 3:
        raise ShowFileError(f"{where}.home_m", "must be 3 numbers")
    tw = f"{where}.trajectory"
    td = _get(dd, "trajectory", where, dict)
    if _get(td, "interpolation", tw, str) != INTERPOLATION_V1:
        raise ShowFileError(f"{tw}.interpolation", f"must be {INTERPOLATION_V1!r}")
    t = _times(_get(td, "t_s", tw, list), f"{tw}.t_s")
    pos = _array(_get(td, "pos_m", tw, list), f"{tw}.pos_m", 3)
    vel = _array(_get(td, "vel_m_s", tw, list), f"{tw}.vel_m_s", 3)
    for name, a in (("pos_m", pos), ("vel_m_s", vel)):
        if len(a) != len(t):
            raise ShowFileError(f"{tw}.{name}", f"has {len(a)} rows, t_s has {len(t)}")
    lw = f"{where}.lights"
    ld = _get(dd, "lights", where, dict)
    lt = _times(_get(ld, "t_s", lw, list), f"{lw}.t_s")
    rgb = _array(_get(ld, "rgb", lw, list), f"{lw}.rgb", 3, int)
    if len(rgb) != len(lt):
        raise ShowFileError(f"{lw}.rgb", f"has {len(rgb)} rows, t_s has {len(lt)}")
    if rgb.min() < 0 or rgb.max() > 255:
        raise ShowFileError(f"{lw}.rgb", "values must be in 0..255")
    fade = _get(ld, "fade", lw, list)
    if len(fade) != len(lt) or not all(isinstance(x, bool) for x in fade):
        raise ShowFileError(f"{lw}.fade", f"must be {len(lt)} booleans")
    return Drone(
        id=did,
        home_m=(float(home[0]), float(home[1]), float(home[2])),
        trajectory=Trajectory(t, pos, vel),
        lights=LightProgram(lt, rgb, np.asarray(fade, dtype=bool)),
    )


def show_from_dict(d: Any) -> Show:
    """Validate a show dict (as parsed from JSON) and build the Show."""
    if not isinstance(d, dict):
        raise ShowFileError("file", "top level must be a JSON object")
    fmt = _get(d, "format", "", str)
    if fmt != FORMAT_ID:
        raise UnsupportedVersionError("format", f"unknown format {fmt!r} (expected {FORMAT_ID!r})")
    version = _get(d, "version", "", int)
    if version not in SUPPORTED_VERSIONS:
        raise UnsupportedVersionError(
            "version", f"unsupported version {version} (this reader knows {list(SUPPORTED_VERSIONS)})"
        )
    units = _get(d, "units", "", dict)
    if units != UNITS_V1:
        raise ShowFileError("units", f"must be {UNITS_V1}")
    frame = _frame(d)
    safety = _safety(d)
    title = _get(d, "title", "", str)
    meta = _get(d, "meta", "", dict)
    n = _get(d, "drone_count", "", int)
    drones_raw = _get(d, "drones", "", list)
    if n < 1:
        raise ShowFileError("drone_count", "must be >= 1")
    if len(drones_raw) != n:
        raise ShowFileError("drones", f"lists {len(drones_raw)} drones, drone_count says {n}")
    drones = tuple(_drone(dd, f"drones[{i}]", i) for i, dd in enumerate(drones_raw))
    formations = tuple(
        _formation(fd, f"formations[{i}]", n) for i, fd in enumerate(_get(d, "formations", "", list))
    )
    show = Show(drones=drones, formations=formations, safety=safety, frame=frame, title=title, meta=meta)
    duration = _get(d, "duration_s", "", float)
    if abs(duration - show.duration_s) > 1e-9 * max(1.0, duration):
        raise ShowFileError("duration_s", f"is {duration}, the keyframes end at {show.duration_s}")
    return show
