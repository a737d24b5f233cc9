"""Command-line options generated from the config dataclasses, so each default lives once (in its
field, with its range in the field's metadata and the attribute docstring under it as the help
text) and ``--help`` shows it. The helper itself is :mod:`shows.flags`, shared with ``plan``,
``check`` and ``review``; this module keeps the names the ground station has always imported."""

from __future__ import annotations

from shows.flags import FlagParser, add_options, bounded, build, field_docs, validate

__all__ = ["FlagParser", "add_options", "bounded", "build", "field_docs", "validate"]
