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
    from planner.shape import add_search_arguments, seed_arg
    from shows.flags import FlagParser

    p = FlagParser(
        prog="clipswarm shape",
        description="Search the formation of M drones whose filled alpha-shape CLIP finds most like "
        "'A <colour> <word> shape' (the CLIPSwarm paper), and write DIR/<word>.json and DIR/<word>.png.",
    )
    p.add_argument("word", help="the word to shape, e.g. heart")
    p.add_argument("--scorer", default=DEFAULT_SCORER, help="scorer spec, e.g. openclip:ViT-B-32/openai (default: %(default)s)")
    p.add_argument("--seed", type=seed_arg, default=0, help="random seed; a seed makes a run exactly repeatable (default: %(default)s) [>= 0 and < 2**63]")
    p.add_argument("--out", type=Path, default=Path("shapes"), help="output folder (default: %(default)s)")
    p.add_argument("--rerun", type=Path, default=None, help="record each iteration's best image and scores to this .rrd file")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_search_arguments(p)
    return p


def shape_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``clipswarm shape``; returns the exit code (2 for bad input, 1 for failures)."""
    parser = build_shape_parser()
    args = parser.parse_args(argv)
    from shows.errors import OutputPathError, SettingError

    try:
        return _run_shape(args)
    except (PlannerError, SettingError, OutputPathError) as exc:
        print(f"clipswarm shape: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"clipswarm shape: cannot write output: {exc}", file=sys.stderr)
        return 1


def search_entity(word: str) -> str:
    """Entity path of a word's search in Rerun: ``plan/<word>`` (spaces and slashes as underscores)."""
    return "plan/" + word.replace(" ", "_").replace("/", "_")


def search_views(word: str):
    """Rerun layout of one word's search: the best image per iteration with its robots over it in pixel
    coordinates, beside the best and mean score in one plot (both on the ``iteration`` timeline)."""
    import rerun.blueprint as rrb

    base = search_entity(word)
    return rrb.Horizontal(
        rrb.Spatial2DView(name=f"{word}: best formation per iteration (final drones at the last)", origin=f"{base}/search"),
        rrb.TimeSeriesView(name=f"{word}: best and mean score", origin=f"{base}/score"),
        column_shares=[3, 2], name=f"search: {word}",
    )


