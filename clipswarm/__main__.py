from __future__ import annotations

from clipswarm.cli import run

run()
