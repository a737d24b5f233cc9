"""Changes to the library's first outline, measured on words the tests never use (sessions 13, 17).

    .venv/bin/python bench/library_probes.py [--cache DIR]

The same two validation judges as ``bench/library_ranking.py`` (the fair val split, 130 words, and
other designers' emoji, 246 words), the same builder references and candidates; no test word, no
reserved set. Prints top-1 / top-5 (and words), the better of the first two's top-5 and the mean log
rank of the first outline under each variant:

* ``aspect``: the shipped first outline stretched (x and y scaled apart) so that its bounding box's
  log aspect ratio moves a share ``lambda`` of the way to the median of the word's references by
  *other* families of designers: 0 is the shipped outline, 1 the typical aspect. The judge
  normalises the longer side only, so a drawing's proportions are part of what it matches;
* ``emoji references``: candidates ranked, with their family left out as the builder does, among the
  word's *emoji* references only (the reserved judge's designers are emoji designers), alone or with
  the shipped rank;
* ``common competitors`` (session 17): the builder's rank counting as competitors only the words that
  at least ``F`` families of designers drew (the reserved judge's candidates are common objects that
  emoji designers draw; an obscure glyph word drawn by one designer is not a word a viewer would
  name), the emoji rule read on the same rank.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from library_ranking import RULES as RANKING_RULES  # noqa: E402
from library_ranking import SHIPPED, _rank, builder_candidates, left_out, validation_judges  # noqa: E402

from planner.contour import resample_closed  # noqa: E402
from planner.library import normalise_outline  # noqa: E402
from planner.training.icons import EMOJI_SETS, design_family  # noqa: E402
from planner.training.judge import SilhouetteJudge  # noqa: E402
from planner.training.library import (  # noqa: E402
    EMOJI_RANK,
    JUDGE_DRONES,
    own_drawings,
    recognisability,
)

LAMBDAS = (0.0, 0.5, 1.0)
#: the least number of families of designers that drew a competitor word, for the common-competitors rules
FAMILIES = (2, 3, 4, 6)
Row = dict
RULES: dict[str, Callable[[Row], tuple]] = {
    SHIPPED: RANKING_RULES[SHIPPED],
    "emoji refs: emoji if rank <= 20 first, rank, IoU": lambda r: (
        not (r["emoji"] and r["erank"] <= EMOJI_RANK),
        r["erank"],
        -r["ebest"],
    ),
    "emoji refs: rank, IoU": lambda r: (r["erank"], -r["ebest"]),
    "shipped emoji rule, then emoji-refs rank": lambda r: (
        not (r["emoji"] and r["rank"] <= EMOJI_RANK),
        r["erank"],
        r["rank"],
    ),
    "shipped emoji rule, rank x emoji-refs rank": lambda r: (
        not (r["emoji"] and r["rank"] <= EMOJI_RANK),
        r["rank"] * r["erank"],
        -r["best"],
    ),
    **{f"common competitors: drawn by >= {f} families": (lambda r, f=f: (
        not (r["emoji"] and r["crank"][f] <= EMOJI_RANK), r["crank"][f], -r["best"])) for f in FAMILIES},
}


def log_aspect(ring: np.ndarray) -> float:
    """log(height / width) of a ring's bounding box."""
    span = np.maximum(ring.max(axis=0) - ring.min(axis=0), 1e-6)
    return float(np.log(span[1] / span[0]))


def stretched(outline: np.ndarray, target: float, share: float) -> np.ndarray:
    """``outline`` scaled apart in x and y so its log aspect moves ``share`` of the way to ``target``."""
    d = share * (target - log_aspect(outline))
    return normalise_outline(outline * np.array([np.exp(-d / 2), np.exp(d / 2)]))


