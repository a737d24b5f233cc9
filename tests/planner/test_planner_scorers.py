from __future__ import annotations

import functools
import json
import time
from pathlib import Path

import numpy as np
import pytest

from planner.errors import ScorerError, UnknownScorer, WeightsUnavailable
from planner.render import solid_colour_images
from planner.scorers import BACKENDS, Scorer, create_scorer, list_scorers
from planner.shape import colour_scores, pick_colour
from tests.conftest import TINY_MODEL_CFG


@pytest.fixture(scope="module")
def tiny(tiny_scorer_spec: str):
    return create_scorer(tiny_scorer_spec)


def test_local_dir_model_loads_through_open_clip(tiny, tiny_model_dir: Path) -> None:
    import torch

    assert tiny.image_size == TINY_MODEL_CFG["vision_cfg"]["image_size"]
    saved = torch.load(tiny_model_dir / "open_clip_pytorch_model.bin", weights_only=True)
    loaded = tiny.model.state_dict()
    assert all(torch.equal(saved[k], loaded[k]) for k in saved)


def test_checkpoint_path_with_a_registered_architecture(tiny_model_dir: Path, tmp_path: Path) -> None:
    from planner.torchcompat import import_open_clip

    open_clip = import_open_clip()
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "test-tiny-clip.json").write_text(json.dumps(TINY_MODEL_CFG))
    open_clip.add_model_config(tmp_path / "cfg")
    ckpt = tiny_model_dir / "open_clip_pytorch_model.bin"
    a = create_scorer(f"openclip:test-tiny-clip/{ckpt}")
    b = create_scorer(f"openclip:local-dir:{tiny_model_dir}")
    imgs = solid_colour_images(np.array([[255, 0, 0], [0, 0, 255]]), a.image_size)
    np.testing.assert_allclose(a.encode_images(imgs), b.encode_images(imgs), atol=1e-6)


