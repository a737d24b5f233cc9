"""Composition settings: one dataclass, each default defined once (the CLI shows them in --help)."""

from __future__ import annotations

from dataclasses import dataclass, field

from shows.errors import SettingError
from shows.flags import bounded, field_docs, one_of, validate
from shows.model import SafetyEnvelope

__all__ = ["FILL_MODES", "TRANSITION_METHODS", "ComposeConfig", "field_docs"]

#: Transition planners, tried in this order by "auto" (straight, then stagger, then orca).
TRANSITION_METHODS = ("auto", "straight", "stagger", "orca")  # stagger includes the detour
#: How the drones take a formation's shape (see :mod:`planner.compose.fill`).
FILL_MODES = ("auto", "contour", "solid")


@dataclass(frozen=True)
class ComposeConfig:
    """How formations become a show (show frame: ENU metres; audience south of the plane, looking north)."""

    audience_distance_m: float = bounded(80.0, gt=0, le=10_000, unit="m")
    """Horizontal distance from the audience to the formation plane (the audience stands at y = -this)."""
    bottom_altitude_m: float = bounded(15.0, ge=0, le=10_000, unit="m")
    """Altitude of the bottom edge of the formation's unit square."""
    size_m: float = bounded(0.0, ge=1, le=10_000, unit="m", zero="auto")
    """Side of the formation's unit square in metres; 0: auto (contour: consecutive drones a formation
    spacing apart, capped by max_size_m; solid: the size at which the fill needs no depth layers,
    capped by the frame)."""
    max_size_m: float = bounded(100.0, ge=1, le=10_000, unit="m")
    """Largest auto size of a contour; denser contours are split into depth layers instead of growing."""
    fill: str = one_of("auto", FILL_MODES)
    """How the drones take the shape: contour (the paper: evenly along the outline), solid (outline plus
    interior on an even lattice, depth layers where the picture is denser than the formation spacing),
    auto (contour up to fill_search_drones drones, and above that wherever the contour alone holds every
    drone a formation spacing apart within max_size_m; solid otherwise)."""
    fill_search_drones: int = bounded(30, ge=3, le=10_000)
    """M of the formation search when the fill places the drones (solid, or auto above M drones): the
    search picks the shape on M robots, so its cost does not grow with the fleet."""
    frame_width_m: float = bounded(150.0, ge=1, le=10_000, unit="m")
    """Width of the frame every formation must fit in (as the audience sees it)."""
    frame_height_m: float = bounded(150.0, ge=1, le=10_000, unit="m")
    """Height of the frame every formation must fit in; the top also stays below 0.9 x the ceiling."""
    spacing_m: float = bounded(0.0, gt=0, le=1_000, unit="m", zero="auto")
    """Minimum distance between formation points; 0: min distance x sqrt(2) x 1.1 (collision-free straight
    transitions between such sets, CAPT)."""
    grid_spacing_m: float = bounded(3.0, gt=0, le=1_000, unit="m")
    """Spacing of the ground grid the drones take off from and land on."""
    takeoff_altitude_m: float = bounded(6.0, gt=0, le=10_000, unit="m")
    """Altitude the drones climb to vertically before the first transition."""
    takeoff_layer_m: float = bounded(3.5, ge=0, le=1_000, unit="m")
    """Extra altitude of every other grid drone (checkerboard), so no two drones are closer than
    about 4.24 m at the start of a transition."""
    takeoff_speed_m_s: float = bounded(1.5, ge=0.1, le=100, unit="m/s")
    """Vertical speed of takeoff."""
    landing_speed_m_s: float = bounded(1.0, ge=0.1, le=100, unit="m/s")
    """Vertical speed of landing."""
    hold_s: float = bounded(8.0, gt=0, le=3_600, unit="s")
    """How long each formation is held."""
    speed_margin: float = bounded(0.9, gt=0, le=1, unit="x")
    """Plans use this fraction of the envelope's speed and acceleration limits."""
    transition: str = one_of("auto", TRANSITION_METHODS)
    """Transition planner: auto (straight, else stagger, else a staggered depth detour, else ORCA),
    straight, stagger (in place or detour) or orca."""
    orca_dt_s: float = bounded(0.1, ge=0.01, le=1, unit="s")
    """ORCA time step (also the keyframe spacing of ORCA transitions)."""
    orca_padding: float = bounded(0.2, ge=0, le=10, unit="x")
    """ORCA agent radius = min distance / 2 x (1 + padding)."""
    idle_rgb: tuple[int, int, int] = (60, 60, 60)
    """Light colour during takeoff and landing."""
    safety: SafetyEnvelope = field(default_factory=SafetyEnvelope)
    """The envelope every transition is planned in and the show is checked against."""

    def __post_init__(self) -> None:
        validate(self)
        if not (isinstance(self.idle_rgb, tuple) and len(self.idle_rgb) == 3
                and all(isinstance(c, int) and 0 <= c <= 255 for c in self.idle_rgb)):
            raise SettingError("idle_rgb", f"must be 3 integers in 0..255, got {self.idle_rgb!r}")

    def formation_spacing_m(self) -> float:
        """The effective minimum distance between formation points."""
        return self.spacing_m if self.spacing_m > 0 else self.safety.min_distance_m * 2**0.5 * 1.1
