"""Icons to silhouettes: SVG -> alpha mask -> one hole-free part -> outer contour in the unit square.

Rendering is resvg-py (a self-contained wheel). A silhouette is kept when, after hole filling, one
8-connected part holds >= 90 % of the area (parts under 1 % are specks) and it is not thin
(``2 * area / perimeter >= 0.10`` of the frame). Colour icons also give the object's colour: the
most common of the 10 basic colours among its saturated pixels.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import cast

import numpy as np
from PIL import Image
from scipy import ndimage

from planner.colours import COLOUR_NAMES
from planner.training.icons import Icon

#: Side of the analysis render in pixels.
RENDER_PX = 96
MIN_PART_FRACTION = 0.01
DOMINANT_PART_FRACTION = 0.90
MIN_THICKNESS = 0.10
#: Share of an icon's pixels that must be saturated for it to carry a colour.
MIN_COLOURED_FRACTION = 0.30


@dataclass(frozen=True)
class Silhouette:
    """The outer contour of an icon, normalised: bounding box centred in the unit square, longer side 1.

    ``ring``: (K, 2) float32, x right / y up, counter-clockwise, not closed; ``colour``: index into
    ``planner.colours.COLOUR_NAMES`` or -1 when the icon has no real colour.
    """

    ring: np.ndarray
    colour: int
    area_fraction: float


def render_rgba(icon: Icon, size_px: int = RENDER_PX) -> np.ndarray:
    """The icon rendered to (size_px, size_px, 4) uint8 RGBA with resvg-py."""
    import resvg_py

    png = resvg_py.svg_to_bytes(svg_string=icon.svg(size_px), width=size_px, height=size_px, skip_system_fonts=True)
    return np.asarray(Image.open(io.BytesIO(bytes(png))).convert("RGBA"))


def main_part(mask: np.ndarray) -> np.ndarray | None:
    """The hole-filled dominant 8-connected part of ``mask``, or ``None`` when there is none or the icon is thin."""
    filled = ndimage.binary_fill_holes(mask)
    labels, n = ndimage.label(filled, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())[1:]
    total = sizes.sum()
    parts = sizes[sizes >= MIN_PART_FRACTION * total]
    biggest = int(sizes.argmax())
    if sizes[biggest] < DOMINANT_PART_FRACTION * parts.sum():
        return None
    part = labels == biggest + 1
    perimeter = np.count_nonzero(part & ~ndimage.binary_erosion(part))
    if 2.0 * part.sum() / max(perimeter, 1) < MIN_THICKNESS * mask.shape[0]:
        return None
    return part


def outer_ring(part: np.ndarray) -> np.ndarray | None:
    """The outer contour of a binary part as (K, 2) pixel coordinates (x = column, y = row), or ``None``."""
    import contourpy

    padded = np.pad(part.astype(np.float64), 1)
    # LineType.Separate: a plain list of (K, 2) arrays (contourpy types the union of every line type)
    lines = cast("list[np.ndarray]", contourpy.contour_generator(z=padded, line_type="Separate").lines(0.5))
    if not lines:
        return None
    ring: np.ndarray = max(lines, key=len)
    if len(ring) < 4:
        return None
    ring = ring - 1.0  # undo the padding
    if np.allclose(ring[0], ring[-1]):
        ring = ring[:-1]
    return ring


def normalise_ring(ring_px: np.ndarray, size_px: int) -> np.ndarray:
    """Pixel ring -> unit square (y up), bounding box centred, longer side 1, counter-clockwise, simplified."""
    from shapely.geometry import Polygon

    pts = np.column_stack([ring_px[:, 0], size_px - ring_px[:, 1]]).astype(np.float64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    scale = 1.0 / max(float((hi - lo).max()), 1e-9)
    pts = (pts - (lo + hi) / 2.0) * scale + 0.5
    poly = Polygon(pts).simplify(0.4 * scale, preserve_topology=True)
    if poly.geom_type != "Polygon" or poly.is_empty:
        return pts.astype(np.float32)
    coords = np.asarray(poly.exterior.coords)[:-1]
    if poly.exterior.is_ccw is False:
        coords = coords[::-1]
    return coords.astype(np.float32)


def dominant_colour(rgba: np.ndarray, part: np.ndarray) -> int:
    """Index of the most common basic colour among the saturated pixels of ``part``, or -1."""
    from matplotlib.colors import rgb_to_hsv

    px = rgba[part & (rgba[..., 3] >= 128)][:, :3].astype(np.float64) / 255.0
    if len(px) == 0:
        return -1
    hsv = rgb_to_hsv(px)
    h, s, v = hsv[:, 0] * 360.0, hsv[:, 1], hsv[:, 2]
    coloured = (s >= 0.25) & (v >= 0.2)
    if coloured.mean() < MIN_COLOURED_FRACTION:
        return -1
    h, s, v = h[coloured], s[coloured], v[coloured]
    names = np.full(len(h), "", dtype=object)
    bins = [(20, "red"), (37, "orange"), (68, "yellow"), (165, "green"), (200, "cyan"), (255, "blue"),
            (285, "purple"), (330, "magenta"), (345, "pink"), (361, "red")]
    lo = 0.0
    for hi, name in bins:
        names[(h >= lo) & (h < hi)] = name
        lo = hi
    names[(h >= 20) & (h < 45) & (v < 0.6)] = "brown"
    names[((h >= 330) | (h < 20)) & (s < 0.45) & (v > 0.75)] = "pink"
    values, counts = np.unique(names, return_counts=True)
    return COLOUR_NAMES.index(str(values[counts.argmax()]))


def silhouette(icon: Icon, with_colour: bool, size_px: int = RENDER_PX) -> Silhouette | None:
    """The icon's normalised silhouette, or ``None`` when it is multi-part, thin or unrenderable."""
    try:
        rgba = render_rgba(icon, size_px)
    except Exception:  # noqa: BLE001  (resvg raises plain exceptions on malformed SVG)
        return None
    part = main_part(rgba[..., 3] >= 128)
    if part is None:
        return None
    ring = outer_ring(part)
    if ring is None:
        return None
    colour = dominant_colour(rgba, part) if with_colour else -1
    return Silhouette(normalise_ring(ring, size_px), colour, float(part.mean()))
