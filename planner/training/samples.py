"""Training images that look like what the planner renders.

Each silhouette becomes a pool of binary masks drawn by the planner's own renderer
(:func:`planner.render.render_formations`, the α-shape filled on white) or its canvas mapping
(:class:`planner.render.Canvas`, for exact polygons), at the scorer's image size:

* ``silhouette``: the clean outline polygon;
* ``outline``: M robots evenly on the outline (:func:`planner.contour.resample_closed`, M = 30 most
  often), joined in order, as the planner's final contour;
* ``outline-alpha``: the same robots' α-shape, at their limit α_f or a random α below it (down to
  the convex hull, α = 0), as the planner's search draws its formations;
* ``mixed``: some robots on the outline, the rest inside, α-shape as above;
* ``zoom``: a close-up that fills most of the frame (teaches the object's colour).

Masks are coloured only at batch time (``colourise``), so one pool serves every colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path as MplPath
from PIL import Image, ImageDraw

from planner.alpha import alpha_limit
from planner.contour import resample_closed
from planner.render import Canvas, render_formations

KINDS: tuple[str, ...] = ("silhouette", "outline", "outline-alpha", "mixed", "zoom")


@dataclass(frozen=True)
class SampleConfig:
    """How many and which masks each silhouette gets."""

    image_px: int = 64
    #: Variants per silhouette, by kind (same order as :data:`KINDS`).
    per_kind: tuple[int, ...] = (2, 4, 2, 3, 1)
    m_choices: tuple[int, ...] = (30, 30, 30, 20, 25, 40, 50)
    #: Share of α-shapes drawn at the formation's limit α_f (the planner's F_α); the rest use α uniform in [0, α_f).
    p_alpha_limit: float = 0.5
    scale_range: tuple[float, float] = (0.72, 1.0)
    rotate_deg: float = 12.0
    jitter: float = 0.006


def place(ring: np.ndarray, rng: np.random.Generator, cfg: SampleConfig) -> np.ndarray:
    """Random similarity transform of a normalised ring (longer side 1) that stays inside the unit square."""
    pts = ring.astype(np.float64) - 0.5
    if rng.random() < 0.5:
        pts[:, 0] = -pts[:, 0]
        pts = pts[::-1]  # keep counter-clockwise
    th = np.deg2rad(rng.uniform(-cfg.rotate_deg, cfg.rotate_deg))
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    pts = pts @ rot.T
    span = float((pts.max(axis=0) - pts.min(axis=0)).max())
    pts = pts * (rng.uniform(*cfg.scale_range) / max(span, 1e-9))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    shift = rng.uniform(-lo, 1.0 - hi) if np.all(hi - lo <= 1.0) else 0.5 - (lo + hi) / 2
    return pts + shift


def polygon_mask(ring: np.ndarray, size_px: int) -> np.ndarray:
    """The polygon ``ring`` (unit square, y up) filled as the planner's renderer fills it: (size, size) bool."""
    img = Image.new("L", (size_px, size_px), 0)
    ImageDraw.Draw(img).polygon([tuple(p) for p in Canvas(size_px).to_pixels(ring).tolist()], fill=255)
    return np.asarray(img) >= 128


