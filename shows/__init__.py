"""Show files: the versioned show model, validation, safety checks and exporters (imports nothing of ours).

Typical use (a ground station)::

    from shows import read_show
    show = read_show("show.json")          # validated; ShowFileError names a bad field
    pos, vel, acc = show.drones[0].trajectory.sample(t_s)
    rgb = show.drones[0].lights.sample(t_s)
"""

from __future__ import annotations

from .errors import ExportError, ShowError, ShowFileError, UnsupportedVersionError
from .io import read_show, show_from_dict, show_from_json, show_to_dict, show_to_json, write_show
from .model import (
    FORMAT_ID,
    FORMAT_VERSION,
    Drone,
    Formation,
    Frame,
    LightProgram,
    SafetyEnvelope,
    Show,
    Trajectory,
)

__all__ = [
    "FORMAT_ID",
    "FORMAT_VERSION",
    "Drone",
    "ExportError",
    "Formation",
    "Frame",
    "LightProgram",
    "SafetyEnvelope",
    "Show",
    "ShowError",
    "ShowFileError",
    "Trajectory",
    "UnsupportedVersionError",
    "read_show",
    "show_from_dict",
    "show_from_json",
    "show_to_dict",
    "show_to_json",
    "write_show",
]
