"""The example shows shipped in shows/examples/ read, pass their safety check, and are current."""

from __future__ import annotations

from pathlib import Path

import pytest

from shows.io import read_show
from shows.safety import check_show

EXAMPLES = sorted((Path(__file__).parents[2] / "shows" / "examples").glob("*.json"))


def test_there_are_examples() -> None:
    assert len(EXAMPLES) >= 2


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_reads_and_is_safe(path: Path) -> None:
    show = read_show(path)
    assert show.formations and show.drone_count >= 1
    report = check_show(show)
    assert report.ok, report.summary_lines()
