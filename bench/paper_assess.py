"""The paper's experiment A ("Assessing the algorithm") on its 50-word test set.

Prints the per-word table (best similarity at it = 1, 7, 15 and the improvement P_w, like the
paper's Table I), the AoI, seconds per word, evaluations per second, and the ratio of the
pipeline's evaluation rate to the scorer's bare image-encoding rate at the same batch size
(1.0 would mean rendering and search cost nothing). Also scores each word against a baseline of
the 5 predefined shapes, and can write a montage PNG of the final formations.

    .venv/bin/python bench/paper_assess.py --scorer embedded
    .venv/bin/python bench/paper_assess.py --scorer openclip:ViT-B-32/random --words 3 --population 100 --iterations 3
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from planner.colours import COLOURS  # noqa: E402
from planner.contour import resample_closed  # noqa: E402
from planner.render import Canvas, render_formations, render_polygon  # noqa: E402
from planner.scorers import create_scorer  # noqa: E402
from planner.search import PREDEFINED_SHAPES, SearchConfig  # noqa: E402
from planner.shape import search_shape_outcome  # noqa: E402
from planner.training.dataset import PAPER_WORDS  # noqa: E402  (the paper's test set)
from shows.io import write_atomic  # noqa: E402
from shows.plots import figure_png  # noqa: E402


def pipeline_vs_bare(scorer, batch: int, rounds: int = 5) -> tuple[float, float]:
    """Images/s of the bare encoder and of render+encode (the search objective), measured in
    alternating rounds on the same random formations so that load from other processes hits both
    alike; returns the medians (bare, pipeline)."""
    from planner.shape import clip_objective

    pts = np.random.default_rng(0).uniform(size=(batch, 30, 2))
    alphas = np.zeros(batch)
    imgs = render_formations(pts, alphas, (255, 0, 0), scorer.image_size)
    scorer.encode_images(imgs[: min(batch, 8)])  # warm-up
    bare, pipe = [], []
    for _ in range(rounds):
        t = time.perf_counter()
        scorer.encode_images(imgs)
        bare.append(batch / (time.perf_counter() - t))
        objective = clip_objective(scorer, "A red apple shape", (255, 0, 0))  # a fresh cache: every image drawn and encoded
        t = time.perf_counter()
        objective(pts, alphas)
        pipe.append(batch / (time.perf_counter() - t))
    return float(np.median(bare)), float(np.median(pipe))


def baseline_score(scorer, prompt: str, rgb, m: int) -> float:
    """Best similarity among the 5 clean predefined shapes (the paper's warm start alone)."""
    pts = np.stack([resample_closed(o, m, start=0) for o in PREDEFINED_SHAPES.values()])
    return float(scorer.similarity(prompt, render_formations(pts, np.zeros(len(pts)), rgb, scorer.image_size, one_polygon=True)).max())


def montage_png(rows: list[dict], path: Path, cols: int = 10, px: int = 96, titles: list[str] | None = None) -> None:
    """One tile per word: the final formation's filled contour with its drones, titled by its word
    (or by ``titles``, one per row)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_rows = -(-len(rows) // cols)
    fig, axes = plt.subplots(n_rows, cols, figsize=(1.3 * cols, 1.45 * n_rows), dpi=110, squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for i, (ax, row) in enumerate(zip(axes.ravel(), rows, strict=False)):
        pts = np.array(row["points"])
        ax.imshow(render_polygon(pts, tuple(row["colour_rgb"]), px), alpha=0.55)
        p = Canvas(px).to_pixels(pts)
        ax.scatter(p[:, 0], p[:, 1], s=3, c="k")
        ax.set_title(row["word"] if titles is None else titles[i], fontsize=7 if titles is None else 9)
    fig.tight_layout()
    write_atomic(path, figure_png(fig))


def keeping_corners(result, outcome, m: int):
    """``result`` with an ordered formation's final drones kept on its corners (bench/keep_corners.py)."""
    import dataclasses

    from keep_corners import resample_keeping_corners

    from planner.alpha import ORDERED, contour_ring

    if outcome.alpha != ORDERED:
        return result
    return dataclasses.replace(result, points=resample_keeping_corners(contour_ring(outcome.points, outcome.alpha), m))


def flown_iou(outcome, points: np.ndarray, size: int) -> float:
    """How much of the scored shape the drones fly: the normalised-mask IoU (position and size taken
    out, as the trust region and the judge compare) of the best formation's contour, the one CLIP
    scored, with the polygon through the final drones."""
    from planner.alpha import contour_ring
    from planner.render import normalised_mask
    from planner.shape import mask_iou

    scored = normalised_mask(contour_ring(outcome.points, outcome.alpha), size).reshape(-1)
    return float(mask_iou(normalised_mask(points, size).reshape(1, -1), scored)[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scorer", default="embedded")
    ap.add_argument("--words", type=int, default=len(PAPER_WORDS), help="first K words of the test set")
    ap.add_argument("--word-list", default=None, help="comma-separated words instead of the paper's")
    ap.add_argument("--heldout", action="store_true", help="the 30 held-out words of bench/wordsets.py instead of the paper's")
    ap.add_argument("--population", type=int, default=500)
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--n-best", type=int, default=50)
    ap.add_argument("--drones", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--min-gap", type=float, default=SearchConfig.min_gap, help="legibility guard (0: the paper's plain similarity)")
    ap.add_argument("--library", type=int, default=SearchConfig.library, help="1: the shape library joins F^0 (0: the paper's 5 shapes only)")
    ap.add_argument("--trust-iou", type=float, default=SearchConfig.trust_iou, help="trust region around the anchor outline (0: free search)")
    ap.add_argument("--keep-corners", action="store_true",
                    help="session 12's try (bench/keep_corners.py): an ordered formation's final drones kept on its corners")
    ap.add_argument("--montage", type=Path, default=None, help="write a montage PNG of the final formations")
    ap.add_argument("--json", type=Path, default=None, help="write every figure as JSON")
    args = ap.parse_args(argv)

    if args.heldout:
        from wordsets import HELDOUT_WORDS

        words = list(HELDOUT_WORDS)
    else:
        words = args.word_list.split(",") if args.word_list else PAPER_WORDS[: args.words]
    cfg = SearchConfig(drones=args.drones, population=args.population, iterations=args.iterations, n_best=min(args.n_best, args.population),
                       min_gap=args.min_gap, library=args.library, trust_iou=args.trust_iou)
    t0 = time.perf_counter()
    scorer = create_scorer(args.scorer)
    load_s = time.perf_counter() - t0
    import torch

    print(f"scorer {scorer.id} on {scorer.device} ({torch.get_num_threads()} threads), image {scorer.image_size}px, loaded in {load_s:.1f} s")
    print(f"budget: N={cfg.population}, iterations={cfg.iterations}, M={cfg.drones}, b={cfg.n_best}, seed={args.seed}")
    mid = max(1, round(cfg.iterations * 7 / 15))
    print(f"\n{'word':<12}{'colour':<9}{'it=1':>7}{f'it={mid}':>7}{f'it={cfg.iterations}':>7}{'P_w %':>8}{'5-shape':>9}{'s/word':>8}")
    rows, evals, search_s = [], 0, 0.0
    for word in words:
        t = time.perf_counter()
        result, outcome = search_shape_outcome(word, scorer, cfg, args.seed)
        dt = time.perf_counter() - t
        if args.keep_corners:
            result = keeping_corners(result, outcome, cfg.drones)
        search_s += dt
        evals += outcome.evaluations
        best = [r.best for r in outcome.history]
        p_w = (best[-1] - best[0]) / best[0]
        base = baseline_score(scorer, result.prompt, result.colour_rgb, cfg.drones)
        rows.append({"word": result.word, "colour": result.colour, "colour_rgb": list(COLOURS[result.colour]),
                     "best": best, "p_w": p_w, "baseline_5_shapes": base, "seconds": dt,
                     "points": result.points.tolist(), "prompt": result.prompt, "anchor": result.anchor,
                     "flown_iou": flown_iou(outcome, result.points, scorer.image_size)})
        print(f"{word:<12}{result.colour:<9}{best[0]:7.3f}{best[mid - 1]:7.3f}{best[-1]:7.3f}{100 * p_w:8.2f}{base:9.3f}{dt:8.1f}", flush=True)
    # P_w is a ratio to the first iteration's best: undefined where a penalty (legibility guard, trust
    # region) pushes that best to zero or below, so those words are left out of the AoI and counted
    flown = np.array([r["flown_iou"] for r in rows])
    print(f"flown contour against the scored one (normalised-mask IoU): median {np.median(flown):.3f}, "
          f"lowest {flown.min():.3f}, below 0.95 for {int((flown < 0.95).sum())} of {len(flown)} words")
    defined = [r["p_w"] for r in rows if r["best"][0] > 0]
    aoi = float(np.mean(defined)) if defined else float("nan")
    rate = evals / search_s
    bare, pipe = pipeline_vs_bare(scorer, cfg.population)
    wins = sum(r["best"][-1] > r["baseline_5_shapes"] for r in rows)
    print(f"\nAoI (average improvement it=1 -> it={cfg.iterations}): {100 * aoi:.2f} % over {len(defined)} of "
          f"{len(rows)} words   (paper, ViT-B-32/openai: 10.15 %)")
    print(f"seconds per word: {search_s / len(rows):.2f}   evaluations: {evals}   pipeline: {rate:.0f} evaluations/s")
    print(f"N={cfg.population} formations, alternating rounds: bare encoder {bare:.0f} images/s, "
          f"render+encode {pipe:.0f} images/s, ratio {pipe / bare:.2f}")
    print(f"search beats the 5-shape baseline on {wins}/{len(rows)} words")
    if args.montage:
        montage_png(rows, args.montage)
        print(f"montage: {args.montage}")
    if args.json:
        summary = {"scorer": scorer.id, "settings": cfg.to_dict(), "aoi": aoi, "evaluations_per_s": rate,
                   "bare_images_per_s": bare, "render_encode_images_per_s": pipe, "seconds_per_word": search_s / len(rows), "words": rows}
        args.json.write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
