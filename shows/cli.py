"""``clipswarm check``, ``clipswarm export`` and ``clipswarm review``: thin commands over :mod:`shows`.

Exit codes: 0 done (check: no violation), 1 a violation (check) or an output that could not be
written, 2 bad input (a flag out of range, an unreadable or malformed show file, an output path that
is a device, FIFO or folder); always one line on stderr. A failed command changes no output.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from .errors import OutputError, OutputPathError, SettingError, ShowError
from .flags import FlagParser, add_options, build, flag_name, path_arg


def _fail(prog: str, message: object, code: int) -> int:
    print(f"{prog}: {message}", file=sys.stderr)
    return code


def _setting(exc: SettingError) -> str:
    """A SettingError raised by a core function names the field; the command names the flag."""
    return str(exc) if exc.name.startswith("--") else f"{flag_name(exc.name)}: {exc.problem}"


def check_main(argv: Sequence[str] | None = None) -> int:
    """Check a show file; exit 0 when safe, 1 on any violation, 2 on a bad file or flag."""
    from .safety import CheckConfig

    p = FlagParser(prog="clipswarm check", description="Sample a whole show and check it against its "
                   "safety envelope: closest pair, altitude, speeds, acceleration, sideways motion low.")
    p.add_argument("show", type=path_arg, help="show file (JSON)")
    p.add_argument("--png", type=path_arg, default=None, help="where to write the plot (default: <show>.check.png)")
    add_options(p, CheckConfig, title="sampling")
    args = p.parse_args(argv)
    from .io import check_output_path, read_show, write_atomic
    from .plots import report_png
    from .safety import check_show

    try:
        config = build(CheckConfig, args)
        show = read_show(args.show)
        png = args.png or args.show.with_suffix(".check.png")  # a regular file: it has a name
        check_output_path(png, "--png")
        report = check_show(show, config)
    except SettingError as exc:
        return _fail("clipswarm check", _setting(exc), 2)
    except ShowError as exc:
        return _fail("clipswarm check", exc, 2)
    print("\n".join(report.summary_lines()))
    try:
        write_atomic(png, report_png(report, show.title or args.show.name))
    except OutputError as exc:
        return _fail("clipswarm check", exc, 2 if isinstance(exc, OutputPathError) else 1)
    except OSError as exc:
        return _fail("clipswarm check", f"cannot write {png}: {exc.strerror or exc}", 1)
    print(f"plot: {png}")
    return 0 if report.ok else 1


def export_main(argv: Sequence[str] | None = None) -> int:
    """Export a show file to a Skybrush .skyc, a folder of per-drone Skybrush binary shows (.skyb, what
    the firmware plays onboard), or a folder of per-drone CSVs in Skybrush Studio's or Drone Show
    Software's layout (all or nothing)."""
    from .csvexport import SKYBRUSH_CSV_FPS

    p = FlagParser(prog="clipswarm export", description="Export a show to Skybrush .skyc, Skybrush binary .skyb "
                   "(one per drone), Skybrush Studio CSV or Drone Show Software (DSS) processed CSV.")
    p.add_argument("show", type=path_arg, help="show file (JSON)")
    p.add_argument("--to", choices=("skyc", "skyb", "skybrush-csv", "dss", "csv"), required=True,
                   help="skyc: one .skyc file; skyb: one Skybrush binary show per drone (what the Skybrush firmware "
                   "plays onboard); skybrush-csv: one Skybrush Studio CSV per drone (what DSS's import "
                   "and other tools read); dss: one DSS processed CSV per drone at 20 Hz (csv: the same as dss)")
    p.add_argument("--out", type=path_arg, required=True, help="output .skyc file (skyc) or folder (the others); a "
                   "folder is replaced as a whole and must hold nothing but Drone <n>.csv (or .skyb) files")
    p.add_argument("--fps", type=_fps_arg, default=None, help="samples per second of the skybrush-csv "
                   f"export, >= 1 and <= 100 (default: {SKYBRUSH_CSV_FPS:g}; Skybrush Studio's own default is 4)")
    args = p.parse_args(argv)
    if args.fps is not None and args.to != "skybrush-csv":
        return _fail("clipswarm export", f"--fps: applies to --to skybrush-csv only (not {args.to})", 2)
    from .csvexport import write_csv_dir, write_skybrush_csv_dir
    from .io import check_output_path, read_show, write_atomic
    from .skyb import skyb_warnings, write_skyb_dir
    from .skyc import skyc_bytes, skyc_warnings

    try:
        show = read_show(args.show)
        check_output_path(args.out, "--out", folder=args.to != "skyc")
    except ShowError as exc:
        return _fail("clipswarm export", exc, 2)
    try:
        if args.to == "skyc":
            write_atomic(args.out, skyc_bytes(show))
            for warning in skyc_warnings(show):
                print(f"clipswarm export: warning: {warning}", file=sys.stderr)
            print(f"wrote {args.out} ({show.drone_count} drones, {show.duration_s:.1f} s)")
        elif args.to == "skyb":
            paths = write_skyb_dir(show, args.out)
            for warning in skyb_warnings(show):
                print(f"clipswarm export: warning: {warning}", file=sys.stderr)
            print(f"wrote {len(paths)} Skybrush .skyb files into {args.out} ({show.duration_s:.1f} s)")
        elif args.to == "skybrush-csv":
            paths = write_skybrush_csv_dir(show, args.out, args.fps or SKYBRUSH_CSV_FPS)
            print(f"wrote {len(paths)} Skybrush CSV files into {args.out}")
        else:
            paths = write_csv_dir(show, args.out)
            print(f"wrote {len(paths)} DSS CSV files into {args.out}")
    except OutputError as exc:
        return _fail("clipswarm export", exc, 2 if isinstance(exc, OutputPathError) else 1)
    except ShowError as exc:
        return _fail("clipswarm export", exc, 2)
    except OSError as exc:
        return _fail("clipswarm export", f"cannot write {args.out}: {exc.strerror or exc}", 1)
    return 0


