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


def _origin(obj: Any, where: str) -> Origin | None:
    if obj is None:
        return None
    try:
        return Origin(float(obj["lat_deg"]), float(obj["lon_deg"]), float(obj.get("alt_m", 0.0)))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: origin needs lat_deg, lon_deg (and alt_m): {exc}") from exc


def read_homes(path: str | Path) -> tuple[list[tuple[float, float]], Origin | None]:
    """Homes as (north, east) metres (index = drone id) and the file's geodetic origin, if any."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read {p}: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{p}: not JSON ({exc})") from exc
    heading = 0.0
    origin = None
    if isinstance(data, dict) and "drones" in data:
        frame = data.get("frame") or {}
        heading = float(frame.get("heading_deg") or 0.0)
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
    homes = []
    for i, h in enumerate(raw):
        try:
            east, north = float(h[0]), float(h[1])
        except (TypeError, ValueError, IndexError) as exc:
            raise ConfigError(f"{p}: home {i} must be [east, north] metres, got {h!r}") from exc
        if not (math.isfinite(east) and math.isfinite(north)):
            raise ConfigError(f"{p}: home {i} is not finite")
        homes.append(_en_to_ne(east, north, heading))
    return homes, origin
