"""Changes to the library's first outline, measured on words the tests never use (sessions 13, 17).

    .venv/bin/python bench/library_probes.py [--cache DIR] [--climb STEPS [--climb-iou T]] [--turn]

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
  name), the emoji rule read on the same rank;
* ``k closest drawings`` (session 18): every word scored by the mean of its ``k`` best IoUs instead of
  its best (a word with fewer drawings by all it has; the candidate's family left out), the shipped
  rule read on the rank that gives, so that two or three other designers must agree;
* ``climb`` (session 17, with ``--climb STEPS``; about 3 min per judge at 400): the shipped first
  outline's 30 drones hill-climbed on the builder's own references (the outline's family of designers
  left out): one drone moved at a time (a Gaussian step of 3 % of the span), kept when the polygon
  stays simple, keeps a normalised-mask IoU of ``--climb-iou`` with the start, and widens the margin
  of its word's best IoU over the best other word's (``--climb-against K``: the K-th best other's);
* ``turn`` (session 18, with ``--turn``): the shipped first outline turned by the angle, from a grid
  (|θ| ≤ 45° or ≤ 90°, steps of 15°), whose 30 drones rank its word best among the builder's own
  references (the outline's family left out): by (rank, best IoU), or with θ = 0 winning ties in rank.
  Neither judge normalises rotation, and a formation can be shown at any angle.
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

from planner.alpha import is_simple_ring  # noqa: E402
from planner.contour import resample_closed  # noqa: E402
from planner.library import normalise_outline  # noqa: E402
from planner.training.icons import EMOJI_SETS, design_family  # noqa: E402
from planner.training.judge import SilhouetteJudge, normalised_mask  # noqa: E402
from planner.training.library import (  # noqa: E402
    EMOJI_RANK,
    JUDGE_DRONES,
    own_drawings,
    recognisability,
)

LAMBDAS = (0.0, 0.5, 1.0)
#: the least number of families of designers that drew a competitor word, for the common-competitors rules
FAMILIES = (2, 3, 4, 6)
#: how many of a word's closest drawings the k-closest rules average
CLOSEST = (2, 3)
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
    **{f"k closest drawings: k = {k}": (lambda r, k=k: (
        not (r["emoji"] and r["krank"][k] <= EMOJI_RANK), r["krank"][k], -r["best"])) for k in CLOSEST},
}


def closest_word_scores(judge: SilhouetteJudge, ring: np.ndarray, exclude: list[int], k: int) -> np.ndarray:
    """Per judge word, the mean of its ``k`` best IoUs with ``ring`` (mirror images included; all of
    them for a word with fewer; 0 for one with none), its drawings at ``exclude`` left out."""
    iou = judge.reference_ious(ring)
    keep = np.ones(len(iou), dtype=bool)
    keep[exclude] = False
    owner, iou = judge._owner[keep], iou[keep]
    order = np.lexsort((-iou, owner))  # by word, best first
    owner, iou = owner[order], iou[order]
    starts = np.searchsorted(owner, np.arange(len(judge.words)))
    place = np.arange(len(owner)) - starts[owner]  # 0 for a word's best drawing
    top = place < k
    sums = np.bincount(owner[top], weights=iou[top], minlength=len(judge.words))
    counts = np.bincount(owner[top], minlength=len(judge.words))
    return sums / np.maximum(counts, 1)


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
        krank = {}
        for n in CLOSEST:
            close = closest_word_scores(judge, formation, own_drawings(judge, refs, word, k), n)
            krank[n] = int((close > close[at]).sum()) + 1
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
                "k": k,
                "crank": crank,
                "krank": krank,
                "outline": outline,
                "formation": formation,
                "aspect": float(np.median(others)) if others else log_aspect(outline),
            }
        )
    return rows


#: the grids of turns (degrees) the turn probe chooses from
TURN_GRIDS = {45: tuple(range(-45, 46, 15)), 90: tuple(range(-90, 91, 15))}


def turned(outline: np.ndarray, degrees: float) -> np.ndarray:
    """``outline`` turned by ``degrees`` (counter-clockwise) about its centroid, normalised again."""
    t = np.radians(degrees)
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    return normalise_outline((outline - outline.mean(axis=0)) @ rot.T)


def turn_choices(judge: SilhouetteJudge, refs, word: str, lead: Row) -> dict[str, np.ndarray]:
    """The turn probe's formations of ``word``'s first outline, by variant name: per grid, the angle
    whose 30 drones rank best among ``judge``'s references (the lead's family left out), by (rank,
    best IoU) or with no turn winning ties in rank."""
    own = own_drawings(judge, refs, word, lead["k"])
    tried = {}
    for degrees in TURN_GRIDS[90]:
        formation = (lead["formation"] if degrees == 0
                     else resample_closed(turned(lead["outline"], degrees), JUDGE_DRONES, start=0))
        tried[degrees] = (*recognisability(judge, formation, word, own), formation)
    out = {}
    for bound, grid in TURN_GRIDS.items():
        by_iou = min(grid, key=lambda d: (tried[d][0], -tried[d][1], abs(d)))
        still = min(grid, key=lambda d: (tried[d][0], d != 0, -tried[d][1], abs(d)))
        out[f"turn |θ| <= {bound}, rank then IoU"] = tried[by_iou][2]
        out[f"turn |θ| <= {bound}, only when the rank improves"] = tried[still][2]
    return out


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two boolean masks."""
    return float((a & b).sum() / max((a | b).sum(), 1))


