"""Command-line options generated from the config dataclasses, so each default lives once (in its
field, with the attribute docstring under it as the help text) and ``--help`` shows it."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import textwrap
from functools import cache
from typing import Any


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


def add_options(parser: argparse.ArgumentParser, cls: type, prefix: str = "",
                skip: tuple[str, ...] = ()) -> None:
    """Add ``--[prefix-]field-name`` for every scalar field of dataclass ``cls``."""
    group = parser.add_argument_group(cls.__name__)
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or f.default is dataclasses.MISSING:
            continue
        kind = type(f.default)
        if kind not in (int, float, str, bool):
            continue
        flag = "--" + (prefix + "-" if prefix else "") + f.name.replace("_", "-")
        dest = (prefix + "_" if prefix else "") + f.name
        helptext = docs.get(f.name, "").replace("%", "%%") + " (default: %(default)s)"
        if kind is bool:
            group.add_argument(flag, dest=dest, default=f.default, action=argparse.BooleanOptionalAction,
                               help=helptext)
        else:
            group.add_argument(flag, dest=dest, type=kind, default=f.default, help=helptext)


def build(cls: type, args: argparse.Namespace, prefix: str = "", **override: Any) -> Any:
    """Instantiate ``cls`` from parsed options (fields not on the command line keep their defaults)."""
    values = {}
    for f in dataclasses.fields(cls):
        dest = (prefix + "_" if prefix else "") + f.name
        if hasattr(args, dest):
            values[f.name] = getattr(args, dest)
    values.update(override)
    return cls(**values)
