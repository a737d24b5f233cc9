"""The type checker over the library packages: no error beyond the known ones in tests/mypy-baseline.txt,
and every known one still there (fixed ones must leave the baseline, so it only shrinks)."""

from __future__ import annotations

import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = Path(__file__).with_name("mypy-baseline.txt")
#: "path:line: error: message  [code]" -> "path: message  [code]" (line numbers move with every edit)
_ERROR = re.compile(r"^(?P<path>[^:\s]+\.py):\d+: error: (?P<rest>.*)$")


def mypy_errors() -> Counter[str]:
    """Errors of ``mypy`` (configured in pyproject.toml), without line numbers, with their counts."""
    out = subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary", "--no-pretty"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    if out.returncode not in (0, 1) or "error:" not in out.stdout and out.returncode:
        raise AssertionError(f"mypy did not run (exit {out.returncode}): {out.stderr.strip() or out.stdout.strip()}")
    found: Counter[str] = Counter()
    for line in out.stdout.splitlines():
        m = _ERROR.match(line)
        if m:
            found[f"{m['path']}: {m['rest']}"] += 1
    return found


def test_no_type_errors_beyond_the_baseline() -> None:
    known = Counter(line for line in BASELINE.read_text().splitlines() if line.strip() and not line.startswith("#"))
    found = mypy_errors()
    new, fixed = found - known, known - found
    assert not new, "new type errors (fix them):\n" + "\n".join(sorted(new.elements()))
    assert not fixed, "fixed type errors: remove them from tests/mypy-baseline.txt:\n" + "\n".join(sorted(fixed.elements()))