def inside_points(ring: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform inside the polygon (rejection sampling in its bounding box)."""
    path = MplPath(ring)
    lo, hi = ring.min(axis=0), ring.max(axis=0)
    out = np.empty((0, 2))
    for _ in range(50):
        cand = rng.uniform(lo, hi, size=(max(4 * n, 16), 2))
        out = np.vstack([out, cand[path.contains_points(cand)]])
        if len(out) >= n:
            return out[:n]
    return np.vstack([out, rng.choice(ring, n - len(out))])[:n] if len(out) < n else out[:n]


def masks_for(ring: np.ndarray, rng: np.random.Generator, cfg: SampleConfig) -> tuple[np.ndarray, np.ndarray]:
    """All variants of one silhouette: masks (V, S, S) bool and their kind indices (V,)."""
    s = cfg.image_px
    masks: list[np.ndarray] = []
    kinds: list[int] = []
    alpha_pts: list[np.ndarray] = []
    alphas: list[float] = []
    for kind, count in zip(KINDS, cfg.per_kind, strict=True):
        for _ in range(count):
            placed = place(ring, rng, cfg)
            if kind == "silhouette":
                masks.append(polygon_mask(placed, s))
                kinds.append(KINDS.index(kind))
                continue
            if kind == "zoom":
                zoom = rng.uniform(2.0, 3.5)
                centre = inside_points(placed, 1, rng)[0]
                masks.append(polygon_mask((placed - centre) * zoom + 0.5, s))
                kinds.append(KINDS.index(kind))
                continue
            m = int(rng.choice(cfg.m_choices))
            start = int(rng.integers(len(placed)))
            if kind == "mixed":
                k = int(rng.integers(m // 3, m))
                pts = np.vstack([resample_closed(placed, k, start=start), inside_points(placed, m - k, rng)])
            else:
                pts = resample_closed(placed, m, start=start)
            pts = pts + rng.normal(0.0, cfg.jitter, size=pts.shape)
            if kind == "outline":
                masks.append(polygon_mask(pts, s))
                kinds.append(KINDS.index(kind))
            else:
                alpha_pts.append(pts)
                a_f = alpha_limit(pts)
                alphas.append(a_f if rng.random() < cfg.p_alpha_limit else float(rng.uniform(0.0, a_f)))
                kinds.append(KINDS.index(kind))
                masks.append(np.zeros((s, s), dtype=bool))  # filled below, in one batch per M
    pending = [i for i, k in enumerate(kinds) if KINDS[k] in ("outline-alpha", "mixed")]
    for j, i in enumerate(pending):
        img = render_formations(alpha_pts[j][None], np.array([alphas[j]]), (0, 0, 0), s)[0]
        masks[i] = img[..., 0] < 128
    return np.stack(masks), np.asarray(kinds, dtype=np.int8)


def near_misses(ring: np.ndarray, rng: np.random.Generator, cfg: SampleConfig) -> np.ndarray:
    """Formations that are *not* the object, (K, S, S) bool: hard negatives for the contrastive loss.

    The convex hull of 30 robots on the outline (only for clearly concave objects, solidity < 0.85:
    a heart without its notch is a blob) and the outline with 50-80 % of the robots thrown off it (σ = 0.2)
    (drawn at α_f).
    """
    from shapely.geometry import Polygon

    s = cfg.image_px
    placed = place(ring, rng, cfg)
    pts = resample_closed(placed, 30, start=int(rng.integers(len(placed))))
    out_pts, out_alpha = [], []
    poly = Polygon(ring)
    if poly.is_valid and poly.area < 0.85 * poly.convex_hull.area:
        out_pts.append(pts)
        out_alpha.append(0.0)
    broken = pts.copy()
    moved = rng.random(len(broken)) < rng.uniform(0.5, 0.8)
    broken[moved] = np.clip(broken[moved] + rng.normal(0.0, 0.2, size=(int(moved.sum()), 2)), 0.0, 1.0)
    out_pts.append(broken)
    out_alpha.append(alpha_limit(broken))
    imgs = render_formations(np.stack(out_pts), np.asarray(out_alpha), (0, 0, 0), s)
    return imgs[..., 0] < 128


def cut_outline(ring: np.ndarray, rng: np.random.Generator, cfg: SampleConfig) -> np.ndarray | None:
    """The outline with a slot or wedge cut into it, drawn as the search draws a formation of 30
    robots evenly on the cut outline (the one polygon at α_f): (S, S) bool, or ``None`` where the cut
    leaves no usable outline or does not show in the drawing.

    The formation search's favourite trick with a small scorer is a narrow cut into a plausible
    outline (a heart with a slot, a balloon with a bite): the cut outline scores higher than the
    clean one though a person sees a damaged shape. These are the negatives that teach otherwise.
    The cut starts at a random point of the outline and runs towards the centroid for 30-60 % of the
    way, 0.10-0.22 wide at the outline (a slot) or tapering to a point (a wedge); it must remove at
    least 5 % of the drawn shape, so a negative never looks like the clean outline.
    """
    from shapely.geometry import Polygon

    from planner.render import render_contours

    placed = place(ring, rng, cfg)
    poly = Polygon(placed)
    if not poly.is_valid or poly.area <= 0:
        return None
    edge = resample_closed(placed, 200, start=0)
    p = edge[int(rng.integers(len(edge)))]
    d = np.asarray(poly.centroid.coords[0]) - p
    dist = float(np.linalg.norm(d))
    if dist < 1e-6:
        return None
    d /= dist
    n = np.array([-d[1], d[0]])
    tip = p + dist * rng.uniform(0.3, 0.6) * d
    w0 = rng.uniform(0.10, 0.22) / 2
    w1 = w0 if rng.random() < 0.5 else w0 * rng.uniform(0.0, 0.3)
    start = p - 0.1 * d  # begins outside the outline
    rest = poly.difference(Polygon([start + w0 * n, tip + w1 * n, tip - w1 * n, start - w0 * n]))
    if rest.is_empty:
        return None
    if rest.geom_type != "Polygon":
        rest = max(rest.geoms, key=lambda g: g.area)
    if rest.area < 0.4 * poly.area:
        return None
    outline = np.asarray(rest.exterior.coords)[:-1]
    k = int(rng.integers(len(outline)))
    cut_pts = resample_closed(outline, 30, start=k)
    clean_pts = resample_closed(placed, 30, start=0)
    both = np.stack([cut_pts, clean_pts])
    images, rings = render_contours(both, np.array([alpha_limit(cut_pts), alpha_limit(clean_pts)]), (0, 0, 0),
                                    cfg.image_px)
    if rings[0] is None:
        return None
    cut, clean = images[0, ..., 0] < 128, images[1, ..., 0] < 128
    if (clean & ~cut).sum() < 0.05 * max(int(clean.sum()), 1):
        return None
    return cut


def colourise(masks: np.ndarray, rgb: np.ndarray, rng: np.random.Generator, jitter: int = 10) -> np.ndarray:
    """Masks (B, S, S) bool and fill colours (B, 3) uint8 -> images (B, S, S, 3) uint8 on white."""
    rgb = rgb.astype(np.int16) + rng.integers(-jitter, jitter + 1, size=rgb.shape)
    rgb = np.clip(rgb, 0, 255).astype(np.uint8)
    out = np.full((*masks.shape, 3), 255, dtype=np.uint8)
    out[masks] = np.repeat(rgb, masks.reshape(len(masks), -1).sum(axis=1), axis=0)
    return out
