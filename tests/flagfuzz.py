"""The flag-fuzz property shared by the shows, gcs and compose suites.

For a parser and one of its numeric flags, a value either is refused — argparse exits 2 with one line
on stderr naming the flag — or is accepted as the finite number it reads, and the config built from it
passes its own validation. Nothing else (a traceback, a NaN let through) is allowed.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math

from hypothesis import strategies as st

#: the probe classes: NaN, ±inf, zero, negative, tiny, huge, over-long integers, junk
EDGE_VALUES = ["nan", "NaN", "inf", "-inf", "0", "-0", "-1", "-1e-9", "1e-300", "1e308", "-1e308", "1e400",
               "9" * 400, "1e9", "-5", "abc", "", " ", "0x10", "1_0"]
VALUES = st.one_of(
    st.sampled_from(EDGE_VALUES),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-10**6, max_value=10**6).map(str),
)


def numeric_flags(parser: argparse.ArgumentParser, skip: tuple[str, ...] = ()) -> list[str]:
    """Every option of the parser that reads a number (int or float), longest spelling."""
    out = []
    for action in parser._actions:  # noqa: SLF001 - argparse has no public listing
        kind = getattr(action.type, "__name__", "")
        if action.option_strings and kind in ("int", "float"):
            flag = max(action.option_strings, key=len)
            if flag not in skip:
                out.append(flag)
    return sorted(out)


def parse(parser: argparse.ArgumentParser, argv: list[str]) -> tuple[argparse.Namespace | None, str]:
    """parse_args, capturing stderr: (namespace or None when refused, stderr text)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            return parser.parse_args(argv), err.getvalue()
        except SystemExit as exc:
            assert exc.code == 2, f"{argv}: argparse exit {exc.code}"
            return None, err.getvalue()


def assert_refused_in_one_line(stderr: str, flag: str) -> None:
    """Exactly one line on stderr, naming the flag."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert flag in lines[0], (flag, lines[0])


def assert_accepted_finite(args: argparse.Namespace, parser: argparse.ArgumentParser, flag: str) -> float:
    """The parsed value of flag is a finite number; returns it."""
    dest = next(a.dest for a in parser._actions if flag in a.option_strings)  # noqa: SLF001
    value = getattr(args, dest)
    assert isinstance(value, int | float) and not isinstance(value, bool)
    assert math.isfinite(value), (flag, value)
    return value
