"""Pick the shape library (:mod:`planner.library`) from the training split and write it.

    .venv/bin/python -m planner.training.library     # writes planner/embedded/shape-library.npz

Per training word, up to :data:`CANDIDATES` typical, mutually distinct silhouettes (highest mean
mask IoU with the word's other training silhouettes, IoU with each other under
:data:`DISTINCT_IOU`) are resampled to :data:`JUDGE_DRONES` drones, the way a formation flies them,
and ranked by how recognisable they are *among the training silhouettes of every word*: a
silhouette judge (:class:`planner.training.judge.SilhouetteJudge`) over the whole train split,
leaving the candidate's own icon out, ranks the candidate's word among all training words. The
:data:`PER_WORD` best (lowest rank, then highest IoU with the word) are kept, most recognisable
first: the search's anchor for a word is its first outline. Only the ``train`` split is used: the
validation icons and the reserved evaluation sets stay unseen. A minute, from the cached dataset
(built if missing).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from planner.contour import resample_closed
from planner.library import (
    LIBRARY_PATH,
    STORED_DRONES,
    normalise_outline,
    save_library,
    save_stored_formations,
)
from planner.training.judge import SilhouetteJudge, normalised_mask

PER_WORD = 2
DISTINCT_IOU = 0.8
#: Typical silhouettes per word considered, and the drones of the formation they are judged as.
CANDIDATES = 4
JUDGE_DRONES = 30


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


def recognisability(judge: SilhouetteJudge, ring: np.ndarray, word: str, own: int) -> tuple[int, float]:
    """(rank of ``word``, IoU with it) for ``ring`` among the judge's words, leaving out the judge's
    silhouette number ``own`` (the candidate's own icon, which would match it exactly)."""
    scores = judge.word_scores(ring, exclude=own)
    iou = float(scores[judge.words.index(word)])
    return int((scores > iou).sum()) + 1, iou


def build_library(ds, per_word: int = PER_WORD) -> tuple[np.ndarray, list[str]]:
    """Outlines (K, P, 2) and their words from the dataset's train split, most recognisable first."""
    by_word: dict[str, list[np.ndarray]] = {}
    for i in ds.indices("train"):
        by_word.setdefault(ds.words[i], []).append(ds.rings[i])
    judge = SilhouetteJudge(by_word)
    first = {w: judge.first_index(w) for w in judge.words}
    outlines, words = [], []
    for w in sorted(by_word):
        rings = by_word[w]
        cands = typical(rings, max(per_word, CANDIDATES))
        keys = {k: recognisability(judge, resample_closed(normalise_outline(rings[k]), JUDGE_DRONES, start=0), w,
                                   first[w] + k) for k in cands}
        for k in sorted(cands, key=lambda k: (keys[k][0], -keys[k][1]))[:per_word]:
            outlines.append(normalise_outline(rings[k]))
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
    stored = save_stored_formations(args.out)
    print(f"library: {len(words)} outlines of {len(set(words))} words -> {args.out} "
          f"({args.out.stat().st_size / 1e3:.0f} kB); formations for {', '.join(map(str, STORED_DRONES))} drones "
          f"worked out ahead -> {stored}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
