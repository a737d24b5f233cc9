"""Pick the shape library (:mod:`planner.library`) from the training split and the library sets, and write it.

    .venv/bin/python -m planner.training.library     # writes planner/embedded/shape-library.npz

The reference silhouettes of a word are its training silhouettes and those of the
:data:`planner.training.icons.LIBRARY_SETS` (emoji sets the model never sees, rendered and named
the same way, folded onto the training vocabulary; near-duplicates of a word's earlier silhouettes
dropped). Per training word, up to :data:`CANDIDATES` typical, mutually distinct references
(highest mean mask IoU with the word's other references, IoU with each other under
:data:`DISTINCT_IOU`) are resampled to :data:`JUDGE_DRONES` drones, the way a formation flies them,
and ranked by how recognisable they are *among the references of every word*: a silhouette judge
(:class:`planner.training.judge.SilhouetteJudge`) over all of them ranks the candidate's word among
all training words, leaving out the word's drawings by the candidate's own designers (its icon and
its twins in the same family of sets, :func:`planner.training.icons.design_family`: emojione's
colour and monochrome apples are one drawing), so that a drawing ranks by how well *other*
designers' drawings of its word agree with it. Emoji designs whose word ranks
within :data:`EMOJI_RANK` come first (a picture of the object drawn to be read at a glance, where a
UI glyph is often a symbol for a function: a key glyph is "log in"; an emoji the judge ranks far
down is a scene, like noto's heart-on-fire), then the lowest rank, then the highest IoU with the
word. The :data:`PER_WORD` best are kept, most recognisable first: the search's anchor for a word is
its first outline. Only the ``train`` split and the library sets are used: the validation icons and
the reserved evaluation sets stay unseen. About three minutes, from the cached dataset (built if
missing); docs/scorer.md ("Session 7" and "Session 8") says how the order was chosen.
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
from planner.training import icons as icon_sets
from planner.training.judge import SilhouetteJudge, normalised_mask

PER_WORD = 2
DISTINCT_IOU = 0.8
#: Typical silhouettes per word considered, and the drones of the formation they are judged as.
CANDIDATES = 4
JUDGE_DRONES = 30
#: An emoji design comes first when its word ranks at most this high for it among all words (of 715).
EMOJI_RANK = 20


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


def recognisability(judge: SilhouetteJudge, ring: np.ndarray, word: str, own: int | list[int]) -> tuple[int, float]:
    """(rank of ``word``, IoU with it) for ``ring`` among the judge's words, leaving out the judge's
    silhouette(s) ``own`` (the candidate's own drawings, which would match it exactly or nearly)."""
    scores = judge.word_scores(ring, exclude=own)
    iou = float(scores[judge.words.index(word)])
    return int((scores > iou).sum()) + 1, iou


Reference = tuple[str, np.ndarray]  # (icon set, normalised ring)
Extra = tuple[str, str, np.ndarray, str]  # (icon set, word, ring, icon name)


def own_drawings(judge: SilhouetteJudge, refs: dict[str, list[Reference]], word: str, k: int) -> list[int]:
    """The judge's indices of ``word``'s references drawn by the family of designers of its ``k``-th
    (the judge built over ``refs`` in order), that one included."""
    family = icon_sets.design_family(refs[word][k][0])
    first = judge.first_index(word)
    return [first + j for j, (s, _) in enumerate(refs[word]) if icon_sets.design_family(s) == family]


def library_set_silhouettes(cache: Path, vocabulary: set[str], sets: tuple[str, ...] = icon_sets.LIBRARY_SETS,
                            workers: int = 2) -> list[Extra]:
    """``(set, word, ring, icon name)`` of every clean silhouette of ``sets`` whose name is a word of
    ``vocabulary`` (plurals folded onto it), named, rendered and cleaned as the dataset's
    (:mod:`planner.training.dataset`)."""
    from planner.training.dataset import is_badge, render_silhouettes
    from planner.training.names import head_word, singular

    folder = icon_sets.install_sets(cache)
    named: list[tuple[icon_sets.Icon, str]] = []
    for set_name in sets:
        for icon in icon_sets.load_set(folder, set_name):
            word = head_word(set_name, icon.name)
            if word is not None and (word := singular(word, vocabulary)) in vocabulary:
                named.append((icon, word))
    sils = render_silhouettes([(icon, False) for icon, _ in named], workers)
    return [(icon.set, word, sil.ring, icon.name) for (icon, word), sil in zip(named, sils, strict=True)
            if sil is not None and not is_badge(word, sil.ring)]


def references(ds, extra: list[Extra], leave_out: frozenset[str] = frozenset()) -> dict[str, list[Reference]]:
    """Each training word's references: its training silhouettes, then the ``extra`` ones (only of
    training words) that are no near-duplicate (mask IoU over the dataset's ``DUPLICATE_IOU``) of
    one before them. Only drawings of the word's object alone count
    (:func:`planner.training.names.depicts_alone`: no speech balloon for "balloon", no house with
    its garden), unless a word has no other. ``leave_out``: sets whose silhouettes are skipped (a
    validation's judge)."""
    from planner.training.dataset import DUPLICATE_IOU, DUPLICATE_MASK_PX, ring_mask
    from planner.training.names import depicts_alone

    train = [(ds.sets[i], ds.words[i], ds.rings[i], ds.names[i]) for i in ds.indices("train") if ds.sets[i] not in leave_out]
    vocabulary = {w for _, w, _, _ in train}
    extra = [e for e in extra if e[1] in vocabulary and e[0] not in leave_out]
    alone = {w for _, w, _, name in (*train, *extra) if depicts_alone(name)}

    def kept(drawings: list[Extra]) -> list[Extra]:
        return [d for d in drawings if d[1] not in alone or depicts_alone(d[3])]

    out: dict[str, list[Reference]] = {}
    masks: dict[str, list[np.ndarray]] = {}
    for set_name, word, ring, _ in kept(train):
        out.setdefault(word, []).append((set_name, ring))
        masks.setdefault(word, []).append(ring_mask(ring, DUPLICATE_MASK_PX))
    for set_name, word, ring, _ in kept(extra):
        m = ring_mask(ring, DUPLICATE_MASK_PX)
        if any(np.count_nonzero(m & r) / max(int(np.count_nonzero(m | r)), 1) > DUPLICATE_IOU for r in masks.get(word, [])):
            continue
        out.setdefault(word, []).append((set_name, ring))
        masks.setdefault(word, []).append(m)
    return out


def build_library(refs: dict[str, list[Reference]], per_word: int = PER_WORD) -> tuple[np.ndarray, list[str]]:
    """Outlines (K, P, 2) and their words from each word's references (:func:`references`), most
    recognisable first (see the module docstring)."""
    judge = SilhouetteJudge({w: [ring for _, ring in v] for w, v in refs.items()})
    outlines, words = [], []
    for w in sorted(refs):
        rings = [ring for _, ring in refs[w]]
        cands = typical(rings, max(per_word, CANDIDATES))
        keys = {k: recognisability(judge, resample_closed(normalise_outline(rings[k]), JUDGE_DRONES, start=0), w,
                                   own_drawings(judge, refs, w, k)) for k in cands}
        emoji = {k: refs[w][k][0] in icon_sets.EMOJI_SETS and keys[k][0] <= EMOJI_RANK for k in cands}
        for k in sorted(cands, key=lambda k: (not emoji[k], keys[k][0], -keys[k][1]))[:per_word]:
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
    ds = cached_dataset(args.cache)
    extra = library_set_silhouettes(args.cache, set(ds.vocabulary("train")))
    outlines, words = build_library(references(ds, extra), args.per_word)
    save_library(outlines, words, args.out)
    stored = save_stored_formations(args.out)
    print(f"library: {len(words)} outlines of {len(set(words))} words -> {args.out} "
          f"({args.out.stat().st_size / 1e3:.0f} kB); formations for {', '.join(map(str, STORED_DRONES))} drones "
          f"worked out ahead -> {stored}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