def candidates(refs, judge, eref_judge, erefs, word: str, families: np.ndarray) -> list[Row]:
    """The builder's candidates of ``word`` with their ranks among all and among emoji references, and
    among the words that ``families`` (by judge word) or more families of designers drew."""
    rows = []
    at = judge.words.index(word)
    for k, set_name, outline, formation, rank, best in builder_candidates(refs, judge, word):
        family = design_family(set_name)
        scores = judge.word_scores(formation, exclude=own_drawings(judge, refs, word, k))
        crank = {f: int(((scores > scores[at]) & (families >= f)).sum()) + 1 for f in FAMILIES}
        erank, ebest = rank, best
        if word in erefs:
            first = eref_judge.first_index(word)
            own = [first + j for j, (s, _) in enumerate(erefs[word]) if design_family(s) == family]
            if len(own) < len(erefs[word]):
                erank, ebest = recognisability(eref_judge, formation, word, own)
        others = [log_aspect(r) for s, r in refs[word] if design_family(s) != family]
        rows.append(
            {
                "emoji": set_name in EMOJI_SETS,
                "rank": rank,
                "best": best,
                "erank": erank,
                "ebest": ebest,
                "family": family,
                "crank": crank,
                "outline": outline,
                "formation": formation,
                "aspect": float(np.median(others)) if others else log_aspect(outline),
            }
        )
    return rows


def _line(name: str, firsts: list[int], pairs: list[int] | None = None) -> str:
    a = np.asarray(firsts)
    pair = "" if pairs is None else f"   best of 2, top-5 {100 * np.mean(np.asarray(pairs) <= 5):5.1f} %"
    return (
        f"  {name:52s} top-1 {100 * np.mean(a == 1):5.1f} %  top-5 {100 * np.mean(a <= 5):5.1f} % "
        f"({int((a <= 5).sum()):3d}){pair}   mean log rank {np.mean(np.log(a)):.3f}"
    )


def compare(
    refs, vjudge: SilhouetteJudge, words: list[str], label: str, vsets: dict[str, list[str]] | None = None
) -> None:
    """Print both probes for ``words`` (builder over ``refs``, judged by ``vjudge``; ``vsets`` as in
    ``library_ranking.compare``: the judge's drawings by a candidate's family are left out)."""
    judge = SilhouetteJudge({w: [r for _, r in v] for w, v in refs.items()})
    erefs = {w: [(s, r) for s, r in v if s in EMOJI_SETS] for w, v in refs.items()}
    erefs = {w: v for w, v in erefs.items() if v}
    eref_judge = SilhouetteJudge({w: [r for _, r in v] for w, v in erefs.items()})
    families = np.array([len({design_family(s) for s, _ in refs[w]}) for w in judge.words])
    firsts: dict[str, list[int]] = {n: [] for n in RULES}
    pairs: dict[str, list[int]] = {n: [] for n in RULES}
    aspect: dict[float, list[int]] = {s: [] for s in LAMBDAS}
    for w in words:
        rows = candidates(refs, judge, eref_judge, erefs, w, families)
        judgeable, exclude = left_out(vjudge, vsets, w, {r["family"] for r in rows})
        if not judgeable:
            continue
        vranks = [_rank(vjudge, r["formation"], w, exclude) for r in rows]
        for name, key in RULES.items():
            order = sorted(range(len(rows)), key=lambda i: key(rows[i]))
            firsts[name].append(vranks[order[0]])
            pairs[name].append(min(vranks[i] for i in order[:2]))
        lead = min(rows, key=RULES[SHIPPED])
        for share in LAMBDAS:
            outline = lead["outline"] if share == 0 else stretched(lead["outline"], lead["aspect"], share)
            aspect[share].append(_rank(vjudge, resample_closed(outline, JUDGE_DRONES, start=0), w, exclude))
    print(f"\n{label}: {len(aspect[0.0])} words, judged among {len(vjudge.words)}")
    for share in LAMBDAS:
        print(_line(f"aspect, lambda {share}", aspect[share]))
    for name in RULES:
        print(_line(name, firsts[name], pairs[name]))


def main(argv: list[str] | None = None) -> int:
    from planner.training.build import cached_dataset
    from planner.training.icons import default_cache_dir
    from planner.training.library import library_set_silhouettes

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", type=Path, default=default_cache_dir(), help="the training cache (dataset)")
    args = ap.parse_args(argv)
    ds = cached_dataset(args.cache)
    extra = library_set_silhouettes(args.cache, set(ds.vocabulary("train")))
    for refs, vjudge, words, label, vsets in validation_judges(ds, extra):
        compare(refs, vjudge, words, label, vsets)
    return 0


if __name__ == "__main__":
    sys.exit(main())
