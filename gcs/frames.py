"""Frames: the show's ENU frame, each vehicle's home-relative local NED frame, geodetic offsets.

Pure functions and one frozen dataclass. A vehicle reports LOCAL_POSITION_NED relative to its own
home (ArduPilot's EKF origin, where it booted); the show frame is ENU metres from the show origin
with ``+y`` at compass bearing ``heading_deg``. A vehicle's home in the show frame comes from its
HOME_POSITION and the show's geodetic origin (or from a fit to the show's homes when the show is not
placed on Earth). Altitudes are home-relative: a show home has z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: WGS84 equatorial radius, metres (ArduPilot's flat-earth radius)
EARTH_RADIUS_M = 6378137.0


def latlon_to_ne_m(lat0_deg: float, lon0_deg: float, lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """North/east offsets (K, 2) in metres of points (K,) from (lat0, lon0), flat earth."""
    lat = np.asarray(lat_deg, dtype=np.float64)
    lon = np.asarray(lon_deg, dtype=np.float64)
    north = np.radians(lat - lat0_deg) * EARTH_RADIUS_M
    east = np.radians(lon - lon0_deg) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return np.stack([north, east], axis=-1)


def ne_to_show_xy(ne_m: np.ndarray, heading_deg: float) -> np.ndarray:
    """(…, 2) north/east metres -> (…, 2) show x/y metres (+y at bearing heading_deg)."""
    h = math.radians(heading_deg)
    c, s = math.cos(h), math.sin(h)
    n, e = ne_m[..., 0], ne_m[..., 1]
    return np.stack([e * c - n * s, e * s + n * c], axis=-1)


def show_xy_to_ne(xy_m: np.ndarray, heading_deg: float) -> np.ndarray:
    """Inverse of :func:`ne_to_show_xy`: (…, 2) show x/y -> (…, 2) north/east."""
    h = math.radians(heading_deg)
    c, s = math.cos(h), math.sin(h)
    x, y = xy_m[..., 0], xy_m[..., 1]
    return np.stack([-x * s + y * c, x * c + y * s], axis=-1)


@dataclass(frozen=True, eq=False)
class FrameMap:
    """Maps every vehicle's local NED frame onto the show ENU frame.

    home_enu_m: (N, 3) each vehicle's home in the show frame (z = 0); heading_deg: show heading.
    """

    home_enu_m: np.ndarray
    heading_deg: float = 0.0

    def ned_to_enu(self, i: np.ndarray | int, pos_ned_m: np.ndarray) -> np.ndarray:
        """Local NED positions (…, 3) of vehicle(s) i -> show ENU (…, 3)."""
        p = np.asarray(pos_ned_m, dtype=np.float64)
        xy = ne_to_show_xy(p[..., :2], self.heading_deg)
        out = np.concatenate([xy, -p[..., 2:3]], axis=-1)
        return out + self.home_enu_m[i]

    def vel_ned_to_enu(self, vel_ned_m_s: np.ndarray) -> np.ndarray:
        """Velocities (…, 3) NED -> show ENU (a rotation, no offset)."""
        v = np.asarray(vel_ned_m_s, dtype=np.float64)
        return np.concatenate([ne_to_show_xy(v[..., :2], self.heading_deg), -v[..., 2:3]], axis=-1)

    def enu_to_ned(self, i: np.ndarray | int, pos_enu_m: np.ndarray) -> np.ndarray:
        """Show ENU positions (…, 3) -> local NED of vehicle(s) i (…, 3)."""
        d = np.asarray(pos_enu_m, dtype=np.float64) - self.home_enu_m[i]
        return np.concatenate([show_xy_to_ne(d[..., :2], self.heading_deg), -d[..., 2:3]], axis=-1)

    def vel_enu_to_ned(self, vel_enu_m_s: np.ndarray) -> np.ndarray:
        """Velocities (…, 3) show ENU -> NED."""
        v = np.asarray(vel_enu_m_s, dtype=np.float64)
        return np.concatenate([show_xy_to_ne(v[..., :2], self.heading_deg), -v[..., 2:3]], axis=-1)


def homes_from_origin(home_latlon_deg: np.ndarray, origin_lat_deg: float, origin_lon_deg: float,
                      heading_deg: float) -> np.ndarray:
    """Vehicle homes (N, 3) in the show frame from their geodetic homes (N, 2) and the show origin."""
    ne = latlon_to_ne_m(origin_lat_deg, origin_lon_deg, home_latlon_deg[:, 0], home_latlon_deg[:, 1])
    xy = ne_to_show_xy(ne, heading_deg)
    return np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)


def homes_fitted(home_latlon_deg: np.ndarray, show_homes_m: np.ndarray, heading_deg: float) -> np.ndarray:
    """Vehicle homes (N, 3) in the show frame when the show has no geodetic origin.

    The origin is chosen so that the mean vehicle home matches the mean show home (a translation
    fit, at the show's heading); the pre-flight check then tests the placement relative to the others.
    """
    ref = home_latlon_deg[0]
    xy = homes_from_origin(home_latlon_deg, float(ref[0]), float(ref[1]), heading_deg)[:, :2]
    shift = np.mean(np.asarray(show_homes_m, dtype=np.float64)[:, :2] - xy, axis=0)
    out = np.zeros((len(xy), 3))
    out[:, :2] = xy + shift
    return out
