"""Record the search's results (final formations, α, scores, histories) and compare two records.

Made to show that a speed-up of the search changes nothing: record before the change, record
after, compare (formations and α must be equal to the bit, scores and histories to 1e-6).

    .venv/bin/python bench/search_reference.py record before.json --words apple,heart,xylophone --seeds 0,1
    .venv/bin/python bench/search_reference.py record after.json --words apple,heart,xylophone --seeds 0,1
    .venv/bin/python bench/search_reference.py compare before.json after.json

Settings recorded: the paper's (``library=0, min_gap=0, trust_iou=0``), the defaults, and the library
without a trust region; ``--population/--iterations/--n-best`` for a smaller budget.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SETTINGS = {
    "paper": dict(library=0, min_gap=0.0, trust_iou=0.0),
    "defaults": {},
    "lib_free": dict(trust_iou=0.0),
}


def record(args: argparse.Namespace) -> int:
    from planner.scorers import create_scorer
    from planner.search import SearchConfig
    from planner.shape import search_shape_outcome

    scorer = create_scorer(args.scorer)
    rows = []
    for name, overrides in SETTINGS.items():
        cfg = SearchConfig(**overrides, population=args.population, iterations=args.iterations,
                           n_best=min(args.n_best, args.population))
        for word in args.words.split(","):
            for seed in (int(s) for s in args.seeds.split(",")):
                t = time.perf_counter()
                res, out = search_shape_outcome(word, scorer, cfg, seed)
                dt = time.perf_counter() - t
                rows.append(dict(setting=name, word=word, seed=seed, seconds=dt, score=out.score, alpha=out.alpha,
                                 formation=out.points.tolist(), points=res.points.tolist(), evaluations=out.evaluations,
                                 history=[[r.best, r.mean] for r in out.history]))
                print(f"{name:<9}{word:<12}{seed:<3}{dt:6.2f} s  score {out.score:.6f}", flush=True)
    Path(args.out).write_text(json.dumps(rows))
    return 0


def compare(args: argparse.Namespace) -> int:
    a = json.loads(Path(args.before).read_text())
    b = json.loads(Path(args.after).read_text())
    bad = 0
    for x, y in zip(a, b, strict=True):
        if (x["setting"], x["word"], x["seed"]) != (y["setting"], y["word"], y["seed"]):
            print("the records hold different runs")
            return 2
        df = float(np.abs(np.array(x["formation"]) - np.array(y["formation"])).max())
        dp = float(np.abs(np.array(x["points"]) - np.array(y["points"])).max())
        ds = abs(x["score"] - y["score"])
        dh = float(np.abs(np.array(x["history"]) - np.array(y["history"])).max())
        same = df == 0 and dp == 0 and x["alpha"] == y["alpha"] and x["evaluations"] == y["evaluations"]
        ok = same and ds <= 1e-6 and dh <= 1e-6
        exact = same and ds == 0 and dh == 0
        bad += not ok
        print(f'{x["setting"]:<9}{x["word"]:<12}{x["seed"]:<3}formation {df:.1e}  score {ds:.1e}  history {dh:.1e}  '
              f'{"bit-identical" if exact else ("same" if ok else "DIFFERENT")}   {x["seconds"]:.2f} s -> {y["seconds"]:.2f} s')
    print("all the same" if not bad else f"{bad} differ")
    return 0 if not bad else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="run the searches and write their results")
    r.add_argument("out")
    r.add_argument("--scorer", default="embedded")
    r.add_argument("--words", default="apple,heart,xylophone")
    r.add_argument("--seeds", default="0,1")
    r.add_argument("--population", type=int, default=500)
    r.add_argument("--iterations", type=int, default=15)
    r.add_argument("--n-best", type=int, default=50)
    c = sub.add_parser("compare", help="compare two records")
    c.add_argument("before")
    c.add_argument("after")
    args = ap.parse_args(argv)
    return record(args) if args.cmd == "record" else compare(args)


if __name__ == "__main__":
    sys.exit(main())
