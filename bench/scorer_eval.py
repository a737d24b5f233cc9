"""Embedded-scorer figures: encoding speed, zero-shot retrieval on held-out icons, colour picks.

    nice .venv/bin/python bench/scorer_eval.py                       # the shipped embedded model
    nice .venv/bin/python bench/scorer_eval.py --scorer embedded:NAME --json out.json

Retrieval ranks each held-out icon (drawn as the planner draws: its outline polygon, or 30 robots
evenly on the outline) against "A {word} shape" for the paper's 50 words and for the 500 most
frequent training words. Splits: ``val`` (the training sets' held-out designs, near-duplicates
removed before the split) and ``eval`` (the reserved sets fluent-emoji-flat, fluent-emoji-high-contrast
and openmoji, never trained on). Speed: the paper's budget for one word, 500 formations x 15
iterations of M = 30 robots, rendered by the planner's renderer and encoded.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    """Print the figures; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--scorer", default="embedded", help="scorer spec")
    p.add_argument("--cache", type=Path, default=None, help="icon cache (default ~/.cache/clipswarm)")
    p.add_argument("--seed", type=int, default=0, help="dataset split seed (must match the build)")
    p.add_argument("--vocab", type=int, default=500, help="size of the large vocabulary")
    p.add_argument("--threads", type=int, default=2, help="torch threads")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = p.parse_args(argv)

    import torch

    from planner.render import render_formations
    from planner.scorers import create_scorer
    from planner.training import evaluate as ev
    from planner.training.build import dataset_path
    from planner.training.dataset import DatasetConfig, SilhouetteDataset, build_dataset
    from planner.training.icons import default_cache_dir

    torch.set_num_threads(args.threads)
    cache = args.cache or default_cache_dir()
    dcfg = DatasetConfig(seed=args.seed)
    ds_path = dataset_path(cache, dcfg)
    ds = SilhouetteDataset.load(ds_path) if ds_path.is_file() else build_dataset(cache, dcfg)
    scorer = create_scorer(args.scorer, device="cpu")
    fig: dict = {"scorer": args.scorer, "threads": args.threads, "dataset": ds.stats}

    # Speed: encoding alone, and the paper's per-word budget (render + encode).
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 1, size=(500, 30, 2))
    imgs = render_formations(pts, np.full(500, 2.0), (255, 0, 0), scorer.image_size)
    scorer.encode_images(imgs[:64])
    t0 = time.perf_counter()
    scorer.encode_images(imgs)
    enc_rate = len(imgs) / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for _ in range(15):
        pts = rng.uniform(0, 1, size=(500, 30, 2))
        batch = render_formations(pts, np.full(500, 2.0), (255, 0, 0), scorer.image_size)
        scorer.similarity("A red heart shape", batch)
    word_s = time.perf_counter() - t0
    fig["encode_img_per_s"] = round(enc_rate)
    fig["paper_budget_s_per_word"] = round(word_s, 2)
    print(f"scorer {args.scorer}: image size {scorer.image_size}, {args.threads} threads")
    print(f"encode_images: {enc_rate:,.0f} images/s (batch {scorer.batch_size})")
    print(f"paper budget, 500 formations x 15 iterations, render + score: {word_s:.1f} s per word")

    vocab = ev.top_vocabulary(ds, args.vocab)
    print("\nzero-shot retrieval (top-1 / top-5), caption 'A {word} shape'")
    print(f"{'split':<6} {'drawn as':<11} {'50 words':>22} {f'{len(vocab)} words':>22}")
    fig["retrieval"] = {}
    for split in ("val", "eval"):
        for mode in ("silhouette", "outline30"):
            r50 = ev.retrieval(scorer, ds, split, list(ev.PAPER_WORDS), mode)
            rv = ev.retrieval(scorer, ds, split, vocab, mode)
            fig["retrieval"][f"{split}/{mode}"] = {"50": r50.__dict__, str(len(vocab)): rv.__dict__}
            print(f"{split:<6} {mode:<11} {r50.top1:6.1%} / {r50.top5:6.1%} (n={r50.n_images:4d})"
                  f" {rv.top1:6.1%} / {rv.top5:6.1%} (n={rv.n_images:4d})")

    picks = ev.colour_picks(scorer, ev.PAPER_WORDS)
    fig["colour_picks"] = picks
    emoji = {w: ev.COLOUR_NAMES[c] for w, c in ds.word_colours.items() if w in picks}
    print("\ncolour picks (the paper's rule: bare word vs 10 solid colour images)")
    print(f"{'word':<12} {'pick':<8} {'paper':<8} {'emoji vote':<10}")
    for w in ev.PAPER_WORDS:
        print(f"{w:<12} {picks[w]:<8} {ev.PAPER_COLOURS.get(w, ''):<8} {emoji.get(w, ''):<10}")
    agree = [w for w in ev.PAPER_COLOURS if picks[w] == ev.PAPER_COLOURS[w]]
    with_vote = [w for w in emoji if w in picks]
    vote_agree = [w for w in with_vote if picks[w] == emoji[w]]
    print(f"agrees with the paper on {len(agree)}/{len(ev.PAPER_COLOURS)}: {', '.join(agree)}")
    print(f"agrees with the emoji colour vote on {len(vote_agree)}/{len(with_vote)} words that have one")
    fig["colour_agree_paper"] = len(agree)
    fig["colour_agree_emoji"] = [len(vote_agree), len(with_vote)]
    if args.json:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(fig, indent=1), encoding="utf-8")
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
