"""Where a word's time goes in the formation search, and the pipeline against the bare encoder.

For each word the whole per-word pipeline (colour, anchor, search) runs as shipped, its parts timed
(they run one after the other, so they add up to the wall time): colour pick, anchor pick (library
formations, CLIP's pick for a word the library lacks), α-shapes / α_f (``contours``), penalties
(legibility and trust-region masks), rendering (``masks``), the scorer's forward pass (``encode``),
the similarity products, the operators (``next_population``: variations, α_f of the best), and the
rest (bookkeeping and Python overhead) as the wall time left over. The model runs on the scorer's
encoder threads while the search works out the next chunk, so "scorer forward" is the time the
search waits for it, and the parts add up to the wall time.

Then the bare encoder (``Scorer.encode_masks``, the search's own path, on the word's own evaluated
formations, rendered beforehand, in the search's chunks) gives the time the model alone needs for the
same evaluations: pipeline ÷ bare encoder = bare seconds / search seconds (1.0: the search costs
nothing but the model; above 1: the cache spared encodes). ``--threads 1`` runs everything as one
torch pass with torch's own threads (the encoder before the encoder threads), for comparison.

    .venv/bin/python bench/search_profile.py --words 4
    .venv/bin/python bench/search_profile.py --words 4 --library 0 --min-gap 0 --trust-iou 0   # the paper's settings
    .venv/bin/python bench/search_profile.py --word-list avocado,balloon --alternate 4   # encoder threads on / off
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import planner.search as search_mod  # noqa: E402
import planner.shape as shape_mod  # noqa: E402
from planner.alpha import contour_rings  # noqa: E402
from planner.render import contour_masks  # noqa: E402
from planner.scorers import create_scorer  # noqa: E402
from planner.search import SearchConfig  # noqa: E402
from planner.training.dataset import PAPER_WORDS  # noqa: E402

STAGES = ("colour", "anchor", "contours", "penalties", "masks", "encode", "similarity", "operators")
LABELS = {
    "colour": "colour pick (10 solid images)",
    "anchor": "anchor pick (library, CLIP pick)",
    "contours": "alpha-shapes / alpha_f",
    "penalties": "penalties (gap, trust masks)",
    "masks": "rendering (contour masks)",
    "encode": "scorer forward",
    "similarity": "similarity products",
    "operators": "operators (next_population)",
    "rest": "bookkeeping + Python overhead",
}


class Instrument:
    """Times the pipeline's parts by wrapping them (a bench may; the library stays unaware)."""

    def __init__(self) -> None:
        self.clock: dict[str, float] = {}
        self.evaluated: list[tuple[np.ndarray, np.ndarray]] = []
        self.search_s = 0.0

    def add(self, stage: str, dt: float) -> None:
        self.clock[stage] = self.clock.get(stage, 0.0) + dt

    def timed(self, stage: str, fn):
        @functools.wraps(fn)
        def wrapper(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.add(stage, time.perf_counter() - t)
        return wrapper

    def __enter__(self) -> Instrument:
        self.saved = (shape_mod.pick_colour, shape_mod.pick_anchor, shape_mod.clip_objective,
                      search_mod.next_population, shape_mod.run_search, shape_mod.EmbeddingCache)
        real_objective, real_search = shape_mod.clip_objective, shape_mod.run_search
        shape_mod.pick_colour = self.timed("colour", shape_mod.pick_colour)
        search_mod.next_population = self.timed("operators", search_mod.next_population)

        def objective_factory(*a, **k):
            if "trust_iou" in k:  # the search's own objective (the anchor pick's passes no trust region)
                objective = real_objective(*a, **k)

                def capturing(points, alphas):
                    self.evaluated.append((np.array(points), np.array(alphas)))
                    return objective(points, alphas)
                return capturing
            return real_objective(*a, **k)

        def timed_search(*a, **k):
            t = time.perf_counter()
            try:
                return real_search(*a, **k)
            finally:
                self.search_s += time.perf_counter() - t

        shape_mod.clip_objective = objective_factory
        shape_mod.run_search = timed_search
        real_cache = shape_mod.EmbeddingCache
        inst = self

        class RecordedCache(real_cache):  # type: ignore[misc, valid-type]
            def __init__(self, *a, **k) -> None:
                super().__init__(*a, **k)
                inst.caches.append(self)

        self.caches: list = []
        shape_mod.EmbeddingCache = RecordedCache
        real_anchor = shape_mod.pick_anchor
        shape_mod.pick_anchor = self.timed("anchor", real_anchor)
        return self

    def __exit__(self, *exc) -> None:
        (shape_mod.pick_colour, shape_mod.pick_anchor, shape_mod.clip_objective,
         search_mod.next_population, shape_mod.run_search, shape_mod.EmbeddingCache) = self.saved


def run_word(scorer, word: str, cfg: SearchConfig, seed: int):
    """One word through ``search_shape_outcome``: (wall s, instrument, outcome)."""
    with Instrument() as inst:
        t = time.perf_counter()
        _, outcome = shape_mod.search_shape_outcome(word, scorer, cfg, seed, timings=inst.clock)
        wall = time.perf_counter() - t
    return wall, inst, outcome


def bare_encoder_s(scorer, evaluated: list[tuple[np.ndarray, np.ndarray]], rgb, rounds: int) -> float:
    """Seconds ``encode_masks`` takes for the word's evaluated formations (rendered beforehand),
    in the chunks the search scores them in; the median of ``rounds``."""
    step = scorer.batch_size
    batches = []
    for points, alphas in evaluated:
        for i in range(0, len(points), step):
            rings = contour_rings(points[i : i + step], alphas[i : i + step])
            batches.append(contour_masks(rings, scorer.image_size))
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        for b in batches:
            scorer.encode_masks(b, rgb)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scorer", default="embedded")
    ap.add_argument("--words", type=int, default=4, help="first K words of the paper's test set")
    ap.add_argument("--word-list", default=None, help="comma-separated words instead")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--population", type=int, default=SearchConfig.population)
    ap.add_argument("--iterations", type=int, default=SearchConfig.iterations)
    ap.add_argument("--min-gap", type=float, default=SearchConfig.min_gap)
    ap.add_argument("--library", type=int, default=SearchConfig.library)
    ap.add_argument("--trust-iou", type=float, default=SearchConfig.trust_iou)
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the bare encoder per word (median)")
    ap.add_argument("--alternate", type=int, default=0, metavar="ROUNDS",
                    help="instead: ROUNDS rounds of the words with the encoder threads on and off in turn (one process, "
                    "so that other load hits both alike); prints the median seconds per word of each")
    ap.add_argument("--threads", type=int, default=0,
                    help="encoder threads (Scorer.workers); 0: one per torch thread, 1: one torch pass")
    args = ap.parse_args(argv)

    words = args.word_list.split(",") if args.word_list else list(PAPER_WORDS[: args.words])
    cfg = SearchConfig(population=args.population, iterations=args.iterations, min_gap=args.min_gap,
                       library=args.library, trust_iou=args.trust_iou)
    scorer = create_scorer(args.scorer)
    scorer.workers = args.threads
    import torch

    print(f"scorer {scorer.id} on {scorer.device} ({torch.get_num_threads()} torch threads, "
          f"{scorer.encoder_threads()} encoder threads), batch {scorer.batch_size}; "
          f"N={cfg.population}, {cfg.iterations} iterations, library={cfg.library}, min_gap={cfg.min_gap}, "
          f"trust_iou={cfg.trust_iou}, seed={args.seed}")
    shape_mod.search_shape_outcome(words[0], scorer, SearchConfig(population=64, iterations=2, n_best=8,
                                   library=cfg.library, min_gap=cfg.min_gap, trust_iou=cfg.trust_iou), 0)  # warm-up
    if args.alternate:
        return alternate(scorer, words, cfg, args.seed, args.alternate)
    total = dict.fromkeys((*STAGES, "rest"), 0.0)
    wall_sum = search_sum = bare_sum = 0.0
    evals = encoded = 0
    print(f"\n{'word':<12}{'word s':>8}{'search s':>10}{'evals':>7}{'encoded':>9}{'bare enc s':>11}{'pipe/bare':>10}"
)
    for word in words:
        wall, inst, outcome = run_word(scorer, word, cfg, args.seed)
        for stage in STAGES:
            total[stage] += inst.clock.get(stage, 0.0)
        inner = sum(inst.clock.get(s, 0.0) for s in ("contours", "penalties", "masks", "encode", "similarity"))
        total["rest"] += wall - inst.clock.get("colour", 0.0) - inst.clock.get("anchor", 0.0) - inner \
            - inst.clock.get("operators", 0.0)
        wall_sum += wall
        search_sum += inst.search_s
        bare = bare_encoder_s(scorer, inst.evaluated, _rgb_of(scorer, word), args.rounds)
        bare_sum += bare
        evals += outcome.evaluations
        n_encoded = _encoded_count(inst)
        encoded += n_encoded
        line = (f"{word:<12}{wall:8.2f}{inst.search_s:10.2f}{outcome.evaluations:7d}{n_encoded:9d}"
                f"{bare:11.2f}{bare / inst.search_s:10.2f}")
        print(line, flush=True)
    n = len(words)
    print(f"\nwhere a word's time goes (mean per word, {wall_sum / n:.2f} s):")
    for stage in (*STAGES, "rest"):
        print(f"  {LABELS[stage]:<34}{total[stage] / n:7.3f} s {100 * total[stage] / wall_sum:6.1f} %")
    print(f"\n{wall_sum / n:.2f} s per word, search {search_sum / n:.2f} s, {evals / search_sum:.0f} evaluations/s "
          f"({encoded} of {evals} evaluations encoded, the rest from the cache)")
    print(f"bare encoder on the same evaluations: {bare_sum / n:.2f} s per word, {evals / bare_sum:.0f} images/s; "
          f"pipeline / bare encoder = {bare_sum / search_sum:.2f}")
    return 0


def alternate(scorer, words: list[str], cfg: SearchConfig, seed: int, rounds: int) -> int:
    """The words searched with the encoder threads (workers 0) and one torch pass (workers 1) in
    turn, the order swapped every round: median seconds per word of each."""
    times: dict[int, list[float]] = {0: [], 1: []}
    for r in range(rounds):
        for workers in (0, 1) if r % 2 == 0 else (1, 0):
            scorer.workers = workers
            t = time.perf_counter()
            for word in words:
                shape_mod.search_shape_outcome(word, scorer, cfg, seed)
            times[workers].append((time.perf_counter() - t) / len(words))
            print(f"round {r}: {'encoder threads' if workers == 0 else 'one torch pass'} {times[workers][-1]:.3f} s per word",
                  flush=True)
    print(f"median s per word: encoder threads {np.median(times[0]):.3f}, one torch pass {np.median(times[1]):.3f}")
    return 0


def _rgb_of(scorer, word: str) -> tuple[int, int, int]:
    from planner.colours import COLOURS

    return COLOURS[shape_mod.pick_colour(scorer, shape_mod.normalise_word(word))]


def _encoded_count(inst: Instrument) -> int:
    """Images the word's scorer calls actually encoded (anchor pick and search; the rest were cached)."""
    return sum(c.encoded for c in inst.caches)


if __name__ == "__main__":
    sys.exit(main())
