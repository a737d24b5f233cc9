"""Formations to images: the α-shape filled with the word's colour on white (the paper's I_{f,α}).

Rendering is batched and cheap next to the scorer: one Delaunay triangulation per formation, its
boundary chained into rings, and one PIL polygon fill per ring, straight at the scorer's size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from planner.alpha import alpha_shape_rings, contour_ring
from planner.contour import fit_centred

WHITE = (255, 255, 255)


@dataclass(frozen=True)
class Canvas:
    """How the unit square (x right, y up) maps onto a square image of ``size_px`` pixels.

    ``margin``: the fraction of the side left blank on each border.
    """

    size_px: int
    margin: float = 0.06

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """Unit-square points (..., 2) to pixel coordinates (..., 2) (y pointing down)."""
        span = self.size_px * (1.0 - 2.0 * self.margin)
        px = self.size_px * self.margin + points[..., 0] * span
        py = self.size_px * self.margin + (1.0 - points[..., 1]) * span
        return np.stack([px, py], axis=-1)


def render_formation(
    points: np.ndarray, alpha: float, rgb: tuple[int, int, int], size: int, one_polygon: bool = False
) -> np.ndarray:
    """One formation (M, 2) as an image (size, size, 3) uint8.

    ``one_polygon=False`` draws the raw α-shape (several parts or holes past α_f);
    ``one_polygon=True`` draws the contour the drones will fly (:func:`planner.alpha.contour_ring`):
    the α-shape at α, or at α_f when α would split it. The search scores the latter.
    """
    if one_polygon:
        ring = contour_ring(points, alpha)
        return render_polygon(ring, rgb, size) if ring is not None else np.full((size, size, 3), 255, np.uint8)
    canvas = Canvas(size)
    img = Image.new("RGB", (size, size), WHITE)
    draw = ImageDraw.Draw(img)
    outers, holes = alpha_shape_rings(points, alpha)
    for ring in outers:
        draw.polygon([tuple(p) for p in canvas.to_pixels(ring).tolist()], fill=tuple(rgb))
    for ring in holes:
        draw.polygon([tuple(p) for p in canvas.to_pixels(ring).tolist()], fill=WHITE)
    return np.asarray(img)


def render_contours(
    points: np.ndarray, alphas: np.ndarray, rgb: tuple[int, int, int], size: int
) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """Formations (B, M, 2) drawn as the one polygon their drones fly (see :func:`render_formation`),
    with those contours: (images (B, size, size, 3) uint8, rings: (K, 2) arrays, ``None`` where the
    points span no area)."""
    out = np.empty((len(points), size, size, 3), dtype=np.uint8)
    rings = [contour_ring(p, float(a)) for p, a in zip(points, np.broadcast_to(alphas, (len(points),)), strict=True)]
    for i, ring in enumerate(rings):
        out[i] = render_polygon(ring, rgb, size) if ring is not None else 255
    return out, rings


def fill_polygons(polygons: list[np.ndarray | None], size: int) -> np.ndarray:
    """Closed polygons, each (K, 2) in pixel coordinates or ``None`` (nothing), filled as PIL fills
    them: (B, size, size) bool. One small greyscale canvas is cleared and drawn on for all of them,
    so a polygon costs one PIL fill and one copy."""
    img = Image.new("L", (size, size), 0)
    draw = ImageDraw.Draw(img)
    blank = bytes(size * size)
    chunks = []
    for poly in polygons:
        if poly is None:
            chunks.append(blank)
            continue
        img.paste(0, (0, 0, size, size))
        draw.polygon(poly.ravel().tolist(), fill=255)
        chunks.append(img.tobytes())
    return np.frombuffer(b"".join(chunks), dtype=np.uint8).reshape(len(polygons), size, size) != 0


def _grouped(rings: list[np.ndarray | None], transform) -> list[np.ndarray | None]:
    """``transform`` (G, K, 2) -> (G, K, 2) applied to the rings of each length at once (an
    element-wise transform gives the same numbers as ring by ring); ``None`` stays ``None``."""
    out: list[np.ndarray | None] = [None] * len(rings)
    by_len: dict[int, list[int]] = {}
    for n, r in enumerate(rings):
        if r is not None:
            by_len.setdefault(len(r), []).append(n)
    for members in by_len.values():
        moved = transform(np.stack([np.asarray(rings[n], dtype=np.float64) for n in members]))
        for n, q in zip(members, moved, strict=True):
            out[n] = q
    return out


def contour_masks(rings: list[np.ndarray | None], size: int) -> np.ndarray:
    """Contours (K, 2) in the unit square, or ``None``, filled on the search's canvas (as
    :func:`render_polygon` draws them): (B, size, size) bool, True where the colour goes."""
    return fill_polygons(_grouped(rings, Canvas(size).to_pixels), size)


def masks_to_images(masks: np.ndarray, rgb: tuple[int, int, int]) -> np.ndarray:
    """Masks (B, H, W) bool as images (B, H, W, 3) uint8: ``rgb`` where True, white elsewhere."""
    return np.where(masks[..., None], np.asarray(rgb, dtype=np.uint8), np.uint8(255))


def render_polygon(ring: np.ndarray, rgb: tuple[int, int, int], size: int) -> np.ndarray:
    """A closed polygon (K, 2), e.g. the drones of a result in contour order, filled: (size, size, 3) uint8."""
    img = Image.new("RGB", (size, size), WHITE)
    ImageDraw.Draw(img).polygon([tuple(p) for p in Canvas(size).to_pixels(np.asarray(ring)).tolist()], fill=tuple(rgb))
    return np.asarray(img)


#: Share of a normalised mask's side that a shape's longer side spans (:func:`normalised_mask`).
MASK_SPAN = 0.9


def normalised_mask(ring: np.ndarray, size_px: int = 64, mirror: bool = False) -> np.ndarray:
    """A closed polygon (K, 2) in any frame (y up) filled into a (size, size) bool mask with its
    position and size taken out: bounding box centred, longer side :data:`MASK_SPAN` of the side.
    Two shapes compared this way differ by their form alone (a thin spike that widens the box shrinks
    everything else, as it does to the eye)."""
    pts = np.asarray(ring, dtype=np.float64)
    if float((pts.max(axis=0) - pts.min(axis=0)).max()) <= 0:
        return np.zeros((size_px, size_px), dtype=bool)
    pts = fit_centred(pts, MASK_SPAN)
    if mirror:
        pts[:, 0] = 1.0 - pts[:, 0]
    px = pts[:, 0] * size_px
    py = (1.0 - pts[:, 1]) * size_px
    img = Image.new("L", (size_px, size_px), 0)
    ImageDraw.Draw(img).polygon(list(zip(px.tolist(), py.tolist(), strict=True)), fill=255)
    return np.asarray(img) >= 128


def normalised_masks(rings: list[np.ndarray | None], size_px: int = 64) -> np.ndarray:
    """:func:`normalised_mask` of many rings at once, flattened: (B, size·size) bool (all False for
    ``None`` or a ring without extent)."""

    def to_pixels(pts: np.ndarray) -> np.ndarray:  # fit_centred, then the mask's pixels, per ring of (G, K, 2)
        lo, hi = pts.min(axis=1, keepdims=True), pts.max(axis=1, keepdims=True)
        span = np.maximum((hi - lo).max(axis=2, keepdims=True), 1e-9)
        fit = (pts - (lo + hi) / 2) / span * MASK_SPAN + 0.5
        px = np.stack([fit[..., 0] * size_px, (1.0 - fit[..., 1]) * size_px], axis=-1)
        px[(hi - lo).max(axis=2)[:, 0] <= 0] = np.nan  # no extent: no polygon
        return px

    polys = [None if p is None or np.isnan(p).any() else p for p in _grouped(rings, to_pixels)]
    return fill_polygons(polys, size_px).reshape(len(rings), size_px * size_px)


def render_formations(
    points: np.ndarray,
    alphas: np.ndarray,
    rgb: np.ndarray | tuple[int, int, int],
    size: int,
    one_polygon: bool = False,
) -> np.ndarray:
    """A batch of formations as images.

    ``points``: (B, M, 2) float, unit square, x right / y up; ``alphas``: (B,) float;
    ``rgb``: (3,) or (B, 3) uint8 fill colours; ``one_polygon`` as in :func:`render_formation`.
    Returns (B, size, size, 3) uint8 on white.
    """
    points = np.asarray(points, dtype=np.float64)
    alphas = np.broadcast_to(np.asarray(alphas, dtype=np.float64), (len(points),))
    colours = np.broadcast_to(np.asarray(rgb, dtype=np.uint8), (len(points), 3))
    out = np.empty((len(points), size, size, 3), dtype=np.uint8)
    for i in range(len(points)):
        r, g, b = (int(c) for c in colours[i])
        out[i] = render_formation(points[i], float(alphas[i]), (r, g, b), size, one_polygon)
    return out


def solid_colour_images(rgbs: np.ndarray, size: int) -> np.ndarray:
    """Images (C, size, size, 3) uint8 with every pixel of one colour each (the paper's colour set 𝒞)."""
    rgbs = np.asarray(rgbs, dtype=np.uint8)
    return np.broadcast_to(rgbs[:, None, None, :], (len(rgbs), size, size, 3)).copy()
