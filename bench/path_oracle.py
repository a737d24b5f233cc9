"""How much could a better scorer gain inside the trust region? The silhouette judge along the search's path.

    .venv/bin/python bench/path_oracle.py [--seed S] [--heldout] [--json out.json]

Runs the shipped search (defaults, the paper's budget, M = 30, embedded scorer) for each judged word
and ranks, with the judge of ``bench/recognisability.py`` (the reserved silhouettes, among its
candidate words), the best formation of every iteration as well as the final, post-processed one.
Prints top-1 / top-5 of the final formations and of an *oracle* that picks, for each word, the
iteration the judge itself ranks best: no scorer that only chooses where along this path to stop
can do better. (A scorer that steered the search elsewhere in the region could; this bounds the
choice, not the region.)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from wordsets import HELDOUT_WORDS, candidates  # noqa: E402

from planner.scorers import create_scorer  # noqa: E402
from planner.search import SearchConfig  # noqa: E402
from planner.shape import search_shape_outcome  # noqa: E402
from planner.training.build import cached_dataset  # noqa: E402
from planner.training.dataset import PAPER_WORDS  # noqa: E402
from planner.training.icons import default_cache_dir  # noqa: E402
from planner.training.judge import SilhouetteJudge  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--heldout", action="store_true", help="the 30 held-out words instead of the paper's")
    ap.add_argument("--json", type=Path, default=None, help="write each word's ranks as JSON")
    args = ap.parse_args(argv)
    judge = SilhouetteJudge.from_dataset(cached_dataset(default_cache_dir()), "eval", candidates(PAPER_WORDS))
    scorer = create_scorer("embedded", device="cpu")
    words = [w for w in (HELDOUT_WORDS if args.heldout else PAPER_WORDS) if w in judge.words]
    ranks: dict[str, dict] = {}
    for w in words:
        result, outcome = search_shape_outcome(w, scorer, SearchConfig(), args.seed)
        path = [judge.judge(r.best_points, w).rank for r in outcome.history]
        ranks[w] = {"final": judge.judge(result.points, w).rank, "path": path}
        print(f"{w:<12} final {ranks[w]['final']:>3}   path {' '.join(map(str, path))}", flush=True)
    final = np.array([r["final"] for r in ranks.values()])
    best = np.array([min(r["final"], *r["path"]) for r in ranks.values()])
    print(f"\n{len(words)} words, seed {args.seed}: final top-1 {100 * np.mean(final == 1):.1f} % top-5 "
          f"{100 * np.mean(final <= 5):.1f} %; the judge's pick along the path top-1 {100 * np.mean(best == 1):.1f} % "
          f"top-5 {100 * np.mean(best <= 5):.1f} %")
    if args.json:
        args.json.write_text(json.dumps(ranks, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
