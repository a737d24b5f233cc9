"""One word to one formation: prompt enrichment, the CLIP-scored search, contour post-processing."""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from planner.alpha import ContourMemo, contour_ring, effective_alpha
from planner.colours import COLOURS
from planner.contour import gap_ratios, resample_closed
from planner.errors import InvalidInput
from planner.render import contour_masks, normalised_mask, normalised_masks, solid_colour_images
from planner.scorers import Scorer
from planner.search import IterationRecord, SearchConfig, SearchOutcome, run_search

PROMPT_TEMPLATE = "A {colour} {word} shape"


#: The longest word (or phrase) a formation is searched for, in characters.
MAX_WORD_CHARS = 64


def normalise_word(word: str) -> str:
    """Trimmed lower-case word; ``InvalidInput`` when empty, too long or holding control characters."""
    w = " ".join(word.split()).lower()
    if not w:
        raise InvalidInput("the word is empty")
    if len(w) > MAX_WORD_CHARS:
        raise InvalidInput(f"the word has {len(w)} characters; at most {MAX_WORD_CHARS}")
    if not w.isprintable():
        raise InvalidInput("the word holds control characters")
    return w


def word_stem(word: str) -> str:
    """A file-name stem for ``word``: letters and digits, other runs as one ``_`` (never a path)."""
    stem = re.sub(r"[^0-9a-z]+", "_", word.lower()).strip("_")
    return stem[:MAX_WORD_CHARS] or "word"


def colour_scores(scorer: Scorer, word: str) -> dict[str, float]:
    """CLIP similarity of the bare word with each of the 10 solid-colour images."""
    images = solid_colour_images(np.array(list(COLOURS.values())), scorer.image_size)
    sims = scorer.similarity(word, images)
    return dict(zip(COLOURS, (float(s) for s in sims), strict=True))


def pick_colour(scorer: Scorer, word: str) -> str:
    """c* = argmax over the 10 colours of CS(word, solid colour image)."""
    scores = colour_scores(scorer, word)
    return max(scores, key=scores.__getitem__)


def make_prompt(colour: str, word: str) -> str:
    """The enriched prompt, e.g. "A red apple shape"."""
    return PROMPT_TEMPLATE.format(colour=colour, word=word)


#: Score lost per unit of IoU by which a formation falls short of the trust region (``trust_iou``).
TRUST_WEIGHT = 10.0


