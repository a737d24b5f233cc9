"""Flat-earth conversions between geodetic coordinates and a local north-east-down frame.

Good to centimetres over the few kilometres a show covers; this is what ArduPilot itself does for
its local frame (``Location::get_distance_NE``).
"""

from __future__ import annotations

import math

#: WGS84 equatorial radius, metres (ArduPilot uses the same radius for its flat-earth frame).
EARTH_RADIUS_M = 6378137.0


def ne_to_latlon(lat0_deg: float, lon0_deg: float, north_m: float, east_m: float) -> tuple[float, float]:
    """Offset a geodetic point by (north_m, east_m); returns (lat_deg, lon_deg)."""
    lat_deg = lat0_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon_deg = lon0_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))))
    return lat_deg, lon_deg


def latlon_to_ne(lat0_deg: float, lon0_deg: float, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """North/east offset in metres of (lat_deg, lon_deg) from (lat0_deg, lon0_deg)."""
    north_m = math.radians(lat_deg - lat0_deg) * EARTH_RADIUS_M
    east_m = math.radians(lon_deg - lon0_deg) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return north_m, east_m
