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


def test_standard_output_that_cannot_be_written_ends_without_a_traceback() -> None:
    cmd = [sys.executable, "-m", "clipswarm", "words"]
    # the reader leaves before the first line (``clipswarm words | head -0``): 141, as a shell reports SIGPIPE
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as p:
        p.stdout.close()
        err = p.stderr.read()
        assert p.wait(timeout=120) == 141 and err == ""
    if Path("/dev/full").exists():  # a full disk: one line and exit 1
        with open("/dev/full", "w") as full:
            r = subprocess.run(cmd, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
        assert r.returncode == 1
        assert r.stderr.strip() == "clipswarm: cannot write standard output: No space left on device"


def test_ctrl_c_ends_a_search_with_one_line_and_130(tmp_path: Path) -> None:
    import os
    import signal
    import time

    out = tmp_path / "shapes"
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    with subprocess.Popen([sys.executable, "-m", "clipswarm", "shape", "heart", "--out", str(out), "--no-progress",
                           "--iterations", "400"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          env=env) as p:
        time.sleep(6.0)  # imports done, the search under way (400 iterations take minutes)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert err.strip().splitlines()[-1] == "clipswarm: interrupted; its output files are as they were"
    assert "Traceback" not in err and not out.exists()
