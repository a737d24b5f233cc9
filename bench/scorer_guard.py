"""Does a junk-caption guard make the search's shapes more recognisable? Side-by-side montage.

    nice .venv/bin/python bench/scorer_guard.py --words heart,cat,apple,star --montage docs/scorer-guard.png

For each word the paper's search (planner.search.run_search, the paper's budget) runs twice with
the same seed: once with the planner's own objective (planner.shape.clip_objective: the similarity
to "A {colour} {word} shape"), once with a guarded objective: the α-shape drawn without holes, and
the similarity to the prompt minus the largest similarity to the junk captions the embedded model
was trained on (planner.training.train.JUNK_CAPTIONS). Prints both scores (each under the plain
objective, so they are comparable) and writes a montage: top row plain, bottom row guarded.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    """Run both searches per word; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--scorer", default="embedded", help="scorer spec")
    p.add_argument("--words", default="heart,cat,apple,star,moon,fish", help="comma-separated words")
    p.add_argument("--seed", type=int, default=0, help="search seed")
    p.add_argument("--montage", type=Path, default=None, help="write the side-by-side PNG here")
    args = p.parse_args(argv)

    from PIL import Image, ImageDraw

    from planner.alpha import alpha_shape_rings
    from planner.colours import COLOURS
    from planner.render import Canvas, render_formations
    from planner.scorers import create_scorer
    from planner.search import SearchConfig, run_search
    from planner.shape import clip_objective, make_prompt, pick_colour
    from planner.training.train import JUNK_CAPTIONS

    scorer = create_scorer(args.scorer, device="cpu")
    size = scorer.image_size
    junk = scorer.encode_texts(list(JUNK_CAPTIONS))

    def no_holes(points: np.ndarray, alphas: np.ndarray, rgb) -> np.ndarray:
        canvas = Canvas(size)
        out = np.full((len(points), size, size, 3), 255, dtype=np.uint8)
        for i in range(len(points)):
            img = Image.new("RGB", (size, size), (255, 255, 255))
            draw = ImageDraw.Draw(img)
            for ring in alpha_shape_rings(points[i], float(alphas[i]))[0]:
                draw.polygon([tuple(q) for q in canvas.to_pixels(ring).tolist()], fill=tuple(rgb))
            out[i] = np.asarray(img)
        return out

    def guarded(prompt: str, rgb):
        text = scorer.encode_texts([prompt])[0]

        def objective(points: np.ndarray, alphas: np.ndarray) -> np.ndarray:
            out = []
            for s in range(0, len(points), scorer.batch_size):
                emb = scorer.encode_images(no_holes(points[s:s + scorer.batch_size], alphas[s:s + scorer.batch_size], rgb))
                out.append(emb @ text - (emb @ junk.T).max(axis=1))
            return np.concatenate(out).astype(np.float64)

        return objective

    tiles: list[list[np.ndarray]] = [[], []]
    words = [w.strip() for w in args.words.split(",") if w.strip()]
    print(f"{'word':<12} {'prompt':<28} {'plain: CS':>10} {'guarded: CS':>12} {'s':>6}")
    for word in words:
        colour = pick_colour(scorer, word)
        prompt = make_prompt(colour, word)
        rgb = COLOURS[colour]
        plain_obj = clip_objective(scorer, prompt, rgb)
        t0 = time.perf_counter()
        plain = run_search(plain_obj, SearchConfig(), args.seed)
        guard = run_search(guarded(prompt, rgb), SearchConfig(), args.seed)
        cs = [float(plain_obj(o.points[None], np.array([o.alpha]))[0]) for o in (plain, guard)]
        print(f"{word:<12} {prompt:<28} {cs[0]:10.3f} {cs[1]:12.3f} {time.perf_counter() - t0:6.1f}")
        for row, o in enumerate((plain, guard)):
            tiles[row].append(render_formations(o.points[None], np.array([o.alpha]), rgb, 128)[0])
    if args.montage:
        rows = [np.concatenate(t, axis=1) for t in tiles]
        sep = np.full((4, rows[0].shape[1], 3), 160, dtype=np.uint8)
        img = Image.fromarray(np.concatenate([rows[0], sep, rows[1]], axis=0))
        draw = ImageDraw.Draw(img)
        for k, word in enumerate(words):
            draw.text((k * 128 + 4, 2), word, fill=(0, 0, 0))
        draw.text((2, 118), "plain", fill=(90, 90, 90))
        draw.text((2, 250), "guarded", fill=(90, 90, 90))
        tmp = args.montage.with_name(args.montage.stem + ".tmp.png")
        img.save(tmp)
        tmp.replace(args.montage)
        print(f"montage: {args.montage}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
