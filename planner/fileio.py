"""Atomic file output for the planner (the writer itself lives in :mod:`shows.io`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from shows.io import write_atomic as atomic_write_bytes

__all__ = ["atomic_write_bytes", "atomic_write_json", "json_bytes"]


def json_bytes(obj: Any) -> bytes:
    """``obj`` as indented UTF-8 JSON text with a final newline (NaN and infinities refused)."""
    return (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode("utf-8")


def atomic_write_json(path: Path, obj: Any) -> None:
    """Atomically write ``obj`` as :func:`json_bytes`."""
    atomic_write_bytes(path, json_bytes(obj))
