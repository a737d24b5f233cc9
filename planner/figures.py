"""Pictures of a word's search: the paper's Fig. 5 row (pool, best at it = 1, 7, 15, final drones)."""

from __future__ import annotations

import numpy as np

from planner.render import Canvas, render_formation, render_formations
from planner.search import SearchOutcome
from planner.shape import ShapeResult

FIG_PX = 160


def shown_iterations(iterations: int) -> list[int]:
    """The iterations shown in the row: 1, 7 and 15 for the paper's 15, scaled for other budgets."""
    picks = [1, max(1, round(iterations * 7 / 15)), iterations]
    return sorted(dict.fromkeys(picks))


def pool_mosaic(outcome: SearchOutcome, rgb: tuple[int, int, int], tiles: int = 4) -> np.ndarray:
    """A tiles × tiles mosaic of the initialisation pool, predefined shapes first then random ones."""
    n, k = len(outcome.init_points), outcome.init_predefined
    half = tiles * tiles // 2
    shapes = np.linspace(0, k - 1, min(k, half)).astype(int) if k else np.zeros(0, int)
    randoms = np.linspace(k, n - 1, min(n - k, tiles * tiles - len(shapes))).astype(int) if n > k else np.zeros(0, int)
    idx = np.concatenate([shapes, randoms])
    tile = FIG_PX // tiles
    imgs = render_formations(outcome.init_points[idx], outcome.init_alphas[idx], rgb, tile, one_polygon=True)
    mosaic = np.full((tile * tiles, tile * tiles, 3), 255, dtype=np.uint8)
    for k, img in enumerate(imgs):
        r, c = divmod(k, tiles)
        mosaic[r * tile : (r + 1) * tile, c * tile : (c + 1) * tile] = img
    return mosaic


#: the row's layout in pixels: the gap around a panel, the height of a panel's title and of the row's heading
TILE_GAP, TITLE_PX, HEADER_PX = 12, 18, 24


def row_font(size: int):
    """DejaVu Sans at ``size`` px (matplotlib's copy, found without importing matplotlib), else
    Pillow's built-in font; either draws the row's quotes and arrow."""
    import importlib.util
    from pathlib import Path

    from PIL import ImageFont

    spec = importlib.util.find_spec("matplotlib")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        path = Path(folder) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
        if path.is_file():
            return ImageFont.truetype(str(path), size)
    return ImageFont.load_default(size)


def drones_panel(result: ShapeResult) -> np.ndarray:
    """(FIG_PX, FIG_PX, 3) uint8: the final drones as dots in their colour, on the grey contour."""
    from PIL import Image, ImageDraw

    img = Image.new("RGB", (FIG_PX, FIG_PX), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    px = [tuple(p) for p in Canvas(FIG_PX).to_pixels(result.points).tolist()]
    draw.line([*px, px[0]], fill=(204, 204, 204), width=1)
    r = 2.6
    for x, y in px:
        draw.ellipse([x - r, y - r, x + r, y + r], fill=tuple(result.colour_rgb), outline=(0, 0, 0))
    return np.asarray(img)


def shape_row_png(result: ShapeResult, outcome: SearchOutcome) -> bytes:
    """The PNG bytes of the row for one word: pool, best at the shown iterations, final drones."""
    import io

    from PIL import Image, ImageDraw

    its = shown_iterations(len(outcome.history))
    panels = [(pool_mosaic(outcome, result.colour_rgb), "initialisation pool")]
    for it in its:
        rec = outcome.history[it - 1]
        img = render_formation(rec.best_points, rec.best_alpha, result.colour_rgb, FIG_PX, one_polygon=True)
        panels.append((img, f"it = {it}   CS {rec.best:.3f}"))
    panels.append((drones_panel(result), f"{len(result.points)} drones"))
    cell = FIG_PX + 2 * TILE_GAP
    row = Image.new("RGB", (cell * len(panels), HEADER_PX + TITLE_PX + cell), (255, 255, 255))
    draw = ImageDraw.Draw(row)
    small, big = row_font(12), row_font(14)
    for k, (img, title) in enumerate(panels):
        x, y = k * cell + TILE_GAP, HEADER_PX + TITLE_PX
        row.paste(Image.fromarray(img), (x, y))
        draw.rectangle([x - 1, y - 1, x + FIG_PX, y + FIG_PX], outline=(0, 0, 0))
        draw.text((x + FIG_PX / 2, y - 4), title, fill=(0, 0, 0), font=small, anchor="ms")
    heading = f"“{result.word}” → “{result.prompt}”  ({result.scorer})"
    draw.text((row.width / 2, HEADER_PX - 4), heading, fill=(0, 0, 0), font=big, anchor="ms")
    buf = io.BytesIO()
    row.save(buf, format="PNG")
    return buf.getvalue()
