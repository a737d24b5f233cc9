"""The show model: frozen dataclasses of a drone show, and sampling of trajectories and lights.

Frames and units: the show frame is east-north-up (ENU), metres, relative to an origin on the
ground (optionally geodetic, with a heading); times are seconds from show start; colours are 8-bit
RGB. Trajectories are cubic Hermite splines through timed keyframes (position and velocity), so a
trajectory can be sampled at any time for position, velocity and acceleration; before its first
keyframe a drone sits at the first position, after its last it sits at the last position.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import SettingError
from .flags import bounded, validate

#: The ``format`` field every show file carries.
FORMAT_ID = "clipswarm-show"
#: The version this code writes; readers accept exactly the versions in ``SUPPORTED_VERSIONS``.
FORMAT_VERSION = 1
SUPPORTED_VERSIONS = (1,)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SafetyEnvelope:
    """Limits a show must respect (defaults: Skybrush Studio's safety-check defaults)."""

    min_distance_m: float = bounded(3.0, gt=0, le=100, unit="m")
    """Minimum centre-to-centre distance between two drones (pairs both below min_nav_altitude_m exempt)."""
    max_altitude_m: float = bounded(150.0, gt=0, le=10000, unit="m")
    """Maximum altitude above the show origin."""
    max_speed_xy_m_s: float = bounded(10.0, gt=0, le=100, unit="m/s")
    """Maximum horizontal speed."""
    max_speed_z_m_s: float = bounded(2.0, gt=0, le=100, unit="m/s")
    """Maximum vertical speed (up or down)."""
    max_accel_m_s2: float = bounded(4.0, gt=0, le=100, unit="m/s²")
    """Maximum magnitude of the 3D acceleration (deceleration counts too)."""
    min_nav_altitude_m: float = bounded(2.5, ge=0, le=1000, unit="m")
    """No sideways motion below this altitude."""

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class Frame:
    """The show frame: ENU metres relative to an origin on the ground."""

    origin_lat_deg: float | None = None
    """Geodetic latitude of the origin, or None for a show not yet placed on Earth."""
    origin_lon_deg: float | None = None
    """Geodetic longitude of the origin."""
    origin_alt_m: float | None = None
    """Altitude of the origin above mean sea level."""
    heading_deg: float = 0.0
    """Compass bearing of the show frame's +y axis (0: +y is true north, +x is east)."""

    def __post_init__(self) -> None:
        given = [v is not None for v in (self.origin_lat_deg, self.origin_lon_deg, self.origin_alt_m)]
        if any(given) and not all(given):
            # the file holds one origin object or none (shows.io); the three fields are one value
            raise SettingError("frame.origin", "latitude, longitude and altitude are given together or not at all")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A cubic Hermite trajectory through K timed keyframes.

    t_s: (K,) strictly increasing seconds; pos_m: (K, 3) ENU metres; vel_m_s: (K, 3) ENU m/s.
    """

    t_s: np.ndarray
    pos_m: np.ndarray
    vel_m_s: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _frozen(np.asarray(self.t_s, dtype=np.float64).reshape(-1)))
        object.__setattr__(self, "pos_m", _frozen(np.asarray(self.pos_m, dtype=np.float64).reshape(-1, 3)))
        object.__setattr__(self, "vel_m_s", _frozen(np.asarray(self.vel_m_s, dtype=np.float64).reshape(-1, 3)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Trajectory):
            return NotImplemented
        return (
            np.array_equal(self.t_s, other.t_s)
            and np.array_equal(self.pos_m, other.pos_m)
            and np.array_equal(self.vel_m_s, other.vel_m_s)
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def start_s(self) -> float:
        """Time of the first keyframe."""
        return float(self.t_s[0])

    @property
    def end_s(self) -> float:
        """Time of the last keyframe."""
        return float(self.t_s[-1])

    def sample(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (T,3) m, velocity (T,3) m/s and acceleration (T,3) m/s² at times t_s (T,)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        k = len(self.t_s)
        if k == 1:
            pos = np.broadcast_to(self.pos_m[0], (len(t), 3)).copy()
            zeros = np.zeros_like(pos)
            return pos, zeros, zeros.copy()
        i = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, k - 2)
        t0, t1 = self.t_s[i], self.t_s[i + 1]
        h = (t1 - t0)[:, None]
        s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)[:, None]
        p0, p1 = self.pos_m[i], self.pos_m[i + 1]
        m0, m1 = self.vel_m_s[i] * h, self.vel_m_s[i + 1] * h
        s2, s3 = s * s, s * s * s
        pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
        vel = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1) / h
        acc = ((12 * s - 6) * p0 + (6 * s - 4) * m0 + (-12 * s + 6) * p1 + (6 * s - 2) * m1) / (h * h)
        outside = ((t < self.t_s[0]) | (t > self.t_s[-1]))[:, None]
        vel = np.where(outside, 0.0, vel)
        acc = np.where(outside, 0.0, acc)
        return pos, vel, acc

    def segment_end_accelerations(self) -> tuple[np.ndarray, np.ndarray]:
        """Acceleration (K-1, 3) at the start and at the end of every segment.

        Within a cubic segment acceleration is linear in time, so these bound it exactly.
        """
        h = np.diff(self.t_s)[:, None]
        p0, p1 = self.pos_m[:-1], self.pos_m[1:]
        m0, m1 = self.vel_m_s[:-1] * h, self.vel_m_s[1:] * h
        a_start = (-6 * p0 - 4 * m0 + 6 * p1 - 2 * m1) / (h * h)
        a_end = (6 * p0 + 2 * m0 - 6 * p1 + 4 * m1) / (h * h)
        return a_start, a_end

    def bezier_control_points(self) -> np.ndarray:
        """Cubic Bézier control points (K-1, 2, 3) of the segments (exact: a Hermite cubic is a Bézier)."""
        h = np.diff(self.t_s)[:, None]
        c1 = self.pos_m[:-1] + self.vel_m_s[:-1] * h / 3.0
        c2 = self.pos_m[1:] - self.vel_m_s[1:] * h / 3.0
        return np.stack([c1, c2], axis=1)


@dataclass(frozen=True, eq=False)
class LightProgram:
    """Timed RGB keyframes. Between keyframe k-1 and k the colour fades linearly if fade[k],
    else it holds colour k-1 and jumps to colour k at t_s[k]. Before t_s[0]: colour 0; after: the last.

    t_s: (K,) strictly increasing seconds; rgb: (K, 3) uint8; fade: (K,) bool (fade[0] is ignored).
    """

    t_s: np.ndarray
    rgb: np.ndarray
    fade: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _frozen(np.asarray(self.t_s, dtype=np.float64).reshape(-1)))
        object.__setattr__(self, "rgb", _frozen(np.asarray(self.rgb, dtype=np.uint8).reshape(-1, 3)))
        object.__setattr__(self, "fade", _frozen(np.asarray(self.fade, dtype=bool).reshape(-1)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LightProgram):
            return NotImplemented
        return (
            np.array_equal(self.t_s, other.t_s)
            and np.array_equal(self.rgb, other.rgb)
            and np.array_equal(self.fade, other.fade)
        )

    __hash__ = None  # type: ignore[assignment]

    def sample(self, t_s: np.ndarray | float) -> np.ndarray:
        """Colour (T, 3) float64 in [0, 255] at times t_s (T,)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        rgb = self.rgb.astype(np.float64)
        k = len(self.t_s)
        if k == 1:
            return np.broadcast_to(rgb[0], (len(t), 3)).copy()
        j = np.clip(np.searchsorted(self.t_s, t, side="right"), 1, k - 1)  # segment (j-1, j)
        t0, t1 = self.t_s[j - 1], self.t_s[j]
        s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)[:, None]
        faded = (1 - s) * rgb[j - 1] + s * rgb[j]
        out = np.where(self.fade[j][:, None], faded, rgb[j - 1])
        out = np.where((t >= self.t_s[-1])[:, None], rgb[-1], out)
        return np.where((t < self.t_s[0])[:, None], rgb[0], out)


