"""How the drones take a formation's shape: evenly along its outline (contour, the paper) or outline
plus interior (solid), sized in metres to fit the show's frame.

The search picks a shape on M robots (the paper's M = 30); its points are the polygon the scorer
judged, in contour order in the unit square. A solid fill places N drones on that polygon: N_o evenly
along the outline and the rest on a triangular lattice inside it, at least 0.8 lattice steps from the
outline, the step chosen so that outline + interior hold exactly N drones. Where the picture is denser
than the formation spacing, the drones go into depth layers (behind one another as the audience sees
them), so that no two drones are ever closer than the formation spacing in 3D.

Formation plane: x right as the audience sees it, z up (metres); depth is y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .config import ComposeConfig
from .errors import ComposeInputError
from .synthetic import resample_closed

#: Interior lattice points keep at least this many lattice steps from the outline.
INSET_STEPS = 0.8


@dataclass(frozen=True, eq=False)
class Filled:
    """One placed formation: 3D goals (N, 3), the 2D picture in the unit square (N, 2), how it was filled."""

    goals_m: np.ndarray
    """(N, 3) float64, ENU metres."""
    picture: np.ndarray
    """(N, 2) float64 unit square (x right, y up): the drones as the audience sees them (outline first,
    in contour order, then the interior)."""
    fill: str
    """``contour`` or ``solid``."""
    size_m: float
    """Side of the unit square in metres."""
    layers: int
    """Depth layers."""
    step_m: float
    """Spacing of neighbours as the audience sees them (outline and lattice step)."""


def polygon_area(poly: np.ndarray) -> float:
    """Area of the closed polygon poly (K, 2) (shoelace, absolute)."""
    x, y = poly[:, 0], poly[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2)


def perimeter(poly: np.ndarray) -> float:
    """Length of the closed polyline through poly (K, 2)."""
    return float(np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1).sum())


def _inside(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(P,) bool: points inside the closed polygon (even-odd rule, so a crossing outline still works)."""
    x, y = pts[:, 0][:, None], pts[:, 1][:, None]
    x0, y0 = poly[:, 0][None], poly[:, 1][None]
    x1, y1 = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.count_nonzero(crosses & (x < xc), axis=1) % 2) == 1