def test_embeddings_are_unit_norm_and_batched_consistently(tiny) -> None:
    imgs = np.random.default_rng(0).integers(0, 256, size=(10, tiny.image_size, tiny.image_size, 3), dtype=np.uint8)
    full = tiny.encode_images(imgs)
    tiny.batch_size, old = 3, tiny.batch_size
    try:
        chunked = tiny.encode_images(imgs)
    finally:
        tiny.batch_size = old
    np.testing.assert_allclose(np.linalg.norm(full, axis=1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(full, chunked, atol=1e-5)
    texts = tiny.encode_texts(["a cat", "a dog", "a cat"])
    np.testing.assert_allclose(texts[0], texts[2])
    assert not np.allclose(texts[0], texts[1])
    with pytest.raises(ScorerError, match="images must be"):
        tiny.encode_images(imgs[:, :8])


@pytest.mark.parametrize(("word", "colour"), [("lemon", "yellow"), ("apple", "red"), ("leaf", "green")])
def test_colour_pick_of_the_embedded_scorer(word: str, colour: str) -> None:
    """The README's colour picks: the solid colour CLIP finds most like the bare word."""
    scorer = _embedded()
    scores = colour_scores(scorer, word)
    assert len(scores) == 10 and len(set(scores.values())) == 10
    assert pick_colour(scorer, word) == colour, scores


@functools.cache
def _embedded() -> Scorer:
    return create_scorer("embedded", device="cpu")


def test_registry_rejects_unknown_and_duplicate_specs() -> None:
    assert "openclip" in list_scorers()
    with pytest.raises(UnknownScorer, match="unknown scorer"):
        create_scorer("nonsense:thing")
    with pytest.raises(UnknownScorer, match="ARCH/PRETRAINED"):
        create_scorer("openclip:ViT-B-32")
    with pytest.raises(UnknownScorer, match="no architecture"):
        create_scorer("openclip:Not-A-Model/openai")
    assert list(list_scorers()) == [b.prefix for b in BACKENDS] == ["openclip", "embedded"]
    with pytest.raises(ScorerError, match="not an open_clip model folder"):
        create_scorer("openclip:local-dir:/nonexistent")


def test_missing_pretrained_weights_fail_at_once() -> None:
    start = time.monotonic()
    with pytest.raises(WeightsUnavailable, match="run once on a machine with internet"):
        create_scorer("openclip:ViT-B-32/openai")
    assert time.monotonic() - start < 10  # not open_clip's ~50 s of hub retries
    with pytest.raises(ScorerError, match="no pretrained tag"):
        create_scorer("openclip:ViT-B-32/no-such-tag")


@pytest.mark.parametrize("prefix", [b.prefix for b in BACKENDS])
def test_every_backend_builds_and_encodes_an_image(prefix: str, tiny_scorer_spec: str) -> None:
    """Each backend in the list builds a scorer from a spec of its own and embeds one image."""
    spec = {"openclip": tiny_scorer_spec, "embedded": "embedded"}[prefix]
    scorer = create_scorer(spec, device="cpu")
    assert scorer.id.startswith(prefix + ":") and list_scorers()[prefix].strip()
    img = solid_colour_images(np.array([[255, 0, 0]]), scorer.image_size)
    emb = scorer.encode_images(img)
    assert emb.shape == (1, scorer.embed_dim) and np.isfinite(emb).all()
    assert abs(float(np.linalg.norm(emb)) - 1.0) < 1e-4


def test_encoder_threads_give_the_same_embeddings_and_scores(tiny) -> None:
    """The encoder threads (each a single-threaded torch pass on its part of a batch) give the
    embeddings of one pass over the whole batch, bit for bit, and leave the caller's thread count as
    it was; the objective handing chunks to them scores as the one-pass objective."""
    import torch

    from planner.scorers import MIN_PART, encoder_pool
    from planner.shape import clip_objective

    rng = np.random.default_rng(3)
    masks = rng.uniform(size=(3 * MIN_PART + 5, tiny.image_size, tiny.image_size)) < 0.5
    threads_before = torch.get_num_threads()
    tiny.workers, old = 1, tiny.workers
    try:
        one_pass = tiny.encode_masks(masks, (200, 30, 40))
        tiny.workers = 3
        split = tiny.encode_masks(masks, (200, 30, 40))
        assert tiny.encoder_threads() == 3
        assert [f.result() for f in [encoder_pool(3).submit(torch.get_num_threads) for _ in range(6)]] == [1] * 6
        pts = rng.uniform(size=(150, 30, 2))
        alphas = np.linspace(0, 5, 150)
        threaded = clip_objective(tiny, "A red apple shape", (255, 0, 0))(pts, alphas)
        tiny.workers = 1
        serial = clip_objective(tiny, "A red apple shape", (255, 0, 0))(pts, alphas)
    finally:
        tiny.workers = old
    assert torch.get_num_threads() == threads_before
    assert np.array_equal(one_pass, split) and not np.array_equal(split[:MIN_PART], split[MIN_PART : 2 * MIN_PART])
    assert serial.shape == (150,) and np.array_equal(serial, threaded)


def test_the_embedded_models_encoder_threads_match_one_pass_for_every_batch_size() -> None:
    """For the shipped model, embeddings from the encoder threads equal those of one two-threaded pass
    over a full batch, whatever the batch's size (small ones go to the caller's thread)."""
    from planner.scorers import MIN_THREADED, create_scorer

    scorer = create_scorer("embedded", device="cpu")
    rng = np.random.default_rng(5)
    masks = rng.uniform(size=(200, scorer.image_size, scorer.image_size)) < rng.uniform(0.2, 0.8, size=(200, 1, 1))
    scorer.workers = 1
    want = scorer.encode_masks(masks, (0, 120, 255))
    scorer.workers = 2
    for n in (4, 5, 9, MIN_THREADED - 1, MIN_THREADED, 17, 40, 64, 129, 200):
        assert np.array_equal(scorer.encode_masks(masks[:n], (0, 120, 255)), want[:n]), n


def test_fingerprint_follows_the_weights(tiny_model_dir: Path, tmp_path: Path) -> None:
    import shutil

    from planner.scorers import scorer_fingerprint

    copy = tmp_path / "model"
    shutil.copytree(tiny_model_dir, copy)
    spec = f"openclip:local-dir:{copy}"
    before = scorer_fingerprint(spec)
    assert before.startswith(spec + "#") and before == scorer_fingerprint(spec)
    weights = copy / "open_clip_pytorch_model.bin"
    data = bytearray(weights.read_bytes())
    data[-1] ^= 0xFF
    weights.write_bytes(bytes(data))
    assert scorer_fingerprint(spec) != before
    assert scorer_fingerprint("openclip:ViT-B-32/openai") == "openclip:ViT-B-32/openai"


def test_min_gap_penalises_crowded_contours(tiny) -> None:
    from planner.shape import clip_objective

    ang = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    circle = 0.5 + 0.4 * np.column_stack([np.cos(ang), np.sin(ang)])
    outer = circle[2:-2]
    slit = np.vstack([outer, 0.5 + 0.9 * (outer[::-1] - 0.5)])[:30]
    pts = np.stack([circle, slit])
    alphas = np.array([0.0, 1e3])  # the slit ring at alpha_f
    plain = clip_objective(tiny, "A red coin shape", (255, 0, 0), min_gap=0.0)(pts, alphas)
    guarded = clip_objective(tiny, "A red coin shape", (255, 0, 0), min_gap=1.0)(pts, alphas)
    assert guarded[0] == pytest.approx(plain[0])  # a circle is legible: untouched
    assert guarded[1] < plain[1] - 0.2


def test_a_download_failure_is_told_by_its_cause_type() -> None:
    """open_clip wraps a failed download in a RuntimeError; what failed is the OSError under it."""
    from planner.scorers import _network_failure

    def wrapped(inner: BaseException) -> RuntimeError:
        try:
            try:
                raise inner
            except BaseException:
                raise RuntimeError("Failed to download weights for tag 'openai': ...")  # noqa: B904 - as open_clip does
        except RuntimeError as exc:
            return exc

    assert _network_failure(wrapped(ConnectionError("offline")))
    assert not _network_failure(wrapped(KeyError("visual.proj")))
    assert not _network_failure(RuntimeError("download offline"))  # the words alone say nothing


def test_a_tower_without_batch_norms_or_in_training_is_not_folded(tiny) -> None:
    """fold_batch_norms leaves a ViT (no BatchNorm) and a tower being trained as they are."""
    import torch

    from planner.scorers import fold_batch_norms

    assert fold_batch_norms(tiny.model.visual) is tiny.model.visual
    conv_bn = torch.nn.Sequential(torch.nn.Conv2d(3, 4, 3), torch.nn.BatchNorm2d(4)).train()
    assert fold_batch_norms(conv_bn) is conv_bn
    folded = fold_batch_norms(conv_bn.eval())
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
