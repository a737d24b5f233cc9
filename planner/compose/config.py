"""Composition settings: one dataclass, each default defined once (the CLI shows them in --help)."""

from __future__ import annotations

import ast
import inspect
from dataclasses import dataclass, field

from shows.model import SafetyEnvelope

#: Transition planners, tried in this order by "auto" (straight, then stagger, then orca).
TRANSITION_METHODS = ("auto", "straight", "stagger", "orca")  # stagger includes the detour


@dataclass(frozen=True)
class ComposeConfig:
    """How formations become a show (show frame: ENU metres; audience south of the plane, looking north)."""

    audience_distance_m: float = 80.0
    """Horizontal distance from the audience to the formation plane (the audience stands at y = -this)."""
    bottom_altitude_m: float = 15.0
    """Altitude of the bottom edge of the formation's unit square."""
    size_m: float = 0.0
    """Side of the formation's unit square in metres; 0: auto (from drone count, capped by max_size_m)."""
    max_size_m: float = 100.0
    """Largest auto size; denser formations are split into depth layers instead of growing."""
    spacing_m: float = 0.0
    """Minimum distance between formation points; 0: min distance x sqrt(2) x 1.1 (collision-free straight
    transitions between such sets, CAPT)."""
    grid_spacing_m: float = 3.0
    """Spacing of the ground grid the drones take off from and land on."""
    takeoff_altitude_m: float = 6.0
    """Altitude the drones climb to vertically before the first transition."""
    takeoff_layer_m: float = 3.5
    """Extra altitude of every other grid drone (checkerboard), so no two drones are closer than
    about 4.24 m at the start of a transition."""
    takeoff_speed_m_s: float = 1.5
    """Vertical speed of takeoff."""
    landing_speed_m_s: float = 1.0
    """Vertical speed of landing."""
    hold_s: float = 8.0
    """How long each formation is held."""
    speed_margin: float = 0.9
    """Plans use this fraction of the envelope's speed and acceleration limits."""
    transition: str = "auto"
    """Transition planner: auto (straight, else stagger, else a staggered depth detour, else ORCA),
    straight, stagger (in place or detour) or orca."""
    orca_dt_s: float = 0.1
    """ORCA time step (also the keyframe spacing of ORCA transitions)."""
    orca_padding: float = 0.2
    """ORCA agent radius = min distance / 2 x (1 + padding)."""
    idle_rgb: tuple[int, int, int] = (60, 60, 60)
    """Light colour during takeoff and landing."""
    safety: SafetyEnvelope = field(default_factory=SafetyEnvelope)
    """The envelope every transition is planned in and the show is checked against."""

    def formation_spacing_m(self) -> float:
        """The effective minimum distance between formation points."""
        return self.spacing_m if self.spacing_m > 0 else self.safety.min_distance_m * 2**0.5 * 1.1


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings (the string right after each field) of a dataclass, by field name."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for prev, node in zip(body, body[1:], strict=False):
        if (isinstance(prev, ast.AnnAssign) and isinstance(prev.target, ast.Name) and isinstance(node, ast.Expr)
                and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)):
            docs[prev.target.id] = " ".join(node.value.value.split())
    return docs
