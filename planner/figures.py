"""Pictures of a word's search: the paper's Fig. 5 row (pool, best at it = 1, 7, 15, final drones)."""

from __future__ import annotations

import numpy as np

from planner.render import Canvas, render_formation, render_formations
from planner.search import SearchOutcome
from planner.shape import ShapeResult
from shows.plots import figure_png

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


def shape_row_png(result: ShapeResult, outcome: SearchOutcome) -> bytes:
    """The PNG bytes of the row for one word."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its = shown_iterations(len(outcome.history))
    fig, axes = plt.subplots(1, 2 + len(its), figsize=(2.4 * (2 + len(its)), 2.9), dpi=100)
    axes[0].imshow(pool_mosaic(outcome, result.colour_rgb))
    axes[0].set_title("initialisation pool", fontsize=9)
    for ax, it in zip(axes[1:], its, strict=False):
        rec = outcome.history[it - 1]
        ax.imshow(render_formation(rec.best_points, rec.best_alpha, result.colour_rgb, FIG_PX, one_polygon=True))
        ax.set_title(f"it = {it}   CS {rec.best:.3f}", fontsize=9)
    ax = axes[-1]
    canvas = Canvas(FIG_PX)
    ring = canvas.to_pixels(np.vstack([result.points, result.points[:1]]))
    ax.imshow(np.full((FIG_PX, FIG_PX, 3), 255, dtype=np.uint8))
    ax.plot(ring[:, 0], ring[:, 1], "-", color="0.8", lw=1)
    px = canvas.to_pixels(result.points)
    ax.scatter(px[:, 0], px[:, 1], s=14, color=np.array(result.colour_rgb) / 255, edgecolors="k", linewidths=0.4)
    ax.set_title(f"{len(result.points)} drones", fontsize=9)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"“{result.word}” → “{result.prompt}”  ({result.scorer})", fontsize=10)
    fig.tight_layout()
    return figure_png(fig)