@dataclass(frozen=True, eq=False)
class Drone:
    """One drone: its home (takeoff) position, trajectory and light program."""

    id: int
    home_m: tuple[float, float, float]
    trajectory: Trajectory
    lights: LightProgram

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Drone):
            return NotImplemented
        return (
            self.id == other.id
            and tuple(self.home_m) == tuple(other.home_m)
            and self.trajectory == other.trajectory
            and self.lights == other.lights
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Formation:
    """One formation of the show: what it depicts, how it scored, and when it is held.

    contour: (M, 2) float64 in the unit square (x right, y up), in contour order.
    [t_start_s, t_end_s] is the hold: drones are in formation during this window.
    """

    word: str
    prompt: str
    colour: str
    colour_rgb: tuple[int, int, int]
    scorer: str
    score: float
    contour: np.ndarray
    t_start_s: float
    t_end_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "contour", _frozen(np.asarray(self.contour, dtype=np.float64).reshape(-1, 2)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Formation):
            return NotImplemented
        return (
            (self.word, self.prompt, self.colour, tuple(self.colour_rgb), self.scorer, self.score)
            == (other.word, other.prompt, other.colour, tuple(other.colour_rgb), other.scorer, other.score)
            and np.array_equal(self.contour, other.contour)
            and (self.t_start_s, self.t_end_s) == (other.t_start_s, other.t_end_s)
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class Show:
    """A whole show: frame, safety envelope, formations and drones (ids 0..N-1 in order)."""

    drones: tuple[Drone, ...]
    formations: tuple[Formation, ...] = ()
    safety: SafetyEnvelope = field(default_factory=SafetyEnvelope)
    frame: Frame = field(default_factory=Frame)
    title: str = ""
    meta: dict = field(default_factory=dict)
    """Free-form provenance (planner settings, seed, versions); JSON-serialisable."""

    @property
    def drone_count(self) -> int:
        """Number of drones."""
        return len(self.drones)

    @property
    def duration_s(self) -> float:
        """Time of the last trajectory or light keyframe."""
        ends = [d.trajectory.end_s for d in self.drones] + [float(d.lights.t_s[-1]) for d in self.drones]
        return max(ends) if ends else 0.0

    def sample_positions(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration of every drone at times t_s (T,): each (N, T, 3)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        out = [d.trajectory.sample(t) for d in self.drones]
        return (np.stack([o[0] for o in out]), np.stack([o[1] for o in out]), np.stack([o[2] for o in out]))

    def sample_colours(self, t_s: np.ndarray) -> np.ndarray:
        """Colour (N, T, 3) float64 in [0, 255] of every drone at times t_s (T,)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        return np.stack([d.lights.sample(t) for d in self.drones])
