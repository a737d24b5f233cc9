"""``clipswarm plan``: words → formations (cached CLIP searches) → a checked show file + storyboard PNG.

Every setting is checked before any search starts (one line, exit 2); the show, its storyboard and the
Rerun recording are written together or not at all (a failed plan leaves earlier outputs as they were).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from shows.flags import FlagParser, add_options, build, path_arg
from shows.model import SafetyEnvelope

from .config import ComposeConfig

DEFAULT_CACHE = Path("~/.cache/clipswarm/shapes")


def build_plan_parser() -> argparse.ArgumentParser:
    """The argument parser of ``clipswarm plan``."""
    from planner.cli import DEFAULT_SCORER
    from planner.shape import add_search_arguments, seed_arg

    p = FlagParser(
        prog="clipswarm plan",
        description="Search a formation for each word (reusing cached results), compose them into a timed, "
        "collision-free show for --drones drones, check it, and write the show file and a storyboard PNG.",
    )
    p.add_argument("words", help='comma-separated words, e.g. "cat, lemon, apple"')
    p.add_argument("--scorer", default=DEFAULT_SCORER, help="scorer spec, e.g. openclip:ViT-B-32/openai (default: %(default)s)")
    p.add_argument("--seed", type=seed_arg, default=0, help="random seed of every word's search (default: %(default)s) [>= 0 and < 2**63]")
    p.add_argument("--out", type=path_arg, default=Path("show.json"), help="show file to write; the storyboard goes "
                   "beside it as <out>.png (default: %(default)s)")
    p.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="folder of cached shape results (default: %(default)s)")
    p.add_argument("--rerun", type=path_arg, default=None, help="record the searches and the show to this .rrd file")
    p.add_argument("--title", default="", help="show title (default: the words)")
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    add_search_arguments(p)
    add_options(p, ComposeConfig, title="composition")
    add_options(p, SafetyEnvelope, title="safety envelope")
    return p


def cache_key(word: str, scorer_spec: str, seed: int, settings: dict) -> str:
    """Hex digest identifying one search (word, scorer and its weights, seed, settings)."""
    from planner.scorers import scorer_fingerprint

    scorer = scorer_fingerprint(scorer_spec)
    extra = {}
    if settings.get("library"):
        from planner.library import library_digest

        extra["library"] = library_digest()
    blob = json.dumps({"word": word, "scorer": scorer, "seed": seed, "settings": settings} | extra, sort_keys=True)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()[:20]


def _cached(path: Path):  # -> planner.shape.ShapeResult | None
    """The shape cached at ``path``, or None when there is none. An entry that cannot be read (truncated,
    not JSON, a field missing) is a miss: one warning naming it, and the word is searched again and the
    entry rewritten."""
    from planner.errors import PlannerError, first_line
    from planner.shape import ShapeResult

    if not path.exists():
        return None
    try:
        return ShapeResult.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, PlannerError) as exc:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        print(f"clipswarm plan: warning: cache entry {path} cannot be read ({first_line(exc, 200)}); searching again",
              file=sys.stderr)
        return None


def _shapes(args: argparse.Namespace, words: list[str], recorder, search_m: int | None = None) -> list:
    """One ShapeResult per word (cached or searched); the search runs on ``search_m`` robots (default
    ``--drones``): the paper's M where the fill places the drones."""
    from dataclasses import replace

    from tqdm import tqdm

    from planner.cli import log_cached_search, search_progress
    from planner.colours import COLOURS
    from planner.fileio import atomic_write_json
    from planner.scorers import create_scorer
    from planner.shape import (
        ShapeResult,
        normalise_word,
        pick_colour,
        search_config_from_args,
        search_shape_outcome,
        word_stem,
    )
    from planner.vocabulary import oov_warning

    cfg = search_config_from_args(args)
    if search_m is not None and search_m != cfg.drones:
        cfg = replace(cfg, drones=search_m)
        cfg.validate()
    cache = args.cache.expanduser()
    for word in words:  # every warning before the first search starts
        warning = oov_warning(normalise_word(word), args.scorer)
        if warning:
            print(f"clipswarm plan: {warning}", file=sys.stderr)
    scorer, results = None, []
    for word in words:
        path = cache / f"{word_stem(word)}-{cache_key(word, args.scorer, args.seed, cfg.to_dict())}.json"
        cached = _cached(path)
        if cached is not None:
            results.append(cached)
            log_cached_search(recorder, results[-1])
            print(f"{word}: cached ({path})", file=sys.stderr)
            continue
        if scorer is None:
            scorer = create_scorer(args.scorer)
        word = normalise_word(word)
        colour = pick_colour(scorer, word)
        bar = tqdm(total=cfg.iterations, desc=word, unit="it", disable=args.no_progress, file=sys.stderr)

        progress = search_progress(word, COLOURS[colour], scorer.image_size, bar, recorder)

        try:
            result, _ = search_shape_outcome(word, scorer, cfg, args.seed, progress, colour=colour)
        finally:
            bar.close()
        atomic_write_json(path, result.to_json())
        # compose from what the cache holds (points rounded to 1e-6), so a rerun gives the same show
        results.append(ShapeResult.from_json(result.to_json()))
    return results