def mask_iou(masks: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    """IoU (B,) of each mask (B, P) bool with one anchor mask (P,) bool."""
    inter = np.count_nonzero(masks & anchor, axis=1)
    union = np.count_nonzero(masks | anchor, axis=1)
    return inter / np.maximum(union, 1)


class EmbeddingCache:
    """Image embeddings of the contours a word's search has drawn (keyed by the exact ring, the
    colour and the canvas), with the memo of contours: a formation met again, or another formation
    with the same contour, is not drawn or encoded again. Shared by the anchor's pick and the search,
    so a word the library lacks does not score the library twice."""

    def __init__(self, contours: ContourMemo | None = None) -> None:
        self.contours = contours if contours is not None else ContourMemo()
        self.embeddings: dict[bytes, np.ndarray] = {}
        self.encoded = 0
        """images the scorer actually encoded (the rest came from the cache)"""


def _ring_key(ring: np.ndarray | None) -> bytes:
    return b"" if ring is None else np.ascontiguousarray(ring, dtype=np.float64).tobytes()


#: An encoder batch of fewer images than this scores them a little differently (another kernel): such
#: a chunk is encoded alone, as it is, and its embeddings are not shared.
MIN_SHARED_BATCH = 4

#: The objective works a chunk out in parts of this many formations, each handed to the encoder
#: threads as soon as it is ready (the scores are the same whatever the part).
PREP_STEP = 128


def clip_objective(
    scorer: Scorer,
    prompt: str,
    rgb: tuple[int, int, int],
    min_gap: float = 0.0,
    drones: int = 30,
    anchor_mask: np.ndarray | None = None,
    trust_iou: float = 0.0,
    cache: EmbeddingCache | None = None,
    timings: dict[str, float] | None = None,
):
    """Objective for :func:`planner.search.run_search`: similarity of rendered formations with the prompt.

    Each formation is drawn as the one polygon its drones will fly, so the score belongs to the
    shape the show ends up with. With ``min_gap`` > 0, a contour on which ``drones`` evenly spaced
    drones would crowd (:func:`planner.contour.gap_ratio` below ``min_gap``) loses the shortfall.
    With an ``anchor_mask`` (size·size bool, the anchor's contour through
    :func:`planner.render.normalised_mask`) and ``trust_iou`` > 0, a formation whose shape — compared
    the same way, position and size taken out — overlaps the anchor's by less than ``trust_iou``
    loses :data:`TRUST_WEIGHT` × the shortfall: the search refines the anchor instead of leaving it.

    The whole population is worked at once: contours (:func:`planner.alpha.contour_rings`), penalties
    and masks as arrays, and only contours not met before are drawn and encoded (``cache``; one is
    made when not given). Each chunk's masks go to the scorer's encoder threads
    (:meth:`planner.scorers.Scorer.submit_masks`) while the next chunk's contours and masks are worked
    out, so on a CPU the search's own work runs beside the model. The scores are those of rendering
    every formation and encoding it in chunks of the scorer's batch size, bit for bit.
    ``timings``: seconds per stage are added to it ("contours", "penalties", "masks", "encode",
    "similarity"; "encode" is the wait for the model once the chunks are handed over).
    """
    import time

    text = scorer.encode_texts([prompt])[0]
    size, step = scorer.image_size, scorer.batch_size
    trust = anchor_mask is not None and trust_iou > 0
    cache = cache if cache is not None else EmbeddingCache()
    salt = bytes(rgb) + size.to_bytes(4, "little")
    penalties: dict[bytes, float] = {}
    clock = timings if timings is not None else {}

    def tick(stage: str, t0: float) -> float:
        t = time.perf_counter()
        clock[stage] = clock.get(stage, 0.0) + t - t0
        return t

    def prepare(points: np.ndarray, alphas: np.ndarray, pending: set[bytes], alone: bool):
        """Contours, penalties and the masks still to encode of part of a chunk (not those of
        ``pending``, handed over by an earlier part of the same call; all of them, unshared, when
        the chunk is encoded ``alone``), handed to the encoder threads."""
        t = time.perf_counter()
        rings = cache.contours.rings(points, alphas)
        keys = [_ring_key(r) for r in rings]
        t = tick("contours", t)
        new = {k: r for k, r in zip(keys, rings, strict=True) if k not in penalties}
        if new:
            todo = list(new.values())
            penalty = np.zeros(len(todo))
            if min_gap > 0:
                penalty = np.maximum(0.0, min_gap - gap_ratios(todo, drones))
            if trust and anchor_mask is not None:
                penalty += TRUST_WEIGHT * np.maximum(0.0, trust_iou - mask_iou(normalised_masks(todo, size), anchor_mask))
            penalties.update(zip(new, penalty.tolist(), strict=True))
        t = tick("penalties", t)
        if alone:  # encoded as it is (see MIN_SHARED_BATCH)
            masks, todo_keys = contour_masks(rings, size), None
        else:
            todo_keys = list(dict.fromkeys(k for k in keys if k + salt not in cache.embeddings and k not in pending))
            pending.update(todo_keys)
            ring_of = dict(zip(keys, rings, strict=True))
            masks = contour_masks([ring_of[k] for k in todo_keys], size)
            if 0 < len(masks) < MIN_SHARED_BATCH:  # pad: a small batch would encode differently
                masks = np.concatenate([masks, np.repeat(masks[-1:], MIN_SHARED_BATCH - len(masks), axis=0)])
        t = tick("masks", t)
        wait = scorer.submit_masks(masks, rgb)
        tick("encode", t)
        return keys, wait, todo_keys

    def finish(parts: list) -> np.ndarray:
        """The scores of one chunk from its prepared parts, in order."""
        t = time.perf_counter()
        keys: list[bytes] = []
        emb = np.zeros(0)
        for part_keys, wait, todo_keys in parts:
            emb = wait()
            cache.encoded += len(emb) if todo_keys is None else len(todo_keys)
            if todo_keys is not None:
                cache.embeddings.update((k + salt, e) for k, e in zip(todo_keys, emb, strict=False))
            keys += part_keys
        t = tick("encode", t)
        if parts[-1][2] is not None:
            emb = np.stack([cache.embeddings[k + salt] for k in keys])
        # one (chunk, D) @ (D,) product per chunk, as when every formation was encoded: its sums
        # depend on the number of rows
        sims = emb @ text - np.array([penalties[k] for k in keys])
        tick("similarity", t)
        return sims

    def objective(points: np.ndarray, alphas: np.ndarray) -> np.ndarray:
        alphas = np.broadcast_to(np.asarray(alphas, dtype=np.float64), (len(points),))
        pending: set[bytes] = set()
        chunks = []
        for i in range(0, len(points), step):
            p, a = points[i : i + step], alphas[i : i + step]
            if len(p) < MIN_SHARED_BATCH:
                chunks.append([prepare(p, a, pending, alone=True)])
            else:  # in parts, so that the model starts on the first while the next is worked out
                chunks.append([prepare(p[j : j + PREP_STEP], a[j : j + PREP_STEP], pending, alone=False)
                               for j in range(0, len(p), PREP_STEP)])
        scores = [finish(parts) for parts in chunks]
        return np.concatenate(scores).astype(np.float64) if scores else np.zeros(0)

    return objective


@dataclass(frozen=True)
class ShapeResult:
    """The formation found for one word.

    ``points``: (M, 2) float64, the M robots evenly spaced on the best contour, in contour order,
    in the unit square (x right, y up). ``formation``: (M, 2), the best formation before
    post-processing. ``history``: one ``{"iteration", "best", "mean"}`` per iteration.
    """

    word: str
    colour: str
    colour_rgb: tuple[int, int, int]
    prompt: str
    scorer: str
    seed: int
    settings: dict
    alpha: float
    score: float
    history: tuple[dict, ...]
    points: np.ndarray
    formation: np.ndarray
    anchor: dict[str, str] | None = None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (lists, floats)."""
        return {
            "word": self.word,
            "colour": self.colour,
            "colour_rgb": list(self.colour_rgb),
            "prompt": self.prompt,
            "scorer": self.scorer,
            "seed": self.seed,
            "settings": dict(self.settings),
            "alpha": self.alpha,
            "score": self.score,
            "history": [dict(h) for h in self.history],
            "points": np.round(self.points, 6).tolist(),
            "formation": np.round(self.formation, 6).tolist(),
            "anchor": None if self.anchor is None else dict(self.anchor),
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> ShapeResult:
        """Inverse of :meth:`to_json`; ``InvalidInput`` names a missing or malformed field."""
        try:
            points = np.asarray(d["points"], dtype=np.float64)
            formation = np.asarray(d.get("formation", d["points"]), dtype=np.float64)
            if points.ndim != 2 or points.shape[1] != 2 or not np.isfinite(points).all():
                raise InvalidInput("shape result field 'points' must be a finite (M, 2) list")
            return cls(
                word=str(d["word"]),
                colour=str(d["colour"]),
                colour_rgb=tuple(int(c) for c in d["colour_rgb"]),  # type: ignore[arg-type]
                prompt=str(d["prompt"]),
                scorer=str(d["scorer"]),
                seed=int(d["seed"]),
                settings=dict(d["settings"]),
                alpha=float(d["alpha"]),
                score=float(d["score"]),
                history=tuple(dict(h) for h in d["history"]),
                points=points,
                formation=formation,
                anchor=None if d.get("anchor") is None else {str(k): str(v) for k, v in dict(d["anchor"]).items()},
            )
        except KeyError as exc:
            raise InvalidInput(f"shape result is missing field {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"shape result is malformed: {exc}") from exc


@dataclass(frozen=True)
class Anchor:
    """The outline the search refines, as the trust region sees it: its normalised mask (size·size
    bool, :func:`planner.render.normalised_mask`), and where it came from (``source``: "library" =
    the word's own outline, "clip" = the library outline CLIP scored best; ``word``: the library word
    it was drawn for). The formation itself is in F⁰ with the rest of the library."""

    mask: np.ndarray
    source: str
    word: str

    def to_json(self) -> dict[str, Any]:
        """Provenance only (the points are the search's business)."""
        return {"source": self.source, "word": self.word}


def pick_anchor(
    scorer: Scorer,
    word: str,
    prompt: str,
    rgb: tuple[int, int, int],
    config: SearchConfig,
    cache: EmbeddingCache | None = None,
) -> Anchor | None:
    """The trust region's anchor (see :class:`planner.search.SearchConfig` ``trust_iou``), or ``None``
    when the search runs free (no library or no trust region). ``cache``: shared with the search, so
    the library outlines scored here are not encoded again in F⁰."""
    if not config.library or config.trust_iou <= 0:
        return None
    from planner.library import library_formations, load_library, word_formations

    points, alphas = word_formations(word, config.drones)
    source, owner = "library", word
    if len(points):
        k = 0
    else:  # a word the library lacks: CLIP picks among every outline
        points, alphas = library_formations(config.drones, ordered=True)
        objective = clip_objective(scorer, prompt, rgb, min_gap=config.min_gap, drones=config.drones, cache=cache)
        k = int(np.argmax(objective(points, alphas)))
        source, owner = "clip", load_library()[1][k]
    ring = contour_ring(points[k], float(alphas[k]))
    if ring is None:  # cannot happen for a library outline (it has an area); never anchor on nothing
        return None
    mask = normalised_mask(ring, scorer.image_size).reshape(-1)
    return Anchor(mask, source, owner)


def evenly_on_contour(formation: np.ndarray, alpha: float, m: int) -> np.ndarray:
    """Post-processing: the formation's contour at ``alpha`` cut into ``m`` equal joined segments."""
    ring = contour_ring(formation, alpha)
    if ring is None:
        raise InvalidInput("the best formation spans no area")
    return resample_closed(ring, m)


def search_shape_outcome(
    word: str,
    scorer: Scorer,
    config: SearchConfig,
    seed: int,
    progress: Callable[[IterationRecord], None] | None = None,
    colour: str | None = None,
    timings: dict[str, float] | None = None,
) -> tuple[ShapeResult, SearchOutcome]:
    """Run the whole per-word pipeline; also return the raw search outcome (for figures and logs).

    ``colour`` skips the colour pick when the caller has already made it with the same scorer.
    ``timings``: seconds per stage of the search's objective are added to it (see :func:`clip_objective`).
    """
    word = normalise_word(word)
    config.validate()
    if colour is None:
        colour = pick_colour(scorer, word)
    elif colour not in COLOURS:
        raise InvalidInput(f"unknown colour {colour!r}; choose from {', '.join(COLOURS)}")
    rgb = COLOURS[colour]
    prompt = make_prompt(colour, word)
    cache = EmbeddingCache()
    anchor = pick_anchor(scorer, word, prompt, rgb, config, cache)
    objective = clip_objective(scorer, prompt, rgb, min_gap=config.min_gap, drones=config.drones,
                               anchor_mask=None if anchor is None else anchor.mask, trust_iou=config.trust_iou,
                               cache=cache, timings=timings)
    outcome = run_search(objective, config, seed, progress, contours=cache.contours)
    result = ShapeResult(
        word=word,
        colour=colour,
        colour_rgb=rgb,
        prompt=prompt,
        scorer=scorer.id,
        seed=seed,
        settings=config.to_dict(),
        alpha=effective_alpha(outcome.points, outcome.alpha),
        score=outcome.score,
        history=tuple({"iteration": r.iteration, "best": r.best, "mean": r.mean} for r in outcome.history),
        points=evenly_on_contour(outcome.points, outcome.alpha, config.drones),
        formation=outcome.points,
        anchor=None if anchor is None else anchor.to_json(),
    )
    return result, outcome


def search_shape(
    word: str,
    scorer: Scorer,
    config: SearchConfig,
    seed: int,
    progress: Callable[[IterationRecord], None] | None = None,
) -> ShapeResult:
    """Word → colour, prompt, best formation and its M evenly spaced contour points."""
    return search_shape_outcome(word, scorer, config, seed, progress)[0]


# --- command-line plumbing shared by `shape` and `plan` ------------------------------------------

def add_search_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one flag per :class:`SearchConfig` field (default, range and help from the dataclass)."""
    from shows.flags import add_options

    add_options(parser, SearchConfig, title="formation search")


def seed_arg(text: str) -> int:
    """An argparse type for a search seed: an integer in 0 .. 2**63 - 1 (numpy's generators refuse negatives)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"must be >= 0 and < 2**63, got {value}")
    return value


def search_config_from_args(args: argparse.Namespace) -> SearchConfig:
    """The :class:`SearchConfig` of parsed arguments (validated)."""
    cfg = SearchConfig(**{f.name: getattr(args, f.name) for f in fields(SearchConfig) if hasattr(args, f.name)})
    cfg.validate()
    return cfg
