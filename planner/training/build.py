"""Rebuild the embedded scorer from nothing: icons -> dataset -> training -> checkpoint.

    .venv/bin/python -m planner.training.build            # writes planner/embedded/<name>.safetensors

Seeded; about 57 minutes on 2 CPU cores (the download takes seconds, the dataset 1.5 minutes, the base
model 34, the two hard-negative rounds 21; a cached base model skips its 34). The dataset is cached in
``--cache`` (default ``~/.cache/clipswarm``); npm must be on PATH for the first run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from planner.training.dataset import DatasetConfig
from planner.training.icons import default_cache_dir
from planner.training.mining import MineConfig
from planner.training.samples import SampleConfig
from planner.training.train import RoundConfig, TrainConfig

EMBEDDED_DIR = Path(__file__).resolve().parents[1] / "embedded"


def _parser() -> argparse.ArgumentParser:
    t, d, r, m = TrainConfig(), DatasetConfig(), RoundConfig(), MineConfig()
    p = argparse.ArgumentParser(
        prog="python -m planner.training.build",
        description="Train the embedded contour CLIP scorer from the pinned Iconify sets.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--name", default=t.model_name, help="model config name (planner/embedded/configs/NAME.json)")
    p.add_argument("--out", type=Path, default=None,
                   help="checkpoint path (default planner/embedded/NAME.safetensors)")
    p.add_argument("--cache", type=Path, default=default_cache_dir(), help="download and dataset cache")
    p.add_argument("--config-dir", type=Path, default=EMBEDDED_DIR / "configs", help="open_clip config folder")
    p.add_argument("--steps", type=int, default=t.steps, help="training steps")
    p.add_argument("--batch-size", type=int, default=t.batch_size, help="batch size")
    p.add_argument("--lr", type=float, default=t.lr, help="peak learning rate")
    p.add_argument("--rounds", type=int, default=r.rounds,
                   help="hard-negative rounds after the base schedule (mine the search's over-rated shapes, fine-tune)")
    p.add_argument("--round-steps", type=int, default=r.steps, help="fine-tuning steps per round")
    p.add_argument("--mine-words", type=int, default=m.words_per_round, help="training words searched per round")
    p.add_argument("--cuts", type=int, default=r.cuts,
                   help="training outlines with a slot or wedge cut into them, made per round as negatives")
    p.add_argument("--seed", type=int, default=t.seed, help="seed of the split, the samples and the weights")
    p.add_argument("--threads", type=int, default=t.threads, help="torch threads")
    p.add_argument("--limit-per-set", type=int, default=d.limit_per_set,
                   help="use at most this many named icons per set (0: all; for smoke tests)")
    p.add_argument("--words", default="", help="comma-separated words to keep (empty: all; for smoke tests)")
    p.add_argument("--workers", type=int, default=d.workers, help="processes rendering the icons")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def main(argv: list[str] | None = None) -> int:
    """Console entry: returns the exit code (2 for bad input)."""
    args = _parser().parse_args(argv)
    from planner.errors import PlannerError

    if args.steps < 1 or args.batch_size < 8:
        print("build: --steps must be >= 1 and --batch-size >= 8", file=sys.stderr)
        return 2
    if args.rounds < 0 or args.round_steps < 1 or args.mine_words < 1 or args.cuts < 0:
        print("build: --rounds and --cuts must be >= 0, --round-steps and --mine-words >= 1", file=sys.stderr)
        return 2
    if not (args.config_dir / f"{args.name}.json").is_file():
        print(f"build: no model config {args.config_dir / (args.name + '.json')}", file=sys.stderr)
        return 2
    out = args.out or (EMBEDDED_DIR / f"{args.name}.safetensors")
    log = None if args.quiet else (lambda msg: print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True))
    try:
        run(args, out, log)
    except PlannerError as exc:
        print(f"build: {exc}", file=sys.stderr)
        return 1
    return 0


def _dataset_config(dcfg: DatasetConfig) -> dict:
    """The dataset config as plain data, its word sets sorted (a frozenset's order changes between runs)."""
    return dataclasses.asdict(dcfg) | {"words": sorted(dcfg.words), "core_words": sorted(dcfg.core_words)}


def _dataset_key(dcfg: DatasetConfig) -> str:
    """Cache key of a dataset: its config and the source of every module that shapes it."""
    import hashlib

    here = Path(__file__).resolve().parent
    h = hashlib.sha256(repr(_dataset_config(dcfg)).encode())
    for name in ("icons.py", "names.py", "raster.py", "dataset.py", "icons/package-lock.json"):
        h.update((here / name).read_bytes())
    return f"seed{dcfg.seed}-{h.hexdigest()[:12]}"


def dataset_path(cache: Path, dcfg: DatasetConfig) -> Path:
    """Where :func:`run` caches the dataset built with ``dcfg``."""
    return cache / f"dataset-{_dataset_key(dcfg)}.pkl"


def base_path(cache: Path, model_config: Path, dcfg: DatasetConfig, tcfg: TrainConfig, scfg: SampleConfig) -> Path:
    """Where the base model (before the hard-negative rounds) is cached: keyed by the dataset and
    every config that shapes it (edit the code of the schedule itself and delete the file)."""
    import hashlib

    h = hashlib.sha256(model_config.read_bytes())
    h.update(repr((_dataset_key(dcfg), dataclasses.asdict(tcfg), dataclasses.asdict(scfg))).encode())
    return cache / f"base-{tcfg.model_name}-{h.hexdigest()[:12]}.safetensors"


def cached_dataset(cache: Path, dcfg: DatasetConfig = DatasetConfig()):  # noqa: B008
    """The dataset built with ``dcfg``, from the cache when it is there (built and cached otherwise)."""
    from planner.training.dataset import SilhouetteDataset, build_dataset

    ds_path = dataset_path(cache, dcfg)
    if ds_path.is_file():
        return SilhouetteDataset.load(ds_path)
    ds = build_dataset(cache, dcfg)
    ds_path.parent.mkdir(parents=True, exist_ok=True)
    ds.save(ds_path)
    return ds


def run(args: argparse.Namespace, out: Path, log) -> dict:
    """Build the dataset, train the base model (or take it from the cache), run the hard-negative
    rounds on it and save; returns the sidecar metadata."""
    from planner.training.train import config_dict, save_checkpoint, train

    t0 = time.time()
    dcfg = DatasetConfig(
        seed=args.seed,
        limit_per_set=args.limit_per_set,
        words=frozenset(w.strip() for w in args.words.split(",") if w.strip()),
        workers=args.workers,
    )
    ds_path = dataset_path(args.cache, dcfg)
    ds = cached_dataset(args.cache, dcfg)
    if log:
        log(f"dataset {ds_path.name}: {ds.stats} ({time.time() - t0:.0f} s)")
    tcfg = TrainConfig(model_name=args.name, steps=args.steps, batch_size=args.batch_size, lr=args.lr,
                       seed=args.seed, threads=args.threads)
    scfg = SampleConfig()
    rcfg = RoundConfig(rounds=args.rounds, steps=args.round_steps, cuts=args.cuts)
    mcfg = MineConfig(words_per_round=args.mine_words)
    base = base_path(args.cache, args.config_dir / f"{args.name}.json", dcfg, tcfg, scfg)
    if base.is_file():
        history = json.loads(base.with_suffix(".json").read_text(encoding="utf-8"))["history"]
        if log:
            log(f"base model from the cache: {base.name}")
    else:
        model, history = train(ds, args.config_dir, tcfg, scfg, log)
        base.parent.mkdir(parents=True, exist_ok=True)
        save_checkpoint(model, base, {"history": history})
    # Stage 2 always starts from the stored base, so a cached base and a fresh one give the same result.
    model, more = train(ds, args.config_dir, dataclasses.replace(tcfg, steps=0), scfg, log, rcfg, mcfg,
                        init_weights=base)
    history = history + more
    meta = {
        "model": args.name,
        "config": config_dict(tcfg, scfg) | {"rounds": dataclasses.asdict(rcfg), "mining": dataclasses.asdict(mcfg)},
        "dataset": {**_dataset_config(dcfg), "stats": ds.stats},
        "vocabulary": ds.vocabulary("train"),
        "word_colours": ds.word_colours,
        "history": history,
        "build_s": round(time.time() - t0, 1),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(model, out, meta)
    if log:
        log(f"saved {out} ({out.stat().st_size / 1e6:.1f} MB) after {time.time() - t0:.0f} s")
    return meta


if __name__ == "__main__":
    sys.exit(main())
