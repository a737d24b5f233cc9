"""What every clipswarm Rerun recording shares: how lights are drawn, where the 3D camera stands,
the ground and home grid, and finding the viewer installed with the rerun-sdk package.

Pure helpers over numpy arrays (no Rerun import) except :func:`log_scene`, which takes the stream.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

#: How an unlit drone (every channel below UNLIT_BELOW) is drawn: mid grey, so it stays visible on
#: the viewer's dark background without looking like any show colour.
UNLIT_RGB = (150, 150, 160)
#: A light whose brightest channel is below this is drawn as unlit (near black is invisible at night).
UNLIT_BELOW = 24
#: Colour of the ground plate, the home grid and the audience marker.
GROUND_RGB, HOME_RGB, AUDIENCE_RGB = (48, 52, 48), (120, 120, 120), (255, 255, 255)


def display_colours(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 light colours as drawn: the exact colour when lit, UNLIT_RGB when (nearly) black.

    No channel is lifted: a red light (255, 0, 0) is drawn (255, 0, 0).
    """
    rgb = np.clip(np.asarray(rgb), 0, 255).astype(np.uint8).reshape(-1, 3)
    unlit = rgb.max(axis=1) < UNLIT_BELOW
    out = rgb.copy()
    out[unlit] = UNLIT_RGB
    return out


def audience_eye(positions_m: np.ndarray, audience_m: Any = None) -> tuple[list[float], list[float]]:
    """(eye position, look target), metres, show frame: the camera on the audience's side of every
    position the show flies, far enough back that the whole show fits a ~50° field of view.

    ``positions_m``: (..., 3) every sampled position (NaN ignored). ``audience_m``: the audience's
    position (show meta ``audience_position_m``); without it the audience stands south (-y).
    """
    p = np.asarray(positions_m, dtype=np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        return [0.0, -30.0, 10.0], [0.0, 0.0, 5.0]
    lo, hi = p.min(axis=0), p.max(axis=0)
    target = (lo + hi) / 2
    direction = np.array([0.0, -1.0, 0.15])
    if audience_m is not None and len(audience_m) == 3 and np.isfinite(audience_m).all():
        d = np.asarray(audience_m, dtype=np.float64) - target
        d[2] = 0.0
        if np.linalg.norm(d) > 1e-6:
            direction = d / np.linalg.norm(d) + np.array([0.0, 0.0, 0.15])
    direction /= np.linalg.norm(direction)
    extent = float(max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 5.0))
    distance = 1.25 * extent / (2 * np.tan(np.radians(25)))  # a little margin around the whole show
    eye = target + direction * distance
    return [round(float(v), 2) for v in eye], [round(float(v), 2) for v in target]


def log_scene(rr: Any, rec: Any, root: str, homes_m: np.ndarray, audience_m: Any = None) -> None:
    """Static scene under ``root``: z-up ENU view coordinates, a ground plate 10 m around the homes,
    the homes as small grey points and the audience (when known) as a labelled white point."""
    homes = np.asarray(homes_m, dtype=np.float64).reshape(-1, 3)
    rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    lo, hi = homes[:, :2].min(axis=0) - 10.0, homes[:, :2].max(axis=0) + 10.0
    if audience_m is not None and len(audience_m) == 3:
        lo = np.minimum(lo, np.asarray(audience_m[:2], dtype=np.float64) - 5.0)
        hi = np.maximum(hi, np.asarray(audience_m[:2], dtype=np.float64) + 5.0)
    rec.log(f"{root}/ground", rr.Boxes3D(centers=[[(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, -0.06]],
                                         half_sizes=[[(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, 0.05]],
                                         colors=[GROUND_RGB], fill_mode="solid"), static=True)
    rec.log(f"{root}/homes", rr.Points3D(homes, colors=[HOME_RGB], radii=0.25), static=True)
    if audience_m is not None and len(audience_m) == 3:
        rec.log(f"{root}/audience", rr.Points3D([list(audience_m)], colors=[AUDIENCE_RGB], radii=1.0,
                                                labels=["audience"], show_labels=True), static=True)


def viewer_executable() -> str | None:
    """Path of the Rerun viewer: $RERUN_CLI_PATH, else the binary shipped in the rerun-sdk wheel
    (``rerun_cli/rerun`` beside the ``rerun`` package), else ``rerun`` on PATH; None if none exists."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override if Path(override).is_file() else None
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).with_name("rerun" + (".exe" if sys.platform.startswith("win") else ""))
        if exe.is_file() and os.access(exe, os.X_OK):
            return str(exe)
    except ImportError:
        pass
    return shutil.which("rerun")
