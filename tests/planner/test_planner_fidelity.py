"""The default pipeline's fidelity parts: the anchor and its trust region, the vocabulary warning,
``clipswarm words``, and file stems of words."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clipswarm.cli import main
from planner.errors import InvalidInput
from planner.render import normalised_mask
from planner.scorers import create_scorer
from planner.search import SearchConfig
from planner.shape import mask_iou, normalise_word, search_shape_outcome, word_stem

SMALL = dict(population=40, iterations=4, n_best=5, drones=24)
FLAGS = ["--population", "20", "--iterations", "2", "--n-best", "4", "--no-progress"]


def _mask(points: np.ndarray, size: int) -> np.ndarray:
    """The normalised mask of the polygon through ``points`` in order (what the trust region compares)."""
    return normalised_mask(points, size).reshape(-1)


def test_the_trust_regions_iou_sees_form_not_place_and_a_spike_costs_much() -> None:
    sq = np.array([[0.2, 0.2], [0.5, 0.2], [0.8, 0.2], [0.8, 0.5], [0.8, 0.8], [0.5, 0.8], [0.2, 0.8], [0.2, 0.5]])
    a = _mask(sq, 64)
    moved = _mask(sq * 0.5 + [0.3, 0.1], 64)  # the same square, smaller and elsewhere
    spike = sq.copy()
    spike[3] = [1.0, 0.5]  # one robot pulled out: a thin spike widens the box
    iou = mask_iou(np.stack([a, moved, _mask(spike, 64), np.zeros_like(a)]), a)
    assert iou[0] == 1.0 and iou[1] > 0.97 and iou[2] < 0.85 and iou[3] == 0.0


def test_the_search_refines_the_words_own_library_outline(tiny_scorer_spec: str) -> None:
    from planner.library import word_formations

    scorer = create_scorer(tiny_scorer_spec)
    result, outcome = search_shape_outcome("heart", scorer, SearchConfig(**SMALL), seed=1)
    assert result.anchor == {"source": "library", "word": "heart"}
    anchor_pts, anchor_alpha = word_formations("heart", 24)
    anchor = _mask(anchor_pts[0], scorer.image_size)
    final = _mask(result.points, scorer.image_size)
    # a random scorer wanders anywhere when free; the trust region keeps the shape on the heart
    assert mask_iou(final[None], anchor)[0] > 0.7
    free, _ = search_shape_outcome("heart", scorer, SearchConfig(**SMALL, trust_iou=0.0), seed=1)
    assert free.anchor is None
    assert mask_iou(_mask(free.points, scorer.image_size)[None], anchor)[0] < mask_iou(final[None], anchor)[0]


def test_a_word_the_library_lacks_gets_the_outline_clip_scores_best(tiny_scorer_spec: str) -> None:
    from planner.library import load_library

    scorer = create_scorer(tiny_scorer_spec)
    result, _ = search_shape_outcome("xylophone", scorer, SearchConfig(**SMALL), seed=0)
    assert result.anchor["source"] == "clip" and result.anchor["word"] in load_library()[1]
    assert ShapeJSON.round_trip(result).anchor == result.anchor


class ShapeJSON:
    @staticmethod
    def round_trip(result):
        from planner.shape import ShapeResult

        return ShapeResult.from_json(json.loads(json.dumps(result.to_json())))


def test_the_papers_algorithm_ignores_the_trust_region(tiny_scorer_spec: str) -> None:
    scorer = create_scorer(tiny_scorer_spec)
    paper = dict(SMALL, library=0, min_gap=0.0)
    a, _ = search_shape_outcome("leaf", scorer, SearchConfig(**paper), seed=4)
    b, _ = search_shape_outcome("leaf", scorer, SearchConfig(**paper, trust_iou=0.0), seed=4)
    assert a.anchor is None and np.array_equal(a.points, b.points) and a.score == b.score


def test_trust_iou_outside_0_1_is_refused() -> None:
    with pytest.raises(InvalidInput, match="--trust-iou"):
        SearchConfig(trust_iou=1.5).validate()


def test_words_lists_the_embedded_vocabulary(capsys) -> None:
    assert main(["words"]) == 0
    lines = capsys.readouterr().out.split()
    assert len(lines) > 500 and lines == sorted(set(lines)) and "heart" in lines and "xylophone" not in lines
    assert main(["words", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == lines


def test_words_of_a_general_model_is_one_line_and_exit_2(capsys) -> None:
    assert main(["words", "--scorer", "openclip:ViT-B-32/openai"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no fixed vocabulary" in err and "\n" not in err


def test_shape_warns_once_for_a_word_outside_the_vocabulary(tmp_path: Path, capsys) -> None:
    assert main(["shape", "xylophone", "--scorer", "embedded", "--out", str(tmp_path), *FLAGS]) == 0
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(warnings) == 1
    line = warnings[0]
    assert "'xylophone'" in line and "vocabulary of 715 words" in line and "saxophone" in line
    assert "--scorer openclip:ViT-B-32/openai" in line
    assert main(["shape", "heart", "--scorer", "embedded", "--out", str(tmp_path), *FLAGS]) == 0
    assert "warning" not in capsys.readouterr().err


def test_plan_warns_for_each_unknown_word_before_any_search(tmp_path: Path, capsys) -> None:
    args = ["plan", "heart, xylophone, cats", "--scorer", "embedded", "--drones", "8", "--cache", str(tmp_path / "c"),
            "--out", str(tmp_path / "show.json"), *FLAGS]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 0  # every search now comes from the cache: the order of lines shows the warnings lead
    err = capsys.readouterr().err.splitlines()
    warn = [i for i, ln in enumerate(err) if "warning" in ln]
    cached = [i for i, ln in enumerate(err) if "cached" in ln]
    assert len(warn) == 2 and "'xylophone'" in err[warn[0]] and "'cats'" in err[warn[1]] and "nearest known: cat" in err[warn[1]]
    assert len(cached) == 3 and max(warn) < min(cached)


@pytest.mark.parametrize(("word", "stem"), [("../../x", "x"), ("ice cream", "ice_cream"), ("a/b\\c", "a_b_c"), ("..", "word")])
def test_word_stems_are_plain_file_names(word: str, stem: str) -> None:
    assert word_stem(word) == stem


def test_words_too_long_or_with_control_characters_are_refused() -> None:
    with pytest.raises(InvalidInput, match="at most 64"):
        normalise_word("x" * 300)
    with pytest.raises(InvalidInput, match="control"):
        normalise_word("cat\x00")


def test_a_traversing_word_stays_inside_the_shape_cache(tmp_path: Path) -> None:
    cache = tmp_path / "deep" / "cache"
    args = ["plan", "../../escape", "--scorer", "embedded", "--drones", "8", "--cache", str(cache),
            "--out", str(tmp_path / "show.json"), *FLAGS]
    assert main(args) == 0
    written = [p for p in tmp_path.rglob("*escape*")]
    assert written and all(cache in p.parents for p in written)


def test_ordered_library_formations_never_cross_themselves() -> None:
    from planner.alpha import ORDERED, is_simple_ring
    from planner.library import library_formations

    points, alphas = library_formations(30, ordered=True)
    ordered = alphas == ORDERED
    assert ordered.mean() > 0.85  # the rest (parts thinner than the spacing) are drawn at their alpha_f
    assert all(is_simple_ring(p) for p in points[ordered])
    assert (alphas[~ordered] > 0).all()


def test_a_thin_outline_is_repaired_into_a_simple_polygon() -> None:
    from planner.alpha import is_simple_ring
    from planner.contour import resample_closed
    from planner.library import simple_formation

    # a bar with a hair-thin spike: 12 robots evenly on it cross over the spike
    outline = np.array([[0.1, 0.4], [0.45, 0.4], [0.5, 0.95], [0.5005, 0.4], [0.9, 0.4], [0.9, 0.6], [0.1, 0.6]])
    dense = resample_closed(outline, 200, start=0)
    assert not is_simple_ring(resample_closed(dense, 12, start=0))
    fixed = simple_formation(dense, 12)
    assert fixed is not None and fixed.shape == (12, 2) and is_simple_ring(fixed)
