"""The CLIPSwarm formation search (paper §III-B): exploration–exploitation over formations.

F^0 = random formations ∪ the 5 predefined shapes with p noisy variants, all at one constant α.
F^{k+1} = the best b ∪ variations of the best (subd, one, contour, α) ∪ fresh random formations.
Every formation is rendered as its filled α-shape and scored by an objective (CLIP similarity).

The core works on arrays: a population is ``points`` (N, M, 2) in the unit square and
``alphas`` (N,). The objective maps a population to scores (N,); the search never knows it is CLIP.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from planner.alpha import ContourMemo, alpha_limit, contour_ring
from planner.contour import resample_closed, resample_many
from planner.errors import InvalidInput
from shows.errors import SettingError
from shows.flags import bounded, flag_name
from shows.flags import validate as validate_fields

#: objective(points (N, M, 2), alphas (N,)) -> scores (N,), higher is better.
Objective = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class SearchConfig:
    """Settings of the formation search; defaults are the paper's budget (ranges: :mod:`shows.flags`)."""

    drones: int = bounded(30, ge=3, le=10_000)
    """M, robots per formation"""
    population: int = bounded(500, ge=1, le=1_000_000)
    """N, formations per iteration"""
    iterations: int = bounded(15, ge=1, le=10_000)
    """iterations (the first evaluates the initialisation pool)"""
    n_best: int = bounded(50, ge=1, le=1_000_000)
    """b, best formations kept and varied each iteration (at most N)"""
    shape_variants: int = bounded(9, ge=0, le=10_000)
    """p, noisy variants of each predefined shape in F^0"""
    one_variants: int = bounded(2, ge=0, le=1_000)
    """'one' variations per best formation (one robot moved)"""
    init_alpha: float = bounded(0.0, ge=0.0, le=1e6, unit="1/side")
    """constant alpha of F^0 and random formations (0 = convex hull)"""
    shape_noise: float = bounded(0.02, ge=0.0, le=1.0, unit="side")
    """std of the noise on predefined-shape variants"""
    subd_noise: float = bounded(0.04, ge=0.0, le=1.0, unit="side")
    """half-width of the uniform moves in a 'subd' half"""
    one_noise: float = bounded(0.15, ge=0.0, le=1.0, unit="side")
    """half-width of the uniform move of the 'one' robot"""
    contour_noise: float = bounded(0.008, ge=0.0, le=1.0, unit="side")
    """std of the noise after moving robots onto the contour"""
    min_gap: float = bounded(1.0, ge=0.0, le=10.0, unit="spacings")
    """legibility: drones at least 3 places apart on the contour must stay this many neighbour spacings
    apart, or the score is lowered by the shortfall (0 = the paper's plain CLIP similarity)"""
    library: int = bounded(1, ge=0, le=1)
    """1: F^0 also holds the outlines of the shape library (planner/embedded/shape-library.npz), for CLIP
    to pick from; 0: the paper's 5 predefined shapes only"""
    trust_iou: float = bounded(0.98, ge=0.0, le=1.0)
    """trust region (with --library 1): the search refines one anchor outline (the word's own first
    library outline, or the library outline CLIP scores best for a word the library lacks), drawn as
    the outline itself; a formation whose filled shape overlaps the anchor's by less than this IoU loses
    10 x the shortfall (0 = no anchor, the free search of the paper)"""

    def validate(self) -> None:
        """Raise ``InvalidInput`` naming the first setting (as its flag) that cannot work."""
        try:
            validate_fields(self)
        except SettingError as exc:
            raise InvalidInput(f"{flag_name(exc.name)}: {exc.problem}") from None
        if self.n_best > self.population:
            raise InvalidInput(f"--n-best must be in 1..population ({self.population}), got {self.n_best}")

    def to_dict(self) -> dict:
        """Plain dict of every setting (stored beside results, part of the cache key)."""
        return asdict(self)


@dataclass(frozen=True)
class IterationRecord:
    """One iteration: best and mean score, and the best formation so far."""

    iteration: int
    best: float
    mean: float
    best_points: np.ndarray  # (M, 2)
    best_alpha: float


@dataclass(frozen=True)
class SearchOutcome:
    """What the search found, with the initialisation pool and one record per iteration."""

    points: np.ndarray  # (M, 2) best formation
    alpha: float
    score: float
    history: tuple[IterationRecord, ...]
    init_points: np.ndarray  # (N, M, 2) the initialisation pool
    init_alphas: np.ndarray  # (N,)
    init_predefined: int  # the first entries of the pool are the predefined shapes and their variants
    evaluations: int