def margin_score(judge: SilhouetteJudge, word: str, leave_out: list[int], against: int = 1
                 ) -> Callable[[np.ndarray], float]:
    """f(ring) = ``word``'s best IoU minus the ``against``-th best other word's (1: the best) among
    ``judge``'s references (mirror images included) without those at ``leave_out``."""
    keep = np.ones(len(judge._owner), dtype=bool)
    keep[leave_out] = False
    refs, area, owner = judge._masks[keep].astype(np.float32), judge._area[keep].astype(np.float32), judge._owner[keep]
    at = judge.words.index(word)

    def score(ring: np.ndarray) -> float:
        m = np.stack([normalised_mask(ring, judge.size_px, mirror).reshape(-1) for mirror in (False, True)])
        m = m.astype(np.float32)
        inter = m @ refs.T
        iou = (inter / np.maximum(area[None] + m.sum(axis=1)[:, None] - inter, 1.0)).max(axis=0)
        best = np.zeros(len(judge.words), dtype=np.float32)
        np.maximum.at(best, owner, iou)
        own = float(best[at])
        best[at] = 0.0
        return own - float(np.partition(best, -against)[-against])

    return score


def climbed(formation: np.ndarray, score: Callable[[np.ndarray], float], rng: np.random.Generator, steps: int,
            trust: float, step: float = 0.03) -> np.ndarray:
    """``formation`` hill-climbed on ``score``: ``steps`` proposals, each one drone moved by a Gaussian
    step (``step`` of the span), kept when the ring stays simple, keeps a normalised-mask IoU of
    ``trust`` with the start and scores higher."""
    start = normalised_mask(formation)
    spread = float((formation.max(axis=0) - formation.min(axis=0)).max())
    cur, best = np.asarray(formation, dtype=np.float64).copy(), score(formation)
    for _ in range(steps):
        prop = cur.copy()
        prop[rng.integers(len(cur))] += rng.normal(0.0, step * spread, 2)
        if not is_simple_ring(prop) or mask_iou(normalised_mask(prop), start) < trust:
            continue
        s = score(prop)
        if s > best:
            cur, best = prop, s
    return cur


def _line(name: str, firsts: list[int], pairs: list[int] | None = None) -> str:
    a = np.asarray(firsts)
    pair = "" if pairs is None else f"   best of 2, top-5 {100 * np.mean(np.asarray(pairs) <= 5):5.1f} %"
    return (
        f"  {name:52s} top-1 {100 * np.mean(a == 1):5.1f} %  top-5 {100 * np.mean(a <= 5):5.1f} % "
        f"({int((a <= 5).sum()):3d}){pair}   mean log rank {np.mean(np.log(a)):.3f}"
    )


def compare(
    refs, vjudge: SilhouetteJudge, words: list[str], label: str, vsets: dict[str, list[str]] | None = None,
    climb: int = 0, climb_iou: float = 0.90, climb_against: int = 1, turn: bool = False,
) -> None:
    """Print the probes for ``words`` (builder over ``refs``, judged by ``vjudge``; ``vsets`` as in
    ``library_ranking.compare``: the judge's drawings by a candidate's family are left out; ``climb``
    proposals of the climb, none by default; ``turn``: the turn probe too)."""
    judge = SilhouetteJudge({w: [r for _, r in v] for w, v in refs.items()})
    erefs = {w: [(s, r) for s, r in v if s in EMOJI_SETS] for w, v in refs.items()}
    erefs = {w: v for w, v in erefs.items() if v}
    eref_judge = SilhouetteJudge({w: [r for _, r in v] for w, v in erefs.items()})
    families = np.array([len({design_family(s) for s, _ in refs[w]}) for w in judge.words])
    firsts: dict[str, list[int]] = {n: [] for n in RULES}
    pairs: dict[str, list[int]] = {n: [] for n in RULES}
    aspect: dict[float, list[int]] = {s: [] for s in LAMBDAS}
    climbs: list[int] = []
    turns: dict[str, list[int]] = {}
    rng = np.random.default_rng(0)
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
        if climb:
            score = margin_score(judge, w, own_drawings(judge, refs, w, lead["k"]), climb_against)
            climbs.append(_rank(vjudge, climbed(lead["formation"], score, rng, climb, climb_iou), w, exclude))
        if turn:
            for name, formation in turn_choices(judge, refs, w, lead).items():
                turns.setdefault(name, []).append(_rank(vjudge, formation, w, exclude))
    print(f"\n{label}: {len(aspect[0.0])} words, judged among {len(vjudge.words)}")
    for share in LAMBDAS:
        print(_line(f"aspect, lambda {share}", aspect[share]))
    for name in RULES:
        print(_line(name, firsts[name], pairs[name]))
    if climb:
        print(_line(f"climb, {climb} steps, IoU >= {climb_iou}, against no. {climb_against}", climbs))
    for name, ranks in turns.items():
        print(_line(name, ranks))


def main(argv: list[str] | None = None) -> int:
    from planner.training.build import cached_dataset
    from planner.training.icons import default_cache_dir
    from planner.training.library import library_set_silhouettes

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", type=Path, default=default_cache_dir(), help="the training cache (dataset)")
    ap.add_argument("--climb", type=int, default=0, metavar="STEPS", help="also the climb, STEPS proposals a word")
    ap.add_argument("--climb-iou", type=float, default=0.90, help="the climb's least IoU with the start (default 0.90)")
    ap.add_argument("--climb-against", type=int, default=1, metavar="K",
                    help="the climb widens the margin over the K-th best other word (default 1)")
    ap.add_argument("--turn", action="store_true", help="also the turn probe (session 18)")
    args = ap.parse_args(argv)
    ds = cached_dataset(args.cache)
    extra = library_set_silhouettes(args.cache, set(ds.vocabulary("train")))
    for refs, vjudge, words, label, vsets in validation_judges(ds, extra):
        compare(refs, vjudge, words, label, vsets, args.climb, args.climb_iou, args.climb_against, args.turn)
    return 0


if __name__ == "__main__":
    sys.exit(main())
