"""Settings with ranges, and the command-line flags made from them: the one flags helper.

Every setting is a field of a frozen config dataclass, with its default, its range and its unit
defined once, in the field (``x_m: float = bounded(3.0, gt=0, le=100, unit="m")``), and its meaning
in the attribute docstring right under it. From that:

- :func:`validate` checks an instance (config dataclasses call it in ``__post_init__``): every float
  finite, every number in its range, else :class:`~shows.errors.SettingError` naming the field;
- :func:`add_options` adds ``--[prefix-]field-name`` for every scalar field to an argparse parser,
  with the docstring, default and range in ``--help`` and the range checked while parsing, so a bad
  value is one line naming the flag (``clipswarm check: argument --dt-s: must be ... got nan``);
- :func:`build` makes the dataclass from the parsed flags (a cross-field problem names the flag too).

:class:`FlagParser` is an ``ArgumentParser`` whose errors are one line and exit code 2.
This module imports nothing of ours but :mod:`shows.errors`, so ``planner`` and ``gcs`` can use it.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import math
import sys
import textwrap
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, NoReturn

from .errors import SettingError

__all__ = ["Bounds", "FlagParser", "add_options", "bounded", "build", "check_number", "field_docs",
           "flag_name", "one_of", "path_arg", "validate"]


@dataclass(frozen=True)
class Bounds:
    """The range of one number: ``lo``/``hi`` (None: unbounded), open or closed; ``zero`` allows 0 as a
    special value outside the range (e.g. "0: auto"); ``unit`` is shown with the range."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    zero: str = ""

    def describe(self) -> str:
        """The range in words, e.g. ``> 0 and <= 100 m`` or ``0 (auto) or >= 1 m``."""
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        text = " and ".join(parts) or "finite"
        text += f" {self.unit}" if self.unit else ""
        return f"0 ({self.zero}) or {text}" if self.zero else text

    def contains(self, value: float) -> bool:
        """True when value is in range (NaN never is)."""
        if self.zero and value == 0:
            return True
        if self.lo is not None and not (value > self.lo if self.lo_open else value >= self.lo):
            return False
        return self.hi is None or (value < self.hi if self.hi_open else value <= self.hi)


def bounded(default: Any, *, ge: float | None = None, gt: float | None = None, le: float | None = None,
            lt: float | None = None, unit: str = "", zero: str = "") -> Any:
    """A dataclass field with a default and a range (``ge``/``gt`` lower, ``le``/``lt`` upper bound)."""
    b = Bounds(lo=gt if gt is not None else ge, hi=lt if lt is not None else le,
               lo_open=gt is not None, hi_open=lt is not None, unit=unit, zero=zero)
    if not b.contains(default):
        raise ValueError(f"default {default!r} outside its own range {b.describe()}")
    return dataclasses.field(default=default, metadata={"bounds": b})


def one_of(default: str, choices: tuple[str, ...]) -> Any:
    """A dataclass field holding one of ``choices`` (argparse offers exactly those)."""
    if default not in choices:
        raise ValueError(f"default {default!r} not among {choices}")
    return dataclasses.field(default=default, metadata={"choices": tuple(choices)})


def _number_kind(f: dataclasses.Field) -> type | None:
    kind = type(f.default) if f.default is not dataclasses.MISSING else None
    return kind if kind in (int, float) else None


def check_number(name: str, value: Any, kind: type, bounds: Bounds | None) -> None:
    """Raise SettingError(name, ...) unless value is a finite number of kind (int or float) in bounds."""
    if isinstance(value, bool) or not isinstance(value, int | float) or (kind is int and not isinstance(value, int)):
        raise SettingError(name, f"must be {'an integer' if kind is int else 'a number'}, got {value!r}")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an int too large for a float
        finite = False
    if not finite or (bounds is not None and not bounds.contains(value)):
        rng = bounds.describe() if bounds is not None else "finite"
        raise SettingError(name, f"must be {rng}, got {value!r}")


