"""Vehicle homes from a show file or a plain homes list, read generically (sitl imports none of our packages).

A show file (``docs/shows.md``): ``drones[].id`` / ``drones[].home_m`` = [east, north, 0] metres in
the show frame, ``frame.heading_deg`` = compass bearing of the frame's +y axis, ``frame.origin`` =
optional ``{lat_deg, lon_deg, alt_m}``. A homes file: ``{"homes": [[east, north], ...]}`` or just
``[[east, north], ...]`` (ENU metres; an optional ``origin`` object as in a show).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from sitl.config import Origin
from sitl.errors import ConfigError


def _en_to_ne(east: float, north: float, heading_deg: float) -> tuple[float, float]:
    h = math.radians(heading_deg)
    # show +y points to bearing h, +x to bearing h + 90 deg
    return (-east * math.sin(h) + north * math.cos(h), east * math.cos(h) + north * math.sin(h))


def check_origin(origin: Origin, where: str) -> Origin:
    """``origin`` when it is a place on Earth (latitude -90..90, longitude -180..180, ground altitude
    -500..9000 m AMSL, all finite); else ConfigError naming ``where``."""
    lat, lon, alt = origin.lat_deg, origin.lon_deg, origin.alt_amsl_m
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise ConfigError(f"{where}: latitude {lat!r} is not in -90..90 degrees")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ConfigError(f"{where}: longitude {lon!r} is not in -180..180 degrees")
    if not (math.isfinite(alt) and -500.0 <= alt <= 9000.0):
        raise ConfigError(f"{where}: ground altitude {alt!r} is not in -500..9000 m")
    return origin


def _origin(obj: Any, where: str) -> Origin | None:
    if obj is None:
        return None
    try:
        origin = Origin(float(obj["lat_deg"]), float(obj["lon_deg"]), float(obj.get("alt_m", 0.0)))
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
        raise ConfigError(f"{where}: origin needs lat_deg, lon_deg (and alt_m): {exc}") from exc
    return check_origin(origin, f"{where}: origin")


def read_homes(path: str | Path) -> tuple[list[tuple[float, float]], Origin | None]:
    """Homes as (north, east) metres (index = drone id) and the file's geodetic origin, if any."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read {p}: {exc}") from exc
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ConfigError(f"{p}: not JSON ({type(exc).__name__})") from None
    heading = 0.0
    origin = None
    if isinstance(data, dict) and "drones" in data:
        frame = data.get("frame") or {}
        try:
            heading = float(frame.get("heading_deg") or 0.0)
        except (TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise ConfigError(f"{p}: frame.heading_deg must be a number ({exc})") from exc
        if not math.isfinite(heading):
            raise ConfigError(f"{p}: frame.heading_deg is not finite")
        origin = _origin(frame.get("origin"), str(p))
        drones = data["drones"]
        if not isinstance(drones, list) or not drones:
            raise ConfigError(f"{p}: drones must be a non-empty list")
        try:
            by_id = sorted(drones, key=lambda d: int(d.get("id", 0)))
            raw = [d["home_m"] for d in by_id]
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ConfigError(f"{p}: every drone needs an id and home_m ({exc})") from exc
    elif isinstance(data, dict) and "homes" in data:
        raw = data["homes"]
        origin = _origin(data.get("origin"), str(p))
    elif isinstance(data, list):
        raw = data
    else:
        raise ConfigError(f"{p}: expected a show file (drones[].home_m) or a homes list")
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{p}: homes must be a non-empty list of [east, north]")
    homes = []
    for i, h in enumerate(raw):
        try:
            east, north = float(h[0]), float(h[1])
        except (TypeError, ValueError, IndexError, KeyError, OverflowError) as exc:
            raise ConfigError(f"{p}: home {i} must be [east, north] metres, got {str(h)[:40]}") from exc
        if not (math.isfinite(east) and math.isfinite(north)) or max(abs(east), abs(north)) > 10_000.0:
            raise ConfigError(f"{p}: home {i} must be finite and within 10 km of the origin")
        homes.append(_en_to_ne(east, north, heading))
    return homes, origin