def _distance_to_outline(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(P,) distance of each point to the nearest segment of the closed polygon."""
    a = poly[None]
    ab = np.roll(poly, -1, axis=0)[None] - a
    ap = pts[:, None] - a
    u = np.clip((ap * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
    return np.linalg.norm(ap - u[..., None] * ab, axis=-1).min(axis=1)


def _lattice_inside(poly: np.ndarray, step: float) -> np.ndarray:
    """Triangular-lattice points (P, 2) of the given step inside poly, at least INSET_STEPS steps in."""
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    dy = step * math.sqrt(3) / 2
    rows = np.arange(int((hi[1] - lo[1]) / dy) + 2)
    cols = np.arange(int((hi[0] - lo[0]) / step) + 3)
    r, c = np.meshgrid(rows, cols, indexing="ij")
    centre = (lo + hi) / 2
    x = centre[0] + (c - cols.size // 2) * step + (r % 2) * step / 2
    y = lo[1] + r * dy + ((hi[1] - lo[1]) - (rows.size - 1) * dy) / 2
    pts = np.stack([x.ravel(), y.ravel()], axis=1)
    pts = pts[_inside(poly, pts)]
    return pts[_distance_to_outline(poly, pts) >= INSET_STEPS * step] if len(pts) else pts


def _count(poly: np.ndarray, step: float) -> tuple[int, np.ndarray]:
    n_out = max(3, int(round(perimeter(poly) / step)))
    return n_out, _lattice_inside(poly, step)


def solid_points(poly: np.ndarray, n: int) -> tuple[np.ndarray, float]:
    """n points (n, 2) filling the closed polygon poly (K, 2, metres): outline first (evenly, contour
    order), then the interior lattice; and the lattice step (m). The step is the largest for which the
    outline and interior hold at least n points; surplus interior points are dropped evenly."""
    area = max(polygon_area(poly), 1e-12)
    hi = math.sqrt(area) + perimeter(poly)  # one outline point per step: far too few
    lo = hi * 1e-4
    for _ in range(50):  # bisection on the step: more points as it shrinks
        mid = math.sqrt(lo * hi)
        n_out, inner = _count(poly, mid)
        if n_out + len(inner) >= n:
            lo = mid
        else:
            hi = mid
    step = lo
    n_out, inner = _count(poly, step)
    n_out = min(n_out, n)
    outline = resample_closed(poly, n_out)
    need = n - n_out
    if len(inner) > need:  # drop the surplus evenly through the raster order
        keep = np.ones(len(inner), dtype=bool)
        surplus = len(inner) - need
        keep[np.round(np.linspace(0, len(inner) - 1, surplus + 2)[1:-1]).astype(int)] = False
        inner = inner[keep]
    return np.concatenate([outline, inner[:need]]), step


def depth_layers(plane_m: np.ndarray, spacing_m: float) -> np.ndarray:
    """Depth layer (P,) of each in-plane point (P, 2): points closer than spacing_m never share a layer
    (greedy in raster order, bottom row first: on a triangular lattice a few layers suffice)."""
    layer = np.zeros(len(plane_m), dtype=int)
    pairs = cKDTree(plane_m).query_pairs(spacing_m * (1 - 1e-9), output_type="ndarray")
    if len(pairs) == 0:
        return layer
    neighbours: list[list[int]] = [[] for _ in range(len(plane_m))]
    for i, j in pairs:
        neighbours[i].append(int(j))
        neighbours[j].append(int(i))
    done = np.zeros(len(plane_m), dtype=bool)
    for i in np.lexsort((plane_m[:, 0], np.round(plane_m[:, 1], 6))):
        taken = {int(layer[j]) for j in neighbours[i] if done[j]}
        k = 0
        while k in taken:
            k += 1
        layer[i], done[i] = k, True
    return layer


def frame_limits_m(cfg: ComposeConfig) -> tuple[float, float]:
    """Width and height (m) a formation may take: the frame, the top below 0.9 x the ceiling."""
    return cfg.frame_width_m, min(cfg.frame_height_m, cfg.safety.max_altitude_m * 0.9 - cfg.bottom_altitude_m)


def solid_size_m(poly_unit: np.ndarray, n: int, cfg: ComposeConfig) -> float:
    """Side of the unit square for a solid fill: the set --size-m, else the size at which n drones fill
    the shape a formation spacing apart (no depth layers), capped so the shape fits the frame."""
    if cfg.size_m > 0:
        return cfg.size_m
    extent = np.ptp(poly_unit, axis=0)
    width, height = frame_limits_m(cfg)
    cap = min(width / max(extent[0], 1e-9), height / max(extent[1], 1e-9))
    spacing = cfg.formation_spacing_m()
    need = math.sqrt(n * spacing**2 * math.sqrt(3) / 2 / max(polygon_area(poly_unit), 1e-12)) * 1.1
    return float(min(need, cap))


def contour_fits(poly_unit: np.ndarray, n: int, cfg: ComposeConfig) -> bool:
    """True when n drones evenly along the outline are a formation spacing apart at a size within
    max_size_m and the frame (the contour alone then holds every drone readably)."""
    need = cfg.formation_spacing_m() * n / max(perimeter(poly_unit), 1e-9) * 1.1
    extent = np.ptp(poly_unit, axis=0)
    width, height = frame_limits_m(cfg)
    cap = min(cfg.max_size_m, width / max(extent[0], 1e-9), height / max(extent[1], 1e-9))
    return need <= cap


def place_solid(poly_unit: np.ndarray, n: int, cfg: ComposeConfig) -> Filled:
    """Fill the polygon poly_unit (K, 2, unit square, contour order) with n drones on the vertical plane:
    centred on x = 0, its lowest point at bottom_altitude_m, depth layers a formation spacing apart."""
    poly = np.asarray(poly_unit, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or not np.all(np.isfinite(poly)):
        raise ComposeInputError("a filled formation needs a finite (K >= 3, 2) outline")
    if polygon_area(poly) < 1e-6:
        raise ComposeInputError("a filled formation needs an outline that encloses an area")
    size = solid_size_m(poly, n, cfg)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    shift = np.array([-(lo[0] + hi[0]) / 2, -lo[1]])  # centred, lowest point on the bottom edge
    pts, step = solid_points((poly + shift) * size, n)
    spacing = cfg.formation_spacing_m()
    plane = pts + np.array([0.0, cfg.bottom_altitude_m])
    layer = depth_layers(plane, spacing)
    n_layers = int(layer.max()) + 1
    y = (layer - (n_layers - 1) / 2) * spacing
    goals = np.stack([plane[:, 0], y, plane[:, 1]], axis=1)
    picture = np.stack([pts[:, 0] / size + 0.5, pts[:, 1] / size], axis=1)
    return Filled(goals, picture, "solid", size, n_layers, step)


def check_frame(goals: np.ndarray, word: str, cfg: ComposeConfig) -> None:
    """ComposeInputError when the formation (N, 3 goals) is wider or taller than the frame."""
    width, height = np.ptp(goals[:, 0]), np.ptp(goals[:, 2])
    if width > cfg.frame_width_m + 1e-6:
        raise ComposeInputError(f"formation {word!r} is {width:.1f} m wide, wider than the frame "
                                f"({cfg.frame_width_m:g} m, --frame-width-m)")
    if height > cfg.frame_height_m + 1e-6:
        raise ComposeInputError(f"formation {word!r} is {height:.1f} m high, higher than the frame "
                                f"({cfg.frame_height_m:g} m, --frame-height-m)")


def fill_for(points: np.ndarray, n: int, cfg: ComposeConfig) -> str:
    """The fill a formation of M points gets in a show of n drones: ``contour`` or ``solid``."""
    if cfg.fill != "auto":
        return cfg.fill
    if n <= cfg.fill_search_drones and len(points) == n:
        return "contour"  # the paper's setting, exactly as searched
    return "contour" if contour_fits(points, n, cfg) else "solid"


def search_drones(n: int, cfg: ComposeConfig) -> int:
    """M for the formation search of a show of n drones: n for a contour (and for auto up to
    fill_search_drones), fill_search_drones where the fill places the drones."""
    if cfg.fill == "contour" or (cfg.fill == "auto" and n <= cfg.fill_search_drones):
        return n
    return cfg.fill_search_drones
