"""The one console command, ``clipswarm``, dispatching to subcommands owned by the packages.

Each subcommand is a ``main(argv) -> int`` function in its package; it is imported only when
that subcommand runs, so ``clipswarm sitl --help`` never imports torch. ``main`` always returns the
exit code (argparse's exits included): 0 done, 1 refused / unsafe / could not write, 2 bad input
with one line on stderr naming the flag, field or file.
"""

from __future__ import annotations

import gc
import importlib
import os
import sys
from collections.abc import Sequence

#: subcommand -> (module, function, one-line help). Owned by the packages named in the module path.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "shape": ("planner.cli", "shape_main", "search the CLIP-scored formation of one word"),
    "words": ("planner.vocabulary", "words_main", "list the words the embedded scorer knows (--json too)"),
    "sitl": ("sitl.cli", "main", "run a JSBSim MAVLink fleet that behaves like ArduPilot Copter"),
    "fly": ("gcs.cli", "fly_main", "fly a show over MAVLink: pre-flight, ORCA-corrected setpoints, LEDs, failsafes, report"),
    "rehearse": ("gcs.cli", "rehearse_main", "rehearse a show against a SITL fleet started with its homes, with faults; report"),
    "plan": ("planner.compose.cli", "plan_main", "words to a checked, collision-free show file (+ storyboard PNG)"),
    "check": ("shows.cli", "check_main", "safety-check a show file (report + PNG; exit 1 on violation)"),
    "export": ("shows.cli", "export_main", "export a show file to Skybrush .skyc or per-drone DSS CSV"),
    "review": ("shows.cli", "review_main", "open or record a show in Rerun (show_time timeline)"),
}


def _usage() -> str:
    width = max(len(name) for name in COMMANDS)
    lines = ["usage: clipswarm COMMAND [options]   (clipswarm COMMAND --help for its options)", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, _, help_) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``clipswarm``; returns the process exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print(f"clipswarm: unknown command {name!r}; choose from {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    module, func, _ = COMMANDS[name]
    entry = getattr(importlib.import_module(module), func)
    try:
        return int(entry(rest))
    except SystemExit as exc:  # argparse: --help (0) or a bad flag (2, one line already printed)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)


def run() -> None:
    """The console script (and ``python -m clipswarm``): :func:`main`, then exit with its code.

    Before the interpreter shuts down, the objects it holds are put out of the cyclic garbage
    collector's reach (``gc.freeze``). Its collections at shutdown walked every object that torch,
    torchvision and open_clip create at import and freed nothing the process's exit would not: 1.5-1.8 s
    of a ``clipswarm shape``'s 15 s on the 2 cores (docs/scorer.md, "Session 12"). Reference counting still
    releases everything else at exit and atexit handlers still run; every file is written and closed
    (atomically) before :func:`main` returns.

    Standard output that cannot be written ends the command without a traceback: 141 when its reader
    went away (the shell's code for SIGPIPE, so that ``check | head`` never reads as a violation), 1
    with one line when it fails otherwise (``> /dev/full``). Ctrl-C that a command does not handle
    itself ends it with one line and 130 (every output is written atomically at the end, so none changed).
    """
    out = sys.stdout = _WatchedStream(sys.stdout)
    try:
        code = main()
        out.flush()
    except KeyboardInterrupt:  # Ctrl-C where a command does not handle it itself: outputs are atomic
        print("clipswarm: interrupted; its output files are as they were", file=sys.stderr)
        code = 130  # 128 + SIGINT, as a shell reports it
    except OSError:
        if out.failed is None:
            raise
        # the reader went away (``clipswarm check show.json | head -1``) or the disk is full
        sys.stdout = out.stream
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # what is still buffered goes nowhere
        if isinstance(out.failed, BrokenPipeError):
            code = 141  # what a shell reports for a writer its reader left (128 + SIGPIPE): not a verdict
        else:
            print(f"clipswarm: cannot write standard output: {out.failed.strerror or out.failed}", file=sys.stderr)
            code = 1
    gc.freeze()
    sys.exit(code)


class _WatchedStream:
    """Standard output as it was, remembering the OSError its last write or flush raised (``failed``)."""

    def __init__(self, stream) -> None:  # noqa: ANN001 - a text stream
        self.stream = stream
        self.failed: OSError | None = None

    def write(self, text: str) -> int:
        try:
            return self.stream.write(text)
        except OSError as exc:
            self.failed = exc
            raise

    def flush(self) -> None:
        try:
            self.stream.flush()
        except OSError as exc:
            self.failed = exc
            raise

    def __getattr__(self, name: str):  # noqa: ANN204 - isatty, fileno, encoding ... as the stream has them
        return getattr(self.stream, name)
