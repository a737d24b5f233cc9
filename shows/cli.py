"""``clipswarm check``, ``clipswarm export`` and ``clipswarm review``: thin commands over :mod:`shows`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path

from .errors import ShowError


def _fail(prog: str, exc: Exception, code: int) -> int:
    print(f"{prog}: {exc}", file=sys.stderr)
    return code


def check_main(argv: Sequence[str] | None = None) -> int:
    """Check a show file; exit 0 when safe, 1 on any violation, 2 on a bad file."""
    from .safety import CheckConfig

    p = argparse.ArgumentParser(prog="clipswarm check", description="Sample a whole show and check it against its "
                                "safety envelope: closest pair, altitude, speeds, acceleration, sideways motion low.")
    p.add_argument("show", type=Path, help="show file (JSON)")
    p.add_argument("--png", type=Path, default=None, help="where to write the plot (default: <show>.check.png)")
    for f in fields(CheckConfig):
        p.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default,
                       help=f"{f.name} (default: %(default)s)")
    args = p.parse_args(argv)
    from .io import read_show, write_atomic
    from .plots import report_png
    from .safety import check_show

    try:
        show = read_show(args.show)
        report = check_show(show, CheckConfig(**{f.name: getattr(args, f.name) for f in fields(CheckConfig)}))
    except ShowError as exc:
        return _fail("clipswarm check", exc, 2)
    print("\n".join(report.summary_lines()))
    png = args.png or args.show.with_suffix(".check.png")
    try:
        write_atomic(png, report_png(report, show.title or args.show.name))
    except OSError as exc:
        return _fail("clipswarm check", f"cannot write {png}: {exc}", 1)
    print(f"plot: {png}")
    return 0 if report.ok else 1


def export_main(argv: Sequence[str] | None = None) -> int:
    """Export a show file to a Skybrush .skyc or a folder of per-drone DSS CSVs."""
    p = argparse.ArgumentParser(prog="clipswarm export", description="Export a show to Skybrush .skyc or DSS CSV.")
    p.add_argument("show", type=Path, help="show file (JSON)")
    p.add_argument("--to", choices=("skyc", "csv"), required=True, help="skyc: one .skyc file; csv: one CSV per drone")
    p.add_argument("--out", type=Path, required=True, help="output .skyc file (skyc) or folder (csv)")
    args = p.parse_args(argv)
    from .csvexport import write_csv_dir
    from .io import read_show, write_atomic
    from .skyc import skyc_bytes

    try:
        show = read_show(args.show)
        if args.to == "skyc":
            write_atomic(args.out, skyc_bytes(show))
            print(f"wrote {args.out} ({show.drone_count} drones, {show.duration_s:.1f} s)")
        else:
            paths = write_csv_dir(show, args.out)
            print(f"wrote {len(paths)} CSV files into {args.out}")
    except ShowError as exc:
        return _fail("clipswarm export", exc, 2)
    except OSError as exc:
        return _fail("clipswarm export", f"cannot write {args.out}: {exc}", 1)
    return 0


def review_main(argv: Sequence[str] | None = None) -> int:
    """Open (spawn a viewer) or record (--save) a show in Rerun."""
    p = argparse.ArgumentParser(prog="clipswarm review", description="Show a show in Rerun: drones as coloured "
                                "points on the show_time timeline, trails and formation images.")
    p.add_argument("show", type=Path, help="show file (JSON)")
    p.add_argument("--save", type=Path, default=None, help="write an .rrd file instead of spawning a viewer")
    p.add_argument("--dt-s", type=float, default=0.2, help="seconds between logged frames (default: %(default)s)")
    args = p.parse_args(argv)
    from .io import read_show
    from .review import ShowRecorder

    try:
        show = read_show(args.show)
    except ShowError as exc:
        return _fail("clipswarm review", exc, 2)
    if args.dt_s <= 0:
        return _fail("clipswarm review", "--dt-s must be > 0", 2)
    try:
        rec = ShowRecorder.to_file(str(args.save)) if args.save else ShowRecorder.spawn()
    except Exception as exc:  # noqa: BLE001 - no viewer / unwritable file: one line, exit 1
        return _fail("clipswarm review", f"cannot start Rerun: {exc}", 1)
    rec.log_show(show, dt_s=args.dt_s)
    rec.close()
    if args.save:
        print(f"wrote {args.save}")
    return 0