# --- formations -----------------------------------------------------------------------------------

#: Outline vertices (CCW) of the paper's 5 predefined shapes, in the unit square.
PREDEFINED_SHAPES: dict[str, np.ndarray] = {
    "rhombus": np.array([[0.5, 0.1], [0.9, 0.5], [0.5, 0.9], [0.1, 0.5]]),
    "triangle": np.array([[0.1, 0.15], [0.9, 0.15], [0.5, 0.85]]),
    "inverted_triangle": np.array([[0.5, 0.15], [0.9, 0.85], [0.1, 0.85]]),
    "hexagon": np.column_stack(
        [0.5 + 0.4 * np.cos(np.arange(6) * np.pi / 3), 0.5 + 0.4 * np.sin(np.arange(6) * np.pi / 3)]
    ),
    "square": np.array([[0.15, 0.15], [0.85, 0.15], [0.85, 0.85], [0.15, 0.85]]),
}


def random_formations(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    """``n`` formations of ``m`` robots drawn uniformly in the unit square: (n, m, 2)."""
    return rng.uniform(0.0, 1.0, size=(n, m, 2))


def predefined_formations(rng: np.random.Generator, m: int, variants: int, noise: float) -> np.ndarray:
    """The 5 predefined shapes (m robots evenly on each outline), each followed by ``variants`` noisy copies."""
    out = []
    for outline in PREDEFINED_SHAPES.values():
        clean = resample_closed(outline, m, start=0)
        out.append(clean)
        out.extend(np.clip(clean + rng.normal(0.0, noise, size=clean.shape), 0.0, 1.0) for _ in range(variants))
    return np.asarray(out)


def initial_pool(rng: np.random.Generator, cfg: SearchConfig) -> tuple[np.ndarray, np.ndarray, int]:
    """F^0 = F_Δ ∪ F_rnd with one constant α: (points, alphas, len(F_Δ)); N formations.

    With ``cfg.library``, the shape library's outlines join F_Δ on top of the N: the first iteration
    evaluates N + K formations. With a trust region (``cfg.trust_iou`` > 0) they are ordered
    formations, drawn as the outlines themselves (α = ORDERED); without, at their own α_f.
    """
    shapes = predefined_formations(rng, cfg.drones, cfg.shape_variants, cfg.shape_noise)[: cfg.population]
    rnd = random_formations(rng, cfg.population - len(shapes), cfg.drones)
    alphas = np.full(len(shapes) + len(rnd), cfg.init_alpha)
    if not cfg.library:
        return np.concatenate([shapes, rnd]), alphas, len(shapes)
    from planner.library import library_formations

    lib_p, lib_a = library_formations(cfg.drones, ordered=cfg.trust_iou > 0)
    points = np.concatenate([shapes, lib_p, rnd])
    alphas = np.concatenate([alphas[: len(shapes)], lib_a, alphas[len(shapes):]])
    return points, alphas, len(shapes) + len(lib_p)


# --- variations of the best (exploitation) --------------------------------------------------------

#: The four halves of the map used by 'subd': (axis, keep points above 0.5?).
HALVES = ((1, True), (1, False), (0, False), (0, True))  # top, bottom, left, right


def vary_subd(rng: np.random.Generator, f: np.ndarray, noise: float) -> np.ndarray:
    """Four variants (4, M, 2): in each half (top, bottom, left, right) the robots there move uniformly."""
    out = np.repeat(f[None], 4, axis=0)
    for k, (axis, upper) in enumerate(HALVES):
        inside = f[:, axis] >= 0.5 if upper else f[:, axis] < 0.5
        out[k, inside] += rng.uniform(-noise, noise, size=(int(inside.sum()), 2))
    return np.clip(out, 0.0, 1.0)


def vary_one(rng: np.random.Generator, f: np.ndarray, count: int, noise: float) -> np.ndarray:
    """``count`` variants (count, M, 2), each moving one randomly chosen robot."""
    out = np.repeat(f[None], count, axis=0)
    robots = rng.integers(0, len(f), size=count)
    out[np.arange(count), robots] += rng.uniform(-noise, noise, size=(count, 2))
    return np.clip(out, 0.0, 1.0)


def vary_contour(
    rng: np.random.Generator, f: np.ndarray, alpha: float, noise: float, contours: ContourMemo | None = None
) -> np.ndarray:
    """All robots moved evenly onto the formation's α-shape outline, plus a little noise: (M, 2).
    ``contours``: where the outline may already be known (the same outline; see :class:`ContourMemo`)."""
    ring = contour_ring(f, alpha) if contours is None else contours.ring(f, alpha)
    if ring is None:
        return f.copy()
    moved = resample_closed(ring, len(f))
    return np.clip(moved + rng.normal(0.0, noise, size=moved.shape), 0.0, 1.0)


def next_population(
    rng: np.random.Generator,
    points: np.ndarray,
    alphas: np.ndarray,
    scores: np.ndarray,
    cfg: SearchConfig,
    contours: ContourMemo | None = None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """F^{k+1} from F^k and its scores.

    Returns (points (N, M, 2), alphas (N,), b): the first b entries are the kept best, whose
    scores are already known. ``contours``: a memo of outlines and α_f (the same results, sooner).
    """
    order = np.argsort(-scores, kind="stable")[: cfg.n_best]
    best_p, best_a = points[order], alphas[order]
    new_p, new_a = [best_p], [best_a]
    if contours is not None:  # what the operators read off the best, for all of them at once
        moved = resample_many(contours.rings(best_p, best_a), cfg.drones)
        limits = np.array(best_a, dtype=np.float64)
        limits[best_a >= 0] = contours.alpha_limits(best_p[best_a >= 0])
    for i, (f, a) in enumerate(zip(best_p, best_a, strict=True)):
        subd = vary_subd(rng, f, cfg.subd_noise)
        one = vary_one(rng, f, cfg.one_variants, cfg.one_noise)
        if contours is None:
            contour = vary_contour(rng, f, a, cfg.contour_noise)[None]
            limit = alpha_limit(f) if a >= 0 else a
        else:  # vary_contour's own steps, the outline resampled above
            m_i = moved[i]
            contour = (f.copy() if m_i is None else np.clip(m_i + rng.normal(0.0, cfg.contour_noise, size=m_i.shape), 0.0, 1.0))[None]
            limit = float(limits[i])
        new_p += [subd, one, contour, f[None]]
        new_a += [np.full(len(subd) + len(one) + 1, a), np.array([limit])]
    kept_p = np.concatenate(new_p)[: cfg.population]
    kept_a = np.concatenate(new_a)[: cfg.population]
    fresh = cfg.population - len(kept_p)
    points = np.concatenate([kept_p, random_formations(rng, fresh, cfg.drones)])
    alphas = np.concatenate([kept_a, np.full(fresh, cfg.init_alpha)])
    return points, alphas, len(order)


def run_search(
    objective: Objective,
    cfg: SearchConfig,
    seed: int,
    progress: Callable[[IterationRecord], None] | None = None,
    contours: ContourMemo | None = None,
) -> SearchOutcome:
    """Maximise ``objective`` over formations; exactly repeatable for a seed (given a deterministic objective).

    ``contours``: a memo of outlines and α_f for the operators, best the one the objective fills
    (:func:`planner.shape.clip_objective`), so the kept best are not outlined again."""
    cfg.validate()
    rng = np.random.default_rng(seed)
    points, alphas, n_predefined = initial_pool(rng, cfg)
    init_points, init_alphas = points.copy(), alphas.copy()
    scores = np.asarray(objective(points, alphas), dtype=np.float64)
    evaluations = len(points)
    history: list[IterationRecord] = []
    for k in range(1, cfg.iterations + 1):
        if k > 1:
            prev_scores = scores
            points, alphas, kept = next_population(rng, points, alphas, scores, cfg, contours)
            known = np.sort(prev_scores)[::-1][:kept]
            fresh = np.asarray(objective(points[kept:], alphas[kept:]), dtype=np.float64)
            scores = np.concatenate([known, fresh])
            evaluations += len(fresh)
        i = int(np.argmax(scores))
        record = IterationRecord(k, float(scores[i]), float(scores.mean()), points[i].copy(), float(alphas[i]))
        history.append(record)
        if progress is not None:
            progress(record)
    last = history[-1]
    return SearchOutcome(
        points=last.best_points,
        alpha=last.best_alpha,
        score=last.best,
        history=tuple(history),
        init_points=init_points,
        init_alphas=init_alphas,
        init_predefined=n_predefined,
        evaluations=evaluations,
    )