def _fps_arg(text: str) -> float:
    import argparse

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not (1 <= value <= 100):  # below one a second the CSV holds little more than the end points
        raise argparse.ArgumentTypeError(f"must be >= 1 and <= 100 per s, got {text!r}")
    return value


def review_main(argv: Sequence[str] | None = None) -> int:
    """Open a show in a Rerun viewer (the one installed with rerun-sdk, or one already running), serve
    it to a browser (--web, until Ctrl-C), or record it (--save, written whole or not at all).
    Exit 1 with one line, within the spawn timeout, when no viewer can start (no display)."""
    from .review import ReviewConfig
    from .viewer import ViewerConfig

    p = FlagParser(prog="clipswarm review", description="Show a show in Rerun: a 3D view from the audience, "
                   "drones in their light colours on the show_time timeline with trails, the formation on now, "
                   "the timeline of formations, closest pair and speeds.")
    p.add_argument("show", type=path_arg, help="show file (JSON)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--save", type=path_arg, default=None, help="write an .rrd file instead of opening a viewer")
    mode.add_argument("--web", action="store_true", help="serve a browser viewer (http://127.0.0.1:WEB_PORT) until "
                      "Ctrl-C instead of opening the native viewer")
    add_options(p, ReviewConfig, title="recording")
    add_options(p, ViewerConfig, title="viewer")
    args = p.parse_args(argv)
    from .io import read_show

    try:
        config = build(ReviewConfig, args)
        viewer_cfg = build(ViewerConfig, args)
        show = read_show(args.show)
        config.check_frames(show)
    except SettingError as exc:
        return _fail("clipswarm review", _setting(exc), 2)
    except ShowError as exc:
        return _fail("clipswarm review", exc, 2)
    if args.save:
        return _review_save(show, config, args.save)
    return _review_live(show, config, viewer_cfg, web=args.web)


def _review_save(show, config, path) -> int:
    from .io import AtomicOutputs
    from .review import ShowRecorder

    try:
        with AtomicOutputs() as out:
            target = out.reserve(path)
            try:
                rec = ShowRecorder.to_file(str(target), strict=True)
            except Exception as exc:  # noqa: BLE001 - unwritable file: one line, exit 1
                raise OutputError(f"cannot start Rerun: {exc}") from None
            try:
                rec.log_show(show, dt_s=config.dt_s, trail_s=config.trail_s)
                rec.finish()
            except Exception as exc:  # noqa: BLE001 - strict recorder: any logging error lands here
                raise OutputError(f"recording failed, nothing written: {str(exc)[:200]}") from None
    except OutputError as exc:
        return _fail("clipswarm review", exc, 2 if isinstance(exc, OutputPathError) else 1)
    print(f"wrote {path}")
    return 0


def _review_live(show, config, viewer_cfg, web: bool) -> int:
    """Stream the show to a native viewer, or serve it to a browser until Ctrl-C; deadlines on both."""
    import time

    from .review import ShowRecorder
    from .viewer import ViewerError, no_display_reason, serve_web, start_viewer

    try:
        if web:
            rec = ShowRecorder.unconnected(strict=True)
            url = serve_web(rec.stream, viewer_cfg, open_browser=no_display_reason() is None)
        else:
            viewer = start_viewer(viewer_cfg)
            rec = ShowRecorder.to_viewer(viewer.url, strict=True)
        rec.log_show(show, dt_s=config.dt_s, trail_s=config.trail_s)
        rec.close(viewer_cfg.flush_timeout_s)
        if not web:
            why = viewer.died()
            if why:
                raise ViewerError(why)
            rec.finish(viewer_cfg.flush_timeout_s)
            print(f"sent {show.title or 'the show'} to the Rerun viewer at {viewer.url}")
            return 0
    except ViewerError as exc:
        return _fail("clipswarm review", exc, 1)
    except Exception as exc:  # noqa: BLE001 - strict recorder: flush timeout, lost viewer
        return _fail("clipswarm review", f"the recording did not reach the viewer: {str(exc)[:200]}", 1)
    try:  # Ctrl-C is caught from the moment the line that invites it is printed
        print(f"serving the Rerun web viewer at {url} (Ctrl-C to stop)", flush=True)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        return 0