def plan_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``clipswarm plan``: 0 ok, 1 no safe show / cannot write, 2 bad input."""
    from planner.errors import PlannerError
    from shows.errors import OutputError, OutputPathError, SettingError, ShowError

    from .errors import ComposeError, ComposeInputError

    args = build_plan_parser().parse_args(argv)
    words = [" ".join(w.split()).lower() for w in args.words.split(",")]
    if not all(words):
        print("clipswarm plan: empty word in the list", file=sys.stderr)
        return 2
    try:
        compose_cfg = plan_config(args, words)
        return _run_plan(args, words, compose_cfg)
    except (ComposeInputError, SettingError, OutputPathError) as exc:
        print(f"clipswarm plan: {exc}", file=sys.stderr)
        return 2
    except (ComposeError, OutputError) as exc:  # a ComposeError is a PlannerError: no safe show is exit 1
        print(f"clipswarm plan: {exc}", file=sys.stderr)
        return 1
    except PlannerError as exc:  # a bad word, scorer or setting
        print(f"clipswarm plan: {exc}", file=sys.stderr)
        return 2
    except ShowError as exc:  # the composed show is outside what a show file may hold (nothing written)
        print(f"clipswarm plan: the composed show cannot be written: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"clipswarm plan: cannot write output: {exc}", file=sys.stderr)
        return 1


def plan_config(args: argparse.Namespace, words: list[str]) -> ComposeConfig:
    """The composition settings of ``plan`` from its flags, with every check that needs no search:
    ranges (SettingError naming the flag), text lengths, and the output paths (OutputPathError)."""
    from shows.errors import SettingError
    from shows.io import MAX_TEXT, check_output_path

    compose_cfg = build(ComposeConfig, args, safety=build(SafetyEnvelope, args))
    title = args.title or ", ".join(words)
    if len(title) > MAX_TEXT["title"]:
        raise SettingError("--title", f"the show title is {len(title)} characters; at most {MAX_TEXT['title']}")
    long = [w for w in words if len(w) > MAX_TEXT["word"]]
    if long:
        raise SettingError("words", f"a word of {len(long[0])} characters; at most {MAX_TEXT['word']}")
    check_output_path(args.out, "--out")
    if not args.out.name or args.out.suffix == ".png":
        raise SettingError("--out", f"{args.out} cannot be a show file (its storyboard would overwrite it)")
    check_output_path(args.out.with_suffix(".png"), "storyboard")
    if args.rerun is not None:
        if args.rerun.resolve() in (args.out.resolve(), args.out.with_suffix(".png").resolve()):
            raise SettingError("--rerun", "must differ from the show file and its storyboard")
        check_output_path(args.rerun, "--rerun")
    return compose_cfg


def _run_plan(args: argparse.Namespace, words: list[str], compose_cfg: ComposeConfig) -> int:
    from shows.io import AtomicOutputs, show_text
    from shows.review import ShowRecorder

    from .compose import FormationInput, compose_show
    from .fill import search_drones
    from .storyboard import storyboard_png

    png = args.out.with_suffix(".png")
    with AtomicOutputs() as out:  # all three outputs change together, or none does
        rrd = out.reserve(args.rerun) if args.rerun else None
        recorder = ShowRecorder.to_file(str(rrd), "clipswarm-plan") if rrd else None
        try:
            results = _shapes(args, words, recorder, search_drones(args.drones, compose_cfg))
            formations = [FormationInput(word=r.word, points=r.points, colour=r.colour,
                                         colour_rgb=tuple(r.colour_rgb), prompt=r.prompt, scorer=r.scorer,
                                         score=r.score) for r in results]
            meta = {"words": words, "seed": args.seed, "scorer_spec": args.scorer,
                    "search": results[0].settings if results else {}}
            outcome = compose_show(formations, args.drones, compose_cfg,
                                   title=args.title or ", ".join(words), meta=meta)
            out.write(args.out, show_text(outcome.show).encode("utf-8"))
            out.write(png, storyboard_png(outcome.show))
            if recorder is not None:  # the show's layout, one more tab per word's search
                from planner.cli import search_views

                recorder.log_show(outcome.show, extra_views=[search_views(r.word) for r in results])
        finally:
            if recorder is not None:
                recorder.finish()
        if recorder is not None and recorder.failed:
            out.discard(args.rerun)
            print(f"clipswarm plan: warning: Rerun recording failed, {args.rerun} not written", file=sys.stderr)
    for tr in outcome.transitions:
        print(f"transition to {tr.to}: {tr.method}, {tr.duration_s:.1f} s"
              f" ({tr.straight_conflicts} straight-line conflicts)")
    print("\n".join(outcome.report.summary_lines()))
    print(f"wrote {args.out} and {png}")
    if recorder is not None and not recorder.failed:
        print(f"wrote {args.rerun}")
    return 0
