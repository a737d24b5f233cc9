"""Show files: round trips, the golden file, and strict rejection of malformed files (one line, naming the field)."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shows.errors import ShowFileError, UnsupportedVersionError
from shows.io import read_show, show_from_dict, show_from_json, show_to_dict, show_to_json, write_show
from shows.model import Show

from .showfactory import golden_show

GOLDEN_V1 = Path(__file__).parent / "golden" / "show_v1.json"


def test_round_trip_is_identical(tmp_path: Path) -> None:
    show = golden_show()
    write_show(show, tmp_path / "s.json")
    back = read_show(tmp_path / "s.json")
    assert back == show
    assert show_to_json(back) == show_to_json(show)


def test_write_leaves_no_temp_files_and_replaces_atomically(tmp_path: Path) -> None:
    """The new file is renamed over the old one: a reader holding the old file (and a hard link to it)
    still sees the old bytes, which a write in place (truncate, then write) would not leave."""
    target = tmp_path / "s.json"
    target.write_text("old", encoding="utf-8")
    os.link(target, tmp_path / "old-link")
    with open(target, encoding="utf-8") as reader:
        write_show(golden_show(), target)
        assert reader.read() == "old"
    assert (tmp_path / "old-link").read_text(encoding="utf-8") == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old-link", "s.json"]
    assert read_show(target) == golden_show()


def test_golden_v1_reads_to_the_known_show() -> None:
    """The tracked file (written once by `python -m tests.shows.showfactory`, never by a test) reads back."""
    assert read_show(GOLDEN_V1) == golden_show()


def test_golden_v1_is_what_the_writer_writes() -> None:
    assert GOLDEN_V1.read_text(encoding="utf-8") == show_to_json(golden_show())


def _golden_dict() -> dict:
    return json.loads(GOLDEN_V1.read_text(encoding="utf-8"))


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.update(version=2), "version"),
    (lambda d: d.update(format="skyc"), "format"),
    (lambda d: d.pop("version"), "version"),
])
def test_unknown_format_or_version_is_rejected(mutate, field) -> None:
    d = _golden_dict()
    mutate(d)
    with pytest.raises(ShowFileError) as err:
        show_from_dict(d)
    assert err.value.field == field
    if field != "version" or "version" in d:
        assert isinstance(err.value, UnsupportedVersionError)


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["drones"][1]["trajectory"]["t_s"].__setitem__(2, 1.0), "drones[1].trajectory.t_s"),
    (lambda d: d.update(drone_count=4), "drones"),
    (lambda d: d["drones"].pop(), "drones"),
    (lambda d: d["drones"][0].pop("lights"), "drones[0].lights"),
    (lambda d: d["drones"][2]["trajectory"]["pos_m"].pop(), "drones[2].trajectory.pos_m"),
    (lambda d: d["drones"][0]["lights"]["rgb"].__setitem__(1, [0, 300, 0]), "drones[0].lights.rgb"),
    (lambda d: d["drones"][0].update(id=5), "drones[0].id"),
    (lambda d: d["formations"][0]["contour"].pop(), "formations[0].contour"),
    (lambda d: d["safety"].pop("min_distance_m"), "safety.min_distance_m"),
    (lambda d: d["units"].update(length="ft"), "units"),
    (lambda d: d["frame"].update(type="NED"), "frame.type"),
    (lambda d: d.update(duration_s=99.0), "duration_s"),
    (lambda d: d["formations"][0].update(score="high"), "formations[0].score"),
    (lambda d: d["drones"][1]["home_m"].__setitem__(2, 50.0), "drones[1].home_m"),  # a home in the air
    (lambda d: d["drones"][1]["home_m"].__setitem__(2, -30.0), "drones[1].home_m"),  # or under the ground
    (lambda d: d["drones"][2]["home_m"].__setitem__(0, 26.0), "drones[2].home_m"),  # 20 m from where it starts
])
def test_malformed_fields_are_named(mutate, field) -> None:
    d = _golden_dict()
    mutate(d)
    with pytest.raises(ShowFileError) as err:
        show_from_dict(d)
    assert err.value.field == field
    assert "\n" not in str(err.value) and str(err.value).startswith(field)


def test_nan_and_truncation_are_rejected(tmp_path: Path) -> None:
    text = GOLDEN_V1.read_text(encoding="utf-8")
    nan_text = text.replace('"score":0.3125', '"score":NaN')
    assert nan_text != text
    with pytest.raises(ShowFileError, match=r"^formations\[0\]\.score: must be finite, got nan$"):
        show_from_json(nan_text)  # the NaN literal is named by its field
    with pytest.raises(ShowFileError, match=r"^meta\.seed: must be finite, got inf$"):
        show_from_json(text.replace('"meta":{', '"meta":{"seed":Infinity,', 1))
    (tmp_path / "cut.json").write_text(text[: len(text) // 2], encoding="utf-8")
    with pytest.raises(ShowFileError, match=f"^{tmp_path / 'cut.json'}: not valid JSON"):
        read_show(tmp_path / "cut.json")  # named by its path
    with pytest.raises(ShowFileError, match="no such file"):
        read_show(tmp_path / "missing.json")


def _paths(obj, prefix=()):
    """Every (path) to a dict key or list item inside obj."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


GOLDEN_PATHS = [p for p in _paths(_golden_dict()) if p[0] != "meta"]
JUNK = st.sampled_from([None, "x", -1, 1e308, True, [], {}, [1, 2], float("nan")])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cut=st.integers(min_value=0, max_value=10_000))
def test_truncated_text_never_loads(cut: int) -> None:
    text = GOLDEN_V1.read_text(encoding="utf-8")
    cut = cut % (len(text.rstrip()) - 1)
    with pytest.raises(ShowFileError):
        show_from_json(text[:cut])


@settings(max_examples=300, deadline=None)
@given(path=st.sampled_from(GOLDEN_PATHS), junk=JUNK, delete=st.booleans())
def test_corrupted_field_is_rejected_or_still_a_valid_show(path, junk, delete) -> None:
    """A deleted or replaced field either raises ShowFileError naming a field, or (when the junk happens
    to be acceptable there) gives a Show that writes and reads back unchanged — never another exception."""
    d = copy.deepcopy(_golden_dict())
    parent = d
    for key in path[:-1]:
        parent = parent[key]
    if delete:
        parent.pop(path[-1]) if isinstance(parent, dict) else parent.pop(path[-1])
    else:
        parent[path[-1]] = junk
    try:
        show = show_from_dict(json.loads(json.dumps(d)))  # through JSON, as a file would
    except ShowFileError as err:
        assert err.field and "\n" not in str(err)
        return
    except ValueError:  # json.dumps refuses NaN only with allow_nan=False; loads accepts; never here
        raise
    assert isinstance(show, Show)
    assert show_from_dict(show_to_dict(show)) == show


@settings(max_examples=150, deadline=None)
@given(data=st.binary(min_size=1, max_size=400))
def test_random_bytes_are_rejected(data: bytes) -> None:
    with pytest.raises(ShowFileError):
        show_from_json(data.decode("latin-1"))


def test_reader_gives_readonly_arrays() -> None:
    show = read_show(GOLDEN_V1)
    with pytest.raises(ValueError):
        show.drones[0].trajectory.pos_m[0, 0] = 1.0
    assert np.isfinite(show.drones[0].trajectory.pos_m).all()
