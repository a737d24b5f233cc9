"""Pick the shape library (:mod:`planner.library`) from the training split and write it.

    .venv/bin/python -m planner.training.library     # writes planner/embedded/shape-library.npz

Per training word, the most typical silhouette (highest mean mask IoU with the word's other
training silhouettes) and, where the word has one, the most typical of those that differ from it
(IoU under :data:`DISTINCT_IOU`). Only the ``train`` split is used: the validation icons and the
reserved evaluation sets stay unseen. Seconds, from the cached dataset (built if missing).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from planner.library import LIBRARY_PATH, normalise_outline, save_library
from planner.training.judge import normalised_mask

PER_WORD = 2
DISTINCT_IOU = 0.8


def typical(rings: list[np.ndarray], per_word: int = PER_WORD) -> list[int]:
    """Indices of up to ``per_word`` typical, mutually distinct rings (see the module docstring)."""
    masks = np.stack([normalised_mask(r).reshape(-1) for r in rings]).astype(np.float64)
    inter = masks @ masks.T
    area = masks.sum(axis=1)
    iou = inter / np.maximum(area[:, None] + area[None, :] - inter, 1.0)
    n = len(rings)
    mean = (iou.sum(axis=1) - 1.0) / max(n - 1, 1)
    chosen: list[int] = []
    for i in np.argsort(-mean, kind="stable"):
        if len(chosen) == per_word:
            break
        if all(iou[i, j] < DISTINCT_IOU for j in chosen):
            chosen.append(int(i))
    return chosen


def build_library(ds, per_word: int = PER_WORD) -> tuple[np.ndarray, list[str]]:
    """Outlines (K, P, 2) and their words from the dataset's train split."""
    by_word: dict[str, list[np.ndarray]] = {}
    for i in ds.indices("train"):
        by_word.setdefault(ds.words[i], []).append(ds.rings[i])
    outlines, words = [], []
    for w in sorted(by_word):
        for k in typical(by_word[w], per_word):
            outlines.append(normalise_outline(by_word[w][k]))
            words.append(w)
    return np.stack(outlines), words


def main(argv: list[str] | None = None) -> int:
    from planner.training.build import cached_dataset
    from planner.training.icons import default_cache_dir

    ap = argparse.ArgumentParser(prog="python -m planner.training.library", description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", type=Path, default=default_cache_dir(), help="download and dataset cache")
    ap.add_argument("--out", type=Path, default=LIBRARY_PATH, help="library file")
    ap.add_argument("--per-word", type=int, default=PER_WORD, help="outlines per training word")
    args = ap.parse_args(argv)
    if args.per_word < 1:
        print("library: --per-word must be >= 1", file=sys.stderr)
        return 2
    outlines, words = build_library(cached_dataset(args.cache), args.per_word)
    save_library(outlines, words, args.out)
    print(f"library: {len(words)} outlines of {len(set(words))} words -> {args.out} "
          f"({args.out.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
