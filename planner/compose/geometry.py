"""Where drones stand: the ground grid, takeoff slots, and 2D formations placed in 3D.

Show frame: ENU metres; the formation plane is the vertical plane y = 0 (x right as seen by the
audience, z up), the audience stands south of it at y = -audience_distance_m and looks north.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .config import ComposeConfig
from .errors import ComposeInputError


def ground_grid(n: int, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Homes (n, 3) on a near-square grid centred on the origin, and each home's checkerboard parity (n,)."""
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    idx = np.arange(n)
    r, c = idx // cols, idx % cols
    x = (c - (cols - 1) / 2) * spacing_m
    y = ((rows - 1) / 2 - r) * spacing_m
    homes = np.stack([x, y, np.zeros(n)], axis=1)
    return homes, ((r + c) % 2).astype(int)


def takeoff_slots(homes: np.ndarray, parity: np.ndarray, cfg: ComposeConfig) -> np.ndarray:
    """Positions (n, 3) straight above the homes: takeoff altitude, plus one layer on odd parity."""
    slots = homes.copy()
    slots[:, 2] = cfg.takeoff_altitude_m + parity * cfg.takeoff_layer_m
    return slots


def contour_length(points: np.ndarray) -> float:
    """Length of the closed polyline through points (M, 2)."""
    return float(np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1).sum())


def auto_size_m(contours: list[np.ndarray], cfg: ComposeConfig) -> float:
    """Side of the unit square so consecutive contour points are a formation spacing apart (capped)."""
    if cfg.size_m > 0:
        return cfg.size_m
    spacing = cfg.formation_spacing_m()
    need = max(spacing * len(c) / max(contour_length(c), 1e-9) for c in contours)
    cap = min(cfg.max_size_m, cfg.safety.max_altitude_m * 0.9 - cfg.bottom_altitude_m)
    return float(np.clip(need * 1.1, 10.0, cap))


def assign_layers(points_m: np.ndarray, spacing_m: float) -> np.ndarray:
    """Depth layer (M,) of each in-plane point (M, 2, contour order) so that points closer than
    spacing_m never share a layer.

    Points go round-robin over L layers along the contour (L from the arc spacing, so two points of a
    layer are at least sqrt(2) spacings apart along the outline: enough at corners of 90 degrees or
    more); points that still clash (sharp corners, nearby parts of the outline) are moved greedily to
    the lowest layer where they clash with nothing.
    """
    m = len(points_m)
    tree = cKDTree(points_m)
    close = tree.query_pairs(spacing_m * (1 - 1e-9), output_type="ndarray")
    if len(close) == 0:
        return np.zeros(m, dtype=int)
    arc = contour_length(points_m) / m
    n_layers = min(m, max(1, int(np.ceil(2**0.5 * spacing_m / max(arc, 1e-9)))))
    layer = np.arange(m) % n_layers
    neighbours: list[list[int]] = [[] for _ in range(m)]
    for i, j in close:
        neighbours[i].append(int(j))
        neighbours[j].append(int(i))
    for i in range(m):
        clash = {int(layer[j]) for j in neighbours[i]}
        if layer[i] in clash:
            k = 0
            while k in clash:
                k += 1
            layer[i] = k
    return layer


def place_formation(points_unit: np.ndarray, size_m: float, cfg: ComposeConfig) -> tuple[np.ndarray, int]:
    """3D goals (M, 3) of a 2D formation (M, 2, unit square) on the vertical plane, and its layer count.

    Points too close for the formation spacing are pushed into depth layers (behind one another as
    the audience sees them), spaced by the formation spacing, centred on y = 0.
    """
    pts = np.asarray(points_unit, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise ComposeInputError("formation points must be a finite (M, 2) array")
    spacing = cfg.formation_spacing_m()
    plane = np.stack([(pts[:, 0] - 0.5) * size_m, cfg.bottom_altitude_m + pts[:, 1] * size_m], axis=1)
    layer = assign_layers(plane, spacing)
    n_layers = int(layer.max()) + 1
    y = (layer - (n_layers - 1) / 2) * spacing
    goals = np.stack([plane[:, 0], y, plane[:, 1]], axis=1)
    top = float(goals[:, 2].max())
    if top > cfg.safety.max_altitude_m:
        raise ComposeInputError(f"formation reaches {top:.1f} m, above the {cfg.safety.max_altitude_m:g} m ceiling")
    if float(goals[:, 2].min()) < cfg.safety.min_nav_altitude_m + spacing:
        raise ComposeInputError("formation bottom is too low; raise --bottom-altitude-m")
    return goals, n_layers
