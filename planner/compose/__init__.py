"""Show composition: 2D formations placed in 3D, Hungarian assignment, collision-free transitions,
timing and lights, checked against the safety envelope (see docs/shows.md)."""

from __future__ import annotations

from .compose import ComposeResult, FormationInput, compose_show, hungarian
from .config import TRANSITION_METHODS, ComposeConfig
from .errors import ComposeError, ComposeInputError

__all__ = [
    "TRANSITION_METHODS",
    "ComposeConfig",
    "ComposeError",
    "ComposeInputError",
    "ComposeResult",
    "FormationInput",
    "compose_show",
    "hungarian",
]
