"""The silhouette judge: mask IoU ranking of contours against reference silhouettes."""

from __future__ import annotations

import numpy as np
import pytest

from planner.contour import resample_closed
from planner.training.judge import SilhouetteJudge, normalised_mask, summarise

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
TRIANGLE = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]])
#: An "L": not mirror-symmetric, so its mirror image differs.
ELL = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.3], [0.3, 0.3], [0.3, 1.0], [0.0, 1.0]])


def test_mask_is_normalised_for_position_and_size() -> None:
    a = normalised_mask(SQUARE)
    b = normalised_mask(SQUARE * 7.0 + 3.0)
    assert (a == b).all()
    # longer side spans 90 % of the frame, centred
    cols = np.flatnonzero(a.any(axis=0))
    assert abs(len(cols) / a.shape[1] - 0.9) < 0.04 and abs((cols[0] + cols[-1]) / 2 - a.shape[1] / 2) < 1.5
    assert not normalised_mask(np.zeros((4, 2))).any()


def test_a_contour_ranks_its_own_shape_first() -> None:
    judge = SilhouetteJudge({"square": [SQUARE], "triangle": [TRIANGLE], "ell": [ELL]})
    v = judge.judge(resample_closed(TRIANGLE, 30), "triangle")
    assert v.rank == 1 and v.best_word == "triangle" and v.iou > 0.9
    v = judge.judge(resample_closed(TRIANGLE, 30), "square")
    assert v.rank > 1 and v.best_word == "triangle" and v.iou < 0.8


def test_mirror_images_count_as_the_same_shape() -> None:
    mirrored = ELL * [-1.0, 1.0]
    assert (normalised_mask(mirrored) != normalised_mask(ELL)).any()
    judge = SilhouetteJudge({"ell": [ELL], "square": [SQUARE]})
    assert judge.judge(mirrored, "ell").iou > 0.97


def test_best_silhouette_of_a_word_counts_and_unknown_words_are_refused() -> None:
    judge = SilhouetteJudge({"shape": [SQUARE, TRIANGLE], "ell": [ELL]})
    assert judge.judge(TRIANGLE, "shape").iou > 0.97
    with pytest.raises(KeyError):
        judge.judge(TRIANGLE, "heart")
    with pytest.raises(ValueError):
        SilhouetteJudge({})


def test_summary_counts_top1_and_top5() -> None:
    judge = SilhouetteJudge({"square": [SQUARE], "triangle": [TRIANGLE], "ell": [ELL]})
    vs = [judge.judge(SQUARE, "square"), judge.judge(SQUARE, "triangle")]
    s = summarise(vs)
    assert s["n"] == 2 and s["top1"] == 0.5 and s["top5"] == 1.0
    assert summarise([])["n"] == 0
