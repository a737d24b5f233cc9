"""Hard negatives from the planner's own search: the shapes a model over-rates.

A contrastive model trained on silhouettes still leaves room the formation search will find: blobs
and rings that score higher for "A red heart shape" than any heart does. Mining closes that room
round by round: run the real search (:func:`planner.search.run_search` with the planner's objective,
legibility guard included) with the model being trained, for many training words; keep the
best distinct formations it found; every one that does not *look like* the word — best mask IoU
with that word's training silhouettes under ``max_iou`` (:mod:`planner.training.judge`) — becomes a
negative for the next round of training, captioned as junk and batched beside its word.

Only training silhouettes judge here: the reserved evaluation sets stay unseen.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.colours import COLOUR_NAMES, COLOURS
from planner.scorers import Scorer
from planner.search import SearchConfig, run_search
from planner.shape import clip_objective, make_prompt
from planner.training.judge import SilhouetteJudge


@dataclass(frozen=True)
class MineConfig:
    """How hard each round looks for over-rated shapes."""

    words_per_round: int = 160
    population: int = 200
    iterations: int = 8
    #: Distinct formations kept per search (the best ones it evaluated).
    keep_per_word: int = 6
    #: A kept formation is a negative when its best IoU with the word's training silhouettes is below this.
    max_iou: float = 0.72
    #: Two kept formations must differ by at least this mask IoU distance (1 - IoU).
    min_distance: float = 0.08


@dataclass
class Mined:
    """Negatives of one round: masks (K, S, S) bool, the word each was found for, the colour index
    (``planner.colours.COLOUR_NAMES``) it was searched in, and its IoU with the word's silhouettes."""

    masks: np.ndarray
    words: list[str]
    colours: np.ndarray
    iou: np.ndarray
    searched: int
    kept: int

    def extend(self, other: Mined) -> Mined:
        """This round's negatives and an earlier bank's, together (shapes fooled earlier models too)."""
        return Mined(np.concatenate([self.masks, other.masks]), self.words + other.words,
                     np.concatenate([self.colours, other.colours]), np.concatenate([self.iou, other.iou]),
                     self.searched + other.searched, self.kept + other.kept)


def scorer_for(model, tokenizer, image_size: int, mean, std) -> Scorer:
    """A :class:`planner.scorers.Scorer` around a model being trained (eval mode while mining)."""
    return Scorer(id="training", model=model, tokenizer=tokenizer, image_size=image_size, mean=mean, std=std)


def _top_distinct(scores: np.ndarray, masks: np.ndarray, k: int, min_distance: float) -> list[int]:
    """Indices of the ``k`` best-scoring non-empty masks, each at least ``min_distance`` (1 - IoU) from the others."""
    order = np.argsort(scores)[::-1]
    chosen: list[int] = []
    flat = masks.reshape(len(masks), -1).astype(np.float32)
    for i in order:
        if len(chosen) == k:
            break
        if flat[i].sum() == 0:
            continue
        ok = True
        for j in chosen:
            inter = float(flat[i] @ flat[j])
            union = float(flat[i].sum() + flat[j].sum() - inter)
            if 1.0 - inter / max(union, 1.0) < min_distance:
                ok = False
                break
        if ok:
            chosen.append(int(i))
    return chosen


def mine(scorer: Scorer, ds, words: list[str], word_colours: dict[str, int], cfg: MineConfig, seed: int,
         min_gap: float = SearchConfig.min_gap, log: Callable[[str], None] | None = None) -> Mined:
    """One round: search each word with ``scorer``, return the kept formations that are not the word."""
    from planner.render import render_contours

    rng = np.random.default_rng(seed)
    judge_rings: dict[str, list[np.ndarray]] = {}
    for i in ds.indices("train"):
        if ds.words[i] in words:
            judge_rings.setdefault(ds.words[i], []).append(ds.rings[i])
    judge = SilhouetteJudge(judge_rings)
    search = SearchConfig(population=cfg.population, iterations=cfg.iterations,
                          n_best=min(SearchConfig.n_best, cfg.population), min_gap=min_gap)
    out_masks, out_words, out_colours, out_iou = [], [], [], []
    kept_total = 0
    for n, w in enumerate(words):
        ci = word_colours.get(w, -1)
        ci = ci if ci >= 0 else int(rng.integers(len(COLOUR_NAMES)))
        colour = COLOUR_NAMES[ci]
        rgb = COLOURS[colour]
        base = clip_objective(scorer, make_prompt(colour, w), rgb, min_gap=min_gap, drones=search.drones)
        seen_pts: list[np.ndarray] = []
        seen_alpha: list[np.ndarray] = []
        seen_score: list[np.ndarray] = []

        def recording(points, alphas, base=base, seen_pts=seen_pts, seen_alpha=seen_alpha, seen_score=seen_score):
            s = base(points, alphas)
            top = np.argsort(s)[::-1][: 4 * cfg.keep_per_word]
            seen_pts.append(points[top])
            seen_alpha.append(np.broadcast_to(alphas, (len(points),))[top])
            seen_score.append(s[top])
            return s

        run_search(recording, search, int(rng.integers(2**31)))
        pts, alp, sc = np.concatenate(seen_pts), np.concatenate(seen_alpha), np.concatenate(seen_score)
        images, rings = render_contours(pts, alp, (0, 0, 0), scorer.image_size)
        masks = images[..., 0] < 128
        chosen = _top_distinct(sc, masks, cfg.keep_per_word, cfg.min_distance)
        kept_total += len(chosen)
        for i in chosen:
            ring = rings[i]
            if ring is None:
                continue
            iou = judge.judge(ring, w).iou
            if iou < cfg.max_iou:
                out_masks.append(masks[i])
                out_words.append(w)
                out_colours.append(ci)
                out_iou.append(iou)
        if log and (n + 1) % 40 == 0:
            log(f"mined {n + 1}/{len(words)} words: {len(out_words)} negatives of {kept_total} kept formations")
    s = scorer.image_size
    return Mined(np.asarray(out_masks, dtype=bool).reshape(-1, s, s), out_words,
                 np.asarray(out_colours, dtype=np.int64), np.asarray(out_iou),
                 len(words), kept_total)
