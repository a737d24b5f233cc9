"""The console entry (``clipswarm`` / ``python -m clipswarm``) exits with main's code and loses no output."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def clipswarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "clipswarm", *args], capture_output=True, text=True, timeout=120)


def test_the_console_entry_exits_with_mains_code(tmp_path: Path) -> None:
    words = clipswarm("words")
    assert words.returncode == 0 and "heart" in words.stdout.split() and len(words.stdout.split()) > 500
    missing = clipswarm("check", str(tmp_path / "none.json"))
    assert missing.returncode == 2 and "no such file" in missing.stderr
    unknown = clipswarm("nonsense")
    assert unknown.returncode == 2 and "unknown command 'nonsense'" in unknown.stderr