def search_blueprint(word: str):
    """The whole layout of a ``shape --rerun`` recording."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(search_views(word), rrb.TimePanel(timeline="iteration", state="collapsed"),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))


def _log_score_style(recorder, word: str) -> None:
    recorder.call(lambda rr, rec: rec.log(f"{search_entity(word)}/score", rr.SeriesLines(
        names=["best", "mean"], colors=[(255, 200, 0), (120, 160, 255)], widths=[2.5, 1.5]), static=True))


def log_final_drones(recorder, word: str, points, rgb, image_size: int, iteration: int) -> None:
    """The final drones (post-processed, (M, 2) unit square) over their filled contour, in pixels."""
    from planner.render import Canvas, render_polygon

    base = search_entity(word)
    px = Canvas(image_size).to_pixels(points)
    img = render_polygon(points, tuple(rgb), image_size)
    recorder.log_at(f"{base}/search/image", "iteration", iteration, lambda rr: rr.Image(img))
    recorder.log_at(f"{base}/search/drones", "iteration", iteration, lambda rr: rr.Points2D(
        px, colors=[(0, 0, 0)], radii=max(0.6, image_size / 70)))


def log_cached_search(recorder, result, image_size: int = 128) -> None:
    """A cached word (no search ran): its score history and final drones, so its tab is not empty."""
    if recorder is None:
        return
    _log_score_style(recorder, result.word)
    for h in result.history:
        recorder.log_at(f"{search_entity(result.word)}/score", "iteration", int(h["iteration"]),
                        lambda rr, h=h: rr.Scalars([float(h["best"]), float(h["mean"])]))
    last = int(result.history[-1]["iteration"]) if result.history else 0
    log_final_drones(recorder, result.word, result.points, result.colour_rgb, image_size, last)


def search_progress(word: str, rgb: tuple[int, int, int], image_size: int, bar, recorder=None):
    """Per-iteration callback of a word's search: advance the progress ``bar`` and, given a
    :class:`shows.review.ShowRecorder`, log the best image with its robots over it (pixel coordinates)
    and the best and mean scores (one plot) to Rerun, on the ``iteration`` timeline."""
    import numpy as np

    from planner.render import Canvas, render_formation

    base = search_entity(word)
    canvas = Canvas(image_size)
    if recorder is not None:
        _log_score_style(recorder, word)

    def progress(record) -> None:
        bar.update(1)
        bar.set_postfix(best=f"{record.best:.4f}", mean=f"{record.mean:.4f}")
        if recorder is None:
            return
        img = render_formation(record.best_points, record.best_alpha, rgb, image_size, one_polygon=True)
        px = canvas.to_pixels(np.asarray(record.best_points))
        it = record.iteration
        recorder.log_at(f"{base}/search/image", "iteration", it, lambda rr: rr.Image(img))
        recorder.log_at(f"{base}/search/drones", "iteration", it, lambda rr: rr.Points2D(
            px, colors=[(60, 60, 60)], radii=max(0.5, image_size / 100)))
        recorder.log_at(f"{base}/score", "iteration", it, lambda rr: rr.Scalars([record.best, record.mean]))

    return progress


def _run_shape(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from planner.colours import COLOURS
    from planner.figures import shape_row_png
    from planner.fileio import json_bytes
    from planner.scorers import create_scorer
    from planner.shape import (
        normalise_word,
        pick_colour,
        search_config_from_args,
        search_shape_outcome,
        word_stem,
    )
    from planner.vocabulary import oov_warning
    from shows.errors import SettingError
    from shows.io import AtomicOutputs, check_output_path
    from shows.review import ShowRecorder

    word = normalise_word(args.word)
    cfg = search_config_from_args(args)
    warning = oov_warning(word, args.scorer)
    if warning:
        print(f"clipswarm shape: {warning}", file=sys.stderr)
    stem = word_stem(word)
    json_path, png_path = args.out / f"{stem}.json", args.out / f"{stem}.png"
    check_output_path(args.out, "--out", folder=True)  # bad output paths are refused before the search
    for path in (json_path, png_path):
        check_output_path(path, "output")
    if args.rerun is not None:
        if args.rerun.resolve() in (json_path.resolve(), png_path.resolve()):
            raise SettingError("--rerun", f"must differ from {json_path} and {png_path}")
        check_output_path(args.rerun, "--rerun")
    scorer = create_scorer(args.scorer)
    with AtomicOutputs() as out:  # the shape, its picture and the recording change together, or none does
        recorder = ShowRecorder.to_file(str(out.reserve(args.rerun)), "clipswarm-shape") if args.rerun else None
        colour = pick_colour(scorer, word)
        bar = tqdm(total=cfg.iterations, desc=word, unit="it", disable=args.no_progress, file=sys.stderr)
        progress = search_progress(word, COLOURS[colour], scorer.image_size, bar, recorder)
        try:
            result, outcome = search_shape_outcome(word, scorer, cfg, args.seed, progress, colour=colour)
            if recorder is not None:
                last = int(result.history[-1]["iteration"]) + 1 if result.history else cfg.iterations
                log_final_drones(recorder, word, result.points, result.colour_rgb, scorer.image_size, last)
                recorder.send_blueprint(search_blueprint(word))
        finally:
            bar.close()
            if recorder is not None:
                recorder.finish()
        out.write(json_path, json_bytes(result.to_json()))
        out.write(png_path, shape_row_png(result, outcome))
        if recorder is not None and recorder.failed:
            out.discard(args.rerun)
            print(f"clipswarm shape: warning: Rerun recording failed, {args.rerun} not written", file=sys.stderr)
    print(f"{word}: {result.prompt!r}  score {result.score:.4f}  -> {json_path}")
    return 0
