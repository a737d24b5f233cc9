"""Which of a word's library outlines should come first (be the search's anchor)? Ranking rules
compared on words the tests never use, judged by the *validation* split.

    .venv/bin/python bench/library_ranking.py [--cache DIR]

For every training word that has validation silhouettes and is neither a paper word nor a held-out
word (bench/wordsets.py), the builder's candidates (planner.training.library.typical) are described
by their leave-one-out training rank and IoU (what the shipped builder sorts by), their typicality
(mean IoU with the word's training silhouettes), a notch measure (area over the area of its
morphological closing) and how well the 30-drone ordered formation keeps the outline (polygon IoU).
Each rule puts one candidate first; the validation-split judge (silhouettes the builder never saw)
ranks that formation's word among the validation words. Prints top-1 / top-5 of the first outline
and the top-5 of the better of the first two (the library keeps two).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy import ndimage
from shapely.geometry import Polygon

sys.path.insert(0, str(Path(__file__).resolve().parent))

from wordsets import HELDOUT_WORDS  # noqa: E402

from planner.contour import resample_closed  # noqa: E402
from planner.library import normalise_outline, simple_formation  # noqa: E402
from planner.training.dataset import PAPER_WORDS  # noqa: E402
from planner.training.judge import SilhouetteJudge, normalised_mask  # noqa: E402
from planner.training.library import CANDIDATES, JUDGE_DRONES, recognisability, typical  # noqa: E402

Row = dict[str, float]
RULES: dict[str, Callable[[Row], tuple[float, ...]]] = {
    "shipped: training rank, then best IoU": lambda r: (r["rank"], -r["best"]),
    "training rank, then typicality": lambda r: (r["rank"], -r["mean"]),
    "rank <= 5 alike, then typicality": lambda r: (max(r["rank"], 5), -r["mean"]),
    "rank <= 5 alike, then typicality x notches": lambda r: (max(r["rank"], 5), -r["mean"] * r["closed"]),
    "typicality alone": lambda r: (-r["mean"],),
    "formation keeps < 0.93 of outline last": lambda r: (r["kept"] < 0.93, r["rank"], -r["best"]),
    "training rank, then formation kept": lambda r: (r["rank"], -r["kept"]),
}


def _masks(rings: list[np.ndarray]) -> np.ndarray:
    return np.stack([normalised_mask(r).reshape(-1) for r in rings]).astype(np.float64)


def describe(judge: SilhouetteJudge, vjudge: SilhouetteJudge, word: str, rings: list[np.ndarray], own0: int) -> list[Row]:
    """The candidates of ``word`` with their features and validation rank."""
    all_masks = _masks(rings)
    rows = []
    for k in typical(rings, CANDIDATES):
        outline = normalise_outline(rings[k])
        formation = resample_closed(outline, JUDGE_DRONES, start=0)
        rank, best = recognisability(judge, formation, word, own0 + k)
        m = normalised_mask(outline)
        inter = all_masks @ m.reshape(-1)
        mean = float(np.mean(inter / np.maximum(all_masks.sum(axis=1) + m.sum() - inter, 1.0)))
        closed = float(m.sum() / max(ndimage.binary_closing(np.pad(m, 4), iterations=2)[4:-4, 4:-4].sum(), 1))
        ordered = simple_formation(outline, JUDGE_DRONES)
        a = Polygon(outline).buffer(0)
        kept = 0.0 if ordered is None else a.intersection(Polygon(ordered).buffer(0)).area / a.union(Polygon(ordered).buffer(0)).area
        scores = vjudge.word_scores(formation)
        vrank = int((scores > scores[vjudge.words.index(word)]).sum()) + 1
        rows.append({"rank": rank, "best": best, "mean": mean, "closed": closed, "kept": kept, "vrank": vrank})
    return rows


def main(argv: list[str] | None = None) -> int:
    from planner.training.build import cached_dataset
    from planner.training.icons import default_cache_dir

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", type=Path, default=default_cache_dir(), help="the training cache (dataset)")
    args = ap.parse_args(argv)
    ds = cached_dataset(args.cache)
    train: dict[str, list[np.ndarray]] = {}
    val: dict[str, list[np.ndarray]] = {}
    for i in ds.indices("train"):
        train.setdefault(ds.words[i], []).append(ds.rings[i])
    for i in ds.indices("val"):
        val.setdefault(ds.words[i], []).append(ds.rings[i])
    judge, vjudge = SilhouetteJudge(train), SilhouetteJudge(val)
    tested = set(PAPER_WORDS) | set(HELDOUT_WORDS)
    words = [w for w in sorted(val) if w in train and w not in tested]
    firsts: dict[str, list[int]] = {name: [] for name in RULES}
    pairs: dict[str, list[int]] = {name: [] for name in RULES}
    for w in words:
        rows = describe(judge, vjudge, w, train[w], judge.first_index(w))
        for name, key in RULES.items():
            ordered = sorted(rows, key=key)
            firsts[name].append(int(ordered[0]["vrank"]))
            pairs[name].append(int(min(r["vrank"] for r in ordered[:2])))
    print(f"{len(words)} words (neither paper nor held-out), judged among the {len(vjudge.words)} validation words")
    print(f"{'rule':46s} {'first top-1':>11s} {'first top-5':>11s} {'best of 2, top-5':>17s}")
    for name in RULES:
        a, b = np.array(firsts[name]), np.array(pairs[name])
        print(f"{name:46s} {100 * np.mean(a == 1):10.1f}% {100 * np.mean(a <= 5):10.1f}% {100 * np.mean(b <= 5):16.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
