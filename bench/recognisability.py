"""Would a person recognise the formations? The silhouette judge's answer (planner.training.judge).

Reads the JSON of ``bench/paper_assess.py --json`` (the final M drones of each word, in contour
order) and ranks, by mask IoU against the *reserved* silhouettes (fluent-emoji-flat,
fluent-emoji-high-contrast, openmoji: never used for training or model selection), the word among
a pool of 91 candidate words (``bench/wordsets.py``: the paper's 49 words that have reserved
silhouettes, 30 held-out vocabulary words and 12 distractors). Prints the per-word table and top-1 / top-5 beside two references
judged the same way:

* ``5 shapes``: for each word the one of the paper's 5 predefined shapes that the judge itself
  ranks best (an oracle pick), the answer of a planner that only picks a template;
* ``train icons``: each word's own *training* silhouettes resampled to M drones, the answer of a
  planner that found a perfect training silhouette (the ceiling of this judge).

    .venv/bin/python bench/paper_assess.py --json /tmp/assess.json
    .venv/bin/python bench/recognisability.py /tmp/assess.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from planner.contour import resample_closed  # noqa: E402
from planner.training.build import cached_dataset  # noqa: E402
from planner.training.icons import default_cache_dir  # noqa: E402
from planner.training.judge import SilhouetteJudge, summarise  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("assess_json", type=Path, nargs="+", help="paper_assess.py --json outputs (compared side by side)")
    ap.add_argument("--cache", type=Path, default=default_cache_dir(), help="the training cache (dataset)")
    ap.add_argument("--montage", type=Path, nargs="*", default=[], help="montage PNGs of the runs, in order")
    ap.add_argument("--json", type=Path, default=None, help="write the verdicts as JSON")
    ap.add_argument("--objects-alone", action="store_true",
                    help="judge by the reserved drawings of each object alone (planner.training.names.depicts_alone: "
                         "no speech balloon for balloon, no wilted flower for flower), where a word has any")
    args = ap.parse_args(argv)
    runs = [json.loads(p.read_text()) for p in args.assess_json]
    words = [r["word"] for r in runs[0]["words"]]
    ds = cached_dataset(args.cache)
    from paper_assess import PAPER_WORDS
    from wordsets import candidates

    judge = SilhouetteJudge.from_dataset(ds, "eval", candidates(PAPER_WORDS), alone=args.objects_alone)
    judged = [w for w in words if w in judge.words]
    if args.montage:
        from paper_assess import montage_png

        for path, run in zip(args.montage, runs, strict=False):
            montage_png(run["words"], path)
    m = len(runs[0]["words"][0]["points"])

    train_v = []
    for w in judged:
        rings = [ds.rings[i] for i in ds.indices("train") if ds.words[i] == w]
        vs = [judge.judge(resample_closed(r, m, start=0), w) for r in rings]
        train_v.append(max(vs, key=lambda v: v.iou) if vs else None)
    from planner.search import PREDEFINED_SHAPES

    shapes_v = []
    for w in judged:
        vs = [judge.judge(resample_closed(s, m, start=0), w) for s in PREDEFINED_SHAPES.values()]
        shapes_v.append(min(vs, key=lambda v: v.rank))

    run_v = []
    for run in runs:
        by_word = {r["word"]: r for r in run["words"]}
        run_v.append([judge.judge(np.asarray(by_word[w]["points"]), w) for w in judged])

    names = [p.stem for p in args.assess_json]
    print(f"{len(judged)} of {len(words)} words judged among {len(judge.words)} candidates "
          f"({judge.silhouettes} reserved silhouettes)")
    print(f"{'word':<12}" + "".join(f"{n[:18]:>20}" for n in names) + f"{'best 5-shape':>20}{'train icon':>20}")
    for k, w in enumerate(judged):
        cells = [f"{v[k].rank:>4} {v[k].iou:.2f} {v[k].best_word[:9]:<9}" for v in run_v]
        cells.append(f"{shapes_v[k].rank:>4} {shapes_v[k].iou:.2f} {shapes_v[k].best_word[:9]:<9}")
        t = train_v[k]
        cells.append(f"{t.rank:>4} {t.iou:.2f} {t.best_word[:9]:<9}" if t else f"{'-':>20}")
        print(f"{w:<12}" + "".join(f"{c:>20}" for c in cells))
    print("\n(rank of the word among the candidates by IoU, its IoU, the best-matching word)")
    summaries = {n: summarise(v) for n, v in zip(names, run_v, strict=True)}
    summaries["5 shapes (best rank of the 5)"] = summarise(shapes_v)
    summaries["train icons (ceiling)"] = summarise([v for v in train_v if v is not None])
    for n, s in summaries.items():
        print(f"{n:<32} top-1 {100 * s['top1']:5.1f} %  top-5 {100 * s['top5']:5.1f} %  "
              f"mean IoU {s['mean_iou']:.3f}  mean rank {s['mean_rank']:.1f}")
    if args.json:
        args.json.write_text(json.dumps({"summaries": summaries, "words": judged, "runs": {
            n: [v.__dict__ for v in vs] for n, vs in zip(names, run_v, strict=True)}}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