def validate(obj: Any) -> None:
    """Check every int/float field of dataclass instance ``obj``: finite and within its ``bounds``."""
    for f in dataclasses.fields(obj):
        kind = _number_kind(f)
        if kind is not None:
            check_number(f.name, getattr(obj, f.name), kind, f.metadata.get("bounds"))
        choices = f.metadata.get("choices")
        if choices is not None and getattr(obj, f.name) not in choices:
            raise SettingError(f.name, f"must be one of {', '.join(choices)}; got {getattr(obj, f.name)!r}")


@cache
def field_docs(cls: type) -> dict[str, str]:
    """Attribute docstrings of a dataclass: the string literal right under each field."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for a, b in zip(body, body[1:], strict=False):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name) and isinstance(b, ast.Expr) \
                and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
            docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def flag_name(field_name: str, prefix: str = "") -> str:
    """``--[prefix-]field-name`` of a field."""
    return "--" + (prefix + "-" if prefix else "") + field_name.replace("_", "-")


def _parse_number(kind: type, bounds: Bounds | None):
    def parse(text: str) -> int | float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be {'an integer' if kind is int else 'a number'}, got {text!r}") from None
        try:
            check_number("value", value, kind, bounds)
        except SettingError as exc:
            raise argparse.ArgumentTypeError(exc.problem) from None
        return value
    parse.__name__ = kind.__name__
    return parse


def add_options(parser: argparse.ArgumentParser, cls: type, prefix: str = "", skip: tuple[str, ...] = (),
                title: str | None = None) -> None:
    """Add ``--[prefix-]field-name`` for every scalar (int, float, str, bool) field of dataclass ``cls``,
    in one argument group (``title``, default the class name). Ranges are checked while parsing."""
    group = parser.add_argument_group(title or cls.__name__)
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or f.default is dataclasses.MISSING:
            continue
        kind = type(f.default)
        if kind not in (int, float, str, bool):
            continue
        dest = (prefix + "_" if prefix else "") + f.name
        bounds = f.metadata.get("bounds")
        extra = f" [{bounds.describe()}]".replace("%", "%%") if bounds is not None else ""
        helptext = docs.get(f.name, f.name).replace("%", "%%") + f" (default: %(default)s){extra}"
        if kind is bool:
            group.add_argument(flag_name(f.name, prefix), dest=dest, default=f.default,
                               action=argparse.BooleanOptionalAction, help=helptext)
        elif kind is str:
            group.add_argument(flag_name(f.name, prefix), dest=dest, default=f.default, help=helptext,
                               choices=f.metadata.get("choices"))
        else:
            group.add_argument(flag_name(f.name, prefix), dest=dest, type=_parse_number(kind, bounds),
                               default=f.default, help=helptext)


def build(cls: type, args: argparse.Namespace, prefix: str = "", **override: Any) -> Any:
    """Instantiate ``cls`` from parsed options (fields not on the command line keep their defaults) and
    validate it; a SettingError names the flag (``--prefix-field``) rather than the field."""
    values = {}
    for f in dataclasses.fields(cls):
        dest = (prefix + "_" if prefix else "") + f.name
        if hasattr(args, dest):
            values[f.name] = getattr(args, dest)
    values.update(override)
    try:
        obj = cls(**values)
        validate(obj)
    except SettingError as exc:
        names = [n for n in exc.name.split(",") if n.strip()]
        known = {f.name for f in dataclasses.fields(cls)}
        if names and all(n.strip() in known and n.strip() not in override for n in names):
            raise SettingError(", ".join(flag_name(n.strip(), prefix) for n in names), exc.problem) from None
        raise
    return obj


def path_arg(text: str) -> Path:
    """An argparse type for a file path: refuses the empty string (which pathlib would read as ".")."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a path, got an empty string")
    return Path(text)


class FlagParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (``prog: message``) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        """Print one line and exit 2 (argparse's own contract, without the usage block)."""
        print(f"{self.prog}: {message} (see --help)", file=sys.stderr)
        raise SystemExit(2)
