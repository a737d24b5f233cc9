"""The shipped embedded scorer: registry, open_clip loading path, size, and that it knows a few shapes."""

from __future__ import annotations

import numpy as np
import pytest

from planner.embedded import CONFIG_DIR, DEFAULT_MODEL, available_models, weights_path
from planner.errors import UnknownScorer
from planner.scorers import create_scorer, list_scorers
from planner.training.samples import polygon_mask


def _heart(n: int = 200) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = 16 * np.sin(t) ** 3
    y = 13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t)
    pts = np.column_stack([x, y])
    return (pts - pts.min(0)) / (pts.max(0) - pts.min(0)).max() * 0.9 + 0.05


def _star(n: int = 5) -> np.ndarray:
    t = np.pi / 2 + np.arange(2 * n) * np.pi / n
    r = np.where(np.arange(2 * n) % 2 == 0, 0.5, 0.2)
    return np.column_stack([0.5 + r * np.cos(t), 0.5 + r * np.sin(t)])


def _moon() -> np.ndarray:
    from shapely.geometry import Point

    crescent = Point(0, 0).buffer(1.0, 64).difference(Point(0.5, 0.2).buffer(0.8, 64))
    pts = np.asarray(crescent.exterior.coords)[:-1]
    return (pts - pts.min(0)) / (pts.max(0) - pts.min(0)).max() * 0.9 + 0.05


@pytest.fixture(scope="module")
def scorer():
    return create_scorer("embedded", device="cpu")


def test_registered_and_shipped() -> None:
    assert "embedded" in list_scorers()
    assert DEFAULT_MODEL in available_models()
    assert (CONFIG_DIR / f"{DEFAULT_MODEL}.json").is_file()
    assert weights_path(DEFAULT_MODEL).stat().st_size <= 25 * 1024 * 1024


def test_loads_through_open_clip(scorer) -> None:
    from planner.torchcompat import import_open_clip

    open_clip = import_open_clip()
    assert isinstance(scorer.model, open_clip.CLIP)
    assert scorer.id == f"embedded:{DEFAULT_MODEL}"
    same = create_scorer(f"embedded:{DEFAULT_MODEL}", device="cpu")
    a = scorer.encode_texts(["A red heart shape"])
    assert np.allclose(a, same.encode_texts(["A red heart shape"]), atol=1e-5)
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-4)


def test_unknown_embedded_model_is_a_clear_error() -> None:
    with pytest.raises(UnknownScorer, match="no-such-model"):
        create_scorer("embedded:no-such-model")


def test_it_tells_a_heart_from_a_star_and_a_moon(scorer) -> None:
    shapes = {"heart": _heart(), "star": _star(), "moon": _moon()}
    size = scorer.image_size
    imgs = np.full((len(shapes), size, size, 3), 255, dtype=np.uint8)
    for k, ring in enumerate(shapes.values()):
        imgs[k][polygon_mask(ring, size)] = (255, 0, 0)
    img = scorer.encode_images(imgs)
    text = scorer.encode_texts([f"A red {w} shape" for w in shapes])
    sims = img @ text.T
    assert (sims.argmax(axis=1) == np.arange(len(shapes))).all(), sims


def test_fingerprint_pins_the_shipped_weights() -> None:
    from planner.scorers import scorer_fingerprint

    fp = scorer_fingerprint("embedded")
    assert fp.startswith("embedded#") and len(fp) > len("embedded#")
    assert scorer_fingerprint(f"embedded:{DEFAULT_MODEL}").split("#")[1] == fp.split("#")[1]


def test_its_batch_norms_are_folded_and_the_embeddings_kept(scorer) -> None:
    """The scorer runs the image tower with each BatchNorm folded into its convolution; the embeddings
    are the trained tower's (open_clip's own model, unfolded) to float rounding."""
    import torch

    from planner.torchcompat import import_open_clip

    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in scorer.model.visual.modules())
    model, _, _ = import_open_clip().create_model_and_transforms(DEFAULT_MODEL, pretrained=str(weights_path(DEFAULT_MODEL)))
    model.eval()
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in model.visual.modules()) >= 10
    x = torch.from_numpy(np.random.default_rng(2).normal(size=(32, 3, scorer.image_size, scorer.image_size)).astype(np.float32))
    with torch.inference_mode():
        want = torch.nn.functional.normalize(model.encode_image(x), dim=-1)
        got = torch.nn.functional.normalize(scorer.model.encode_image(x), dim=-1)
    assert float((want * got).sum(dim=-1).min()) > 1 - 1e-5
