"""``clipswarm shape``: one word to a CLIP-scored formation (JSON + the paper's Fig. 5 row as PNG)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from planner.errors import PlannerError

#: The scorer used when --scorer is not given (the embedded, contour-trained model once it ships).
DEFAULT_SCORER = "embedded"


def build_shape_parser() -> argparse.ArgumentParser:
    """The argument parser of ``clipswarm shape``."""
    from planner.shape import add_search_arguments

    p = argparse.ArgumentParser(
        prog="clipswarm shape",
        description="Search the formation of M drones whose filled alpha-shape CLIP finds most like "
        "'A <colour> <word> shape' (the CLIPSwarm paper), and write DIR/<word>.json and DIR/<word>.png.",
    )
    p.add_argument("word", help="the word to shape, e.g. heart")
    p.add_argument("--scorer", default=DEFAULT_SCORER, help="scorer spec, e.g. openclip:ViT-B-32/openai (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="random seed; a seed makes a run exactly repeatable (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("shapes"), help="output folder (default: %(default)s)")
    p.add_argument("--rerun", type=Path, default=None, help="record each iteration's best image and scores to this .rrd file")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_search_arguments(p)
    return p


def shape_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``clipswarm shape``; returns the exit code (2 for bad input, 1 for failures)."""
    parser = build_shape_parser()
    args = parser.parse_args(argv)
    try:
        return _run_shape(args)
    except PlannerError as exc:
        print(f"clipswarm shape: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"clipswarm shape: cannot write output: {exc}", file=sys.stderr)
        return 1


def search_progress(word: str, rgb: tuple[int, int, int], image_size: int, bar, recorder=None):
    """Per-iteration callback of a word's search: advance the progress ``bar`` and, given a
    :class:`shows.review.ShowRecorder`, log the best image and the best/mean scores to Rerun."""
    from planner.render import render_formation

    def progress(record) -> None:
        bar.update(1)
        bar.set_postfix(best=f"{record.best:.4f}", mean=f"{record.mean:.4f}")
        if recorder is None:
            return
        img = render_formation(record.best_points, record.best_alpha, rgb, image_size, one_polygon=True)
        recorder.log_at(f"plan/{word}/iteration", "iteration", record.iteration, lambda rr: rr.Image(img))
        recorder.log_at(f"plan/{word}/score/best", "iteration", record.iteration, lambda rr: rr.Scalars(record.best))
        recorder.log_at(f"plan/{word}/score/mean", "iteration", record.iteration, lambda rr: rr.Scalars(record.mean))

    return progress


def _run_shape(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from planner.colours import COLOURS
    from planner.figures import shape_row_png
    from planner.fileio import atomic_write_bytes, atomic_write_json
    from planner.scorers import create_scorer
    from planner.shape import normalise_word, pick_colour, search_config_from_args, search_shape_outcome
    from shows.review import ShowRecorder

    word = normalise_word(args.word)
    cfg = search_config_from_args(args)
    scorer = create_scorer(args.scorer)
    recorder = None
    if args.rerun:
        args.rerun.parent.mkdir(parents=True, exist_ok=True)
        recorder = ShowRecorder.to_file(str(args.rerun), "clipswarm-shape")
    colour = pick_colour(scorer, word)
    bar = tqdm(total=cfg.iterations, desc=word, unit="it", disable=args.no_progress, file=sys.stderr)
    progress = search_progress(word, COLOURS[colour], scorer.image_size, bar, recorder)
    try:
        result, outcome = search_shape_outcome(word, scorer, cfg, args.seed, progress, colour=colour)
    finally:
        bar.close()
    if recorder is not None:
        pts = result.points * [1, -1]
        recorder.log_at(f"plan/{word}/drones", "iteration", cfg.iterations,
                        lambda rr: rr.Points2D(pts, colors=[result.colour_rgb], radii=0.012))
        recorder.close()
    stem = word.replace(" ", "_").replace("/", "_")
    atomic_write_json(args.out / f"{stem}.json", result.to_json())
    atomic_write_bytes(args.out / f"{stem}.png", shape_row_png(result, outcome))
    print(f"{word}: {result.prompt!r}  score {result.score:.4f}  -> {args.out / (stem + '.json')}")
    return 0
