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


def _run_shape(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from planner.colours import COLOURS
    from planner.figures import shape_row_png
    from planner.fileio import atomic_write_bytes, atomic_write_json
    from planner.recording import SearchRecorder
    from planner.render import render_formation
    from planner.scorers import create_scorer
    from planner.shape import normalise_word, pick_colour, search_config_from_args, search_shape_outcome

    word = normalise_word(args.word)
    cfg = search_config_from_args(args)
    scorer = create_scorer(args.scorer)
    recorder = SearchRecorder(args.rerun) if args.rerun else None
    colour = pick_colour(scorer, word)
    bar = tqdm(total=cfg.iterations, desc=word, unit="it", disable=args.no_progress, file=sys.stderr)

    def progress(record) -> None:
        bar.update(1)
        bar.set_postfix(best=f"{record.best:.4f}", mean=f"{record.mean:.4f}")
        if recorder is not None:
            image = render_formation(record.best_points, record.best_alpha, COLOURS[colour], scorer.image_size, one_polygon=True)
            recorder.log_iteration(word, record.iteration, image, record.best, record.mean)

    try:
        result, outcome = search_shape_outcome(word, scorer, cfg, args.seed, progress, colour=colour)
    finally:
        bar.close()
    if recorder is not None:
        recorder.log_points(word, cfg.iterations, result.points, result.colour_rgb)
        recorder.close()
    stem = word.replace(" ", "_").replace("/", "_")
    atomic_write_json(args.out / f"{stem}.json", result.to_json())
    atomic_write_bytes(args.out / f"{stem}.png", shape_row_png(result, outcome))
    print(f"{word}: {result.prompt!r}  score {result.score:.4f}  -> {args.out / (stem + '.json')}")
    return 0
