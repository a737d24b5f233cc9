"""Which of a word's library outlines should come first (be the search's anchor)? Ranking rules
compared on words the tests never use, judged by silhouettes the builder never saw.

    .venv/bin/python bench/library_ranking.py [--cache DIR] [--no-library-sets] [--scorer SPEC]

For every training word that is neither a paper word nor a held-out word (bench/wordsets.py), the
builder's candidates (planner.training.library.typical over the word's references: training
silhouettes plus, unless ``--no-library-sets``, the library-only emoji sets) are described by
whether they are an emoji design, their rank and IoU among all references with the word's drawings
by the candidate's own family of designers left out (what the shipped builder sorts by; ``icon
left out``: the candidate's icon only, session 7's builder), the rank a scorer (the embedded model
unless ``--scorer``) gives the word's prompt "A <colour> <word> shape" among every training word's
for the candidate's 30-drone formation, their typicality (mean IoU with the word's references), a
notch measure (area over the area of its morphological closing) and how well the 30-drone ordered
formation keeps the outline, and the solidity of that formation's polygon (its area over its convex
hull's: a blob or a box is near 1). Each rule puts one candidate first, and two judges rank that
formation's word:

* ``val``: the validation split (the training sets' own style mix, mostly UI glyphs). Its drawings
  are by the training sets' designers, often a variant of a training candidate (mdi draws a word
  several times), so a word is judged only by its validation drawings from families of designers
  that drew none of its candidates, and words left with none are skipped (session 10; before, a
  training candidate's twin vouched for it);
* ``other emoji``: twemoji, noto and noto-v1, taken out of the builder's references for this run:
  other designers' pictures of the objects, the kind of judge the fidelity figures use (their
  reserved sets are emoji too), without touching a test word or a reserved set. The model was
  trained on twemoji and noto, so this judge flatters a rule that reads the scorer.

Prints top-1 / top-5 of the first outline, the top-5 of the better of the first two (the
library keeps two), the first outline's mean log rank and the share of first outlines that are a
training set's drawing (the model was trained on those: a rule that reads the scorer leans to
them), per judge.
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
from planner.training.icons import EMOJI_SETS, LIBRARY_SETS, design_family  # noqa: E402
from planner.training.judge import SilhouetteJudge, normalised_mask  # noqa: E402
from planner.training.library import (  # noqa: E402
    CANDIDATES,
    EMOJI_RANK,
    JUDGE_DRONES,
    own_drawings,
    recognisability,
    references,
    typical,
)

Row = dict[str, float]
#: the name of the shipped builder's order (planner.training.library.build_library) among the rules
SHIPPED = "shipped: emoji if rank <= 20 first, rank, IoU"
RULES: dict[str, Callable[[Row], tuple[float, ...]]] = {
    SHIPPED: lambda r: (not (r["emoji"] and r["rank"] <= EMOJI_RANK),
                                                                 r["rank"], -r["best"]),
    "the same, icon left out (session 7)": lambda r: (not (r["emoji"] and r["rank1"] <= EMOJI_RANK),
                                                       r["rank1"], -r["best1"]),
    "rank, then best IoU": lambda r: (r["rank"], -r["best"]),
    "scorer rank, then best IoU": lambda r: (r["clip"], -r["best"]),
    "rank x scorer rank, best IoU (session 10)": lambda r: (r["rank"] * r["clip"], -r["best"]),
    "emoji if rank <= 20 first, rank x scorer rank": lambda r: (not (r["emoji"] and r["rank"] <= EMOJI_RANK),
                                                                 r["rank"] * r["clip"], -r["best"]),
    "icon left out: rank, best IoU (session 6)": lambda r: (r["rank1"], -r["best1"]),
    "emoji first, rank, best IoU": lambda r: (not r["emoji"], r["rank"], -r["best"]),
    "emoji first, rank <= 5 alike, best IoU": lambda r: (not r["emoji"], max(r["rank"], 5), -r["best"]),
    "rank <= 5 alike, emoji first, best IoU": lambda r: (max(r["rank"], 5), not r["emoji"], -r["best"]),
    "rank, then typicality": lambda r: (r["rank"], -r["mean"]),
    "rank <= 5 alike, typicality x notches": lambda r: (max(r["rank"], 5), -r["mean"] * r["closed"]),
    "typicality alone": lambda r: (-r["mean"],),
    "formation keeps < 0.93 of outline last": lambda r: (r["kept"] < 0.93, r["rank"], -r["best"]),
    "rank <= 20 alike, least solid (session 11)": lambda r: (
        r["rank"] > EMOJI_RANK, r["solidity"] if r["rank"] <= EMOJI_RANK else 0.0, r["rank"], -r["best"]),
}
#: The sets the "other emoji" judge holds (left out of that run's references).
JUDGE_SETS = frozenset({"twemoji", "noto", "noto-v1"})


def _masks(rings: list[np.ndarray]) -> np.ndarray:
    return np.stack([normalised_mask(r).reshape(-1) for r in rings]).astype(np.float64)


def _rank(judge: SilhouetteJudge, formation: np.ndarray, word: str, exclude: list[int] | None = None) -> int:
    scores = judge.word_scores(formation, exclude=exclude or None)
    return int((scores > scores[judge.words.index(word)]).sum()) + 1


def scorer_ranks(scorer, word: str, formations: list[np.ndarray], vocabulary: list[str]) -> np.ndarray:
    """Rank (1 = best) of ``word`` among ``vocabulary`` for each formation (the polygon through its
    drones, filled in the word's colour as the search draws it) by the scorer's similarity with
    "A <colour> <v> shape" for every ``v``."""
    from planner.colours import COLOURS
    from planner.render import contour_masks
    from planner.shape import make_prompt, pick_colour

    colour = pick_colour(scorer, word)
    sims = (scorer.encode_masks(contour_masks(formations, scorer.image_size), COLOURS[colour])
            @ scorer.encode_texts([make_prompt(colour, v) for v in vocabulary]).T)
    return (sims > sims[:, [vocabulary.index(word)]]).sum(axis=1) + 1


def builder_candidates(refs: dict[str, list[tuple[str, np.ndarray]]], judge: SilhouetteJudge,
                       word: str) -> list[tuple[int, str, np.ndarray, np.ndarray, int, float]]:
    """The shipped builder's candidates of ``word`` (planner.training.library.build_library), each as
    ``(k, set, outline, formation, rank, best)``: its index among the word's references, its set, its
    normalised outline, the 30 drones evenly on it, and the word's rank and best IoU for them among all
    references with the candidate's own family of designers left out (what the builder sorts by)."""
    rings = [r for _, r in refs[word]]
    out = []
    for k in typical(rings, CANDIDATES):
        outline = normalise_outline(rings[k])
        formation = resample_closed(outline, JUDGE_DRONES, start=0)
        rank, best = recognisability(judge, formation, word, own_drawings(judge, refs, word, k))
        out.append((k, refs[word][k][0], outline, formation, rank, best))
    return out


def describe(refs: dict[str, list[tuple[str, np.ndarray]]], judge: SilhouetteJudge, word: str, scorer) -> list[Row]:
    """The builder's candidates of ``word`` with their features (``formation``: the 30 drones)."""
    all_masks = _masks([r for _, r in refs[word]])
    own0 = judge.first_index(word)
    rows = []
    for k, set_name, outline, formation, rank, best in builder_candidates(refs, judge, word):
        rank1, best1 = recognisability(judge, formation, word, own0 + k)
        m = normalised_mask(outline)
        inter = all_masks @ m.reshape(-1)
        mean = float(np.mean(inter / np.maximum(all_masks.sum(axis=1) + m.sum() - inter, 1.0)))
        closed = float(m.sum() / max(ndimage.binary_closing(np.pad(m, 4), iterations=2)[4:-4, 4:-4].sum(), 1))
        ordered = simple_formation(outline, JUDGE_DRONES)
        a = Polygon(outline).buffer(0)
        kept = 0.0 if ordered is None else a.intersection(Polygon(ordered).buffer(0)).area / a.union(Polygon(ordered).buffer(0)).area
        shown = formation if ordered is None else ordered  # what the drones fly
        drawn = Polygon(shown).buffer(0)
        rows.append({"emoji": set_name in EMOJI_SETS, "rank": rank, "best": best, "rank1": rank1, "best1": best1,
                     "solidity": drawn.area / max(drawn.convex_hull.area, 1e-12),
                     "family": design_family(set_name), "trained": set_name not in LIBRARY_SETS,
                     "mean": mean, "closed": closed, "kept": kept, "formation": shown})
    for r, clip in zip(rows, scorer_ranks(scorer, word, [r["formation"] for r in rows], judge.words), strict=True):
        r["clip"] = int(clip)
    return rows


def left_out(vjudge: SilhouetteJudge, vsets: dict[str, list[str]] | None, word: str,
             families: set[str]) -> tuple[bool, list[int] | None]:
    """Whether ``word`` can be judged by ``vjudge`` and which of its drawings to leave out: with
    ``vsets`` (the sets of the judge's drawings of each word), those by any of ``families``; a word
    with none left cannot be judged. Without ``vsets``, every drawing judges."""
    if vsets is None:
        return True, None
    first = vjudge.first_index(word)
    exclude = [first + j for j, s in enumerate(vsets[word]) if design_family(s) in families]
    return len(exclude) < len(vsets[word]), exclude


def validation_judges(ds, extra: list, library_sets: bool = True) -> list[tuple]:
    """The two validation judges, as ``(refs, judge, words, label, vsets)``: the builder's references
    (with the library-only ``extra`` sets unless not ``library_sets``), the judge, the words it
    judges (neither paper nor held-out words), a label and the judge's sets per word (``None``: the
    judge's drawings need no leaving out)."""
    tested = set(PAPER_WORDS) | set(HELDOUT_WORDS)
    added = extra if library_sets else []
    refs = references(ds, added)
    val: dict[str, list[np.ndarray]] = {}
    vsets: dict[str, list[str]] = {}
    for i in ds.indices("val"):
        val.setdefault(ds.words[i], []).append(ds.rings[i])
        vsets.setdefault(ds.words[i], []).append(ds.sets[i])
    first = (refs, SilhouetteJudge(val), [w for w in sorted(val) if w in refs and w not in tested],
             "val split (only drawings by families that drew none of the word's candidates)", vsets)

    # other designers' emoji: the judge's sets leave the references (noto-v1 is always read for the judge)
    judged: dict[str, list[np.ndarray]] = {}
    for i in ds.indices("train"):
        if ds.sets[i] in JUDGE_SETS:
            judged.setdefault(ds.words[i], []).append(ds.rings[i])
    for set_name, word, ring, _ in extra:
        if set_name in JUDGE_SETS:
            judged.setdefault(word, []).append(ring)
    # the same words with or without the library sets: those the training sets alone give two references
    alone = references(ds, [], leave_out=JUDGE_SETS)
    words = [w for w in sorted(judged) if w not in tested and len(alone.get(w, [])) >= 2]
    second = (references(ds, added, leave_out=JUDGE_SETS), SilhouetteJudge(judged), words,
              "other emoji (twemoji, noto, noto-v1 left out of the references)", None)
    return [first, second]


def compare(refs: dict[str, list[tuple[str, np.ndarray]]], vjudge: SilhouetteJudge, words: list[str], label: str,
            scorer, vsets: dict[str, list[str]] | None = None) -> None:
    """Print each rule's figures for ``words`` (builder over ``refs``, judged by ``vjudge``; ``vsets``:
    the sets of the judge's drawings of each word: those by the family of any of the word's
    candidates are left out, and a word with none left is skipped)."""
    judge = SilhouetteJudge({w: [r for _, r in v] for w, v in refs.items()})
    firsts: dict[str, list[int]] = {name: [] for name in RULES}
    pairs: dict[str, list[int]] = {name: [] for name in RULES}
    trained: dict[str, list[bool]] = {name: [] for name in RULES}
    judged = 0
    for w in words:
        rows = describe(refs, judge, w, scorer)
        judgeable, exclude = left_out(vjudge, vsets, w, {r["family"] for r in rows})
        if not judgeable:
            continue
        judged += 1
        vranks = [_rank(vjudge, r["formation"], w, exclude) for r in rows]
        for name, key in RULES.items():
            order = sorted(range(len(rows)), key=lambda i: key(rows[i]))
            firsts[name].append(vranks[order[0]])
            pairs[name].append(min(vranks[i] for i in order[:2]))
            trained[name].append(bool(rows[order[0]]["trained"]))
    print(f"\n{label}: {judged} of {len(words)} words (neither paper nor held-out), judged among {len(vjudge.words)} words")
    print(f"{'rule':46s} {'first top-1':>11s} {'first top-5':>11s} {'best of 2, top-5':>17s} {'mean log rank':>14s}"
          f" {'trained first':>14s}")
    for name in RULES:
        a, b = np.array(firsts[name]), np.array(pairs[name])
        print(f"{name:46s} {100 * np.mean(a == 1):10.1f}% {100 * np.mean(a <= 5):10.1f}% {100 * np.mean(b <= 5):16.1f}%"
              f" {np.mean(np.log(a)):14.3f} {100 * np.mean(trained[name]):13.0f}%")


def main(argv: list[str] | None = None) -> int:
    from planner.training.build import cached_dataset
    from planner.training.icons import default_cache_dir
    from planner.training.library import library_set_silhouettes

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", type=Path, default=default_cache_dir(), help="the training cache (dataset)")
    ap.add_argument("--no-library-sets", action="store_true", help="references from the training split only")
    ap.add_argument("--scorer", default="embedded", help="the scorer whose rank some rules read (default: embedded)")
    args = ap.parse_args(argv)
    from planner.scorers import create_scorer

    scorer = create_scorer(args.scorer, device="cpu")
    ds = cached_dataset(args.cache)
    extra = library_set_silhouettes(args.cache, set(ds.vocabulary("train")))  # noto-v1 judges either way
    for refs, vjudge, words, label, vsets in validation_judges(ds, extra, not args.no_library_sets):
        compare(refs, vjudge, words, label, scorer, vsets)
    return 0


if __name__ == "__main__":
    sys.exit(main())
