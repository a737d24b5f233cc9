"""The embedded scorer's training pipeline on a handful of hand-written icons (no download)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from planner.colours import COLOUR_NAMES
from planner.training import icons as icon_sets
from planner.training.dataset import DatasetConfig, build_dataset, word_colour_votes
from planner.training.names import caption_words, head_word, singular
from planner.training.raster import silhouette
from planner.training.samples import KINDS, SampleConfig, masks_for, polygon_mask

HEART = "M12 21 L3 12 C0 8 3 3 7.5 3 C10 3 12 5 12 7 C12 5 14 3 16.5 3 C21 3 24 8 21 12 Z"
HOUSE = "M12 2 L22 11 L19 11 L19 22 L5 22 L5 11 L2 11 Z"
STAR = "M12 1 L15 9 L23 9 L16.5 14 L19 22 L12 17 L5 22 L7.5 14 L1 9 L9 9 Z"
DROP = "M12 1 C12 1 4 11 4 16 C4 20 7.5 23 12 23 C16.5 23 20 20 20 16 C20 11 12 1 12 1 Z"
DISC = "M12 2 A10 10 0 1 0 12.01 2 Z"
CHIMNEY_HOUSE = "M12 2 L16 5.6 L16 3 L18.5 3 L18.5 7.9 L22 11 L19 11 L19 22 L5 22 L5 11 L2 11 Z"
FOUR_STAR = "M12 1 L15 9 L23 12 L15 15 L12 23 L9 15 L1 12 L9 9 Z"


def _path(d: str, fill: str = "currentColor") -> str:
    return f'<path fill="{fill}" d="{d}"/>'


def _write_set(root: Path, name: str, icons: dict[str, str], size: int = 24) -> None:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "icons.json").write_text(
        json.dumps({"prefix": name, "icons": {k: {"body": v} for k, v in icons.items()}, "width": size, "height": size}),
        encoding="utf-8",
    )


@pytest.fixture(scope="module")
def fake_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache holding a few tiny Iconify sets where ``npm ci`` would put them (so nothing is downloaded)."""
    cache = tmp_path_factory.mktemp("icons-cache")
    npm = cache / "npm"
    root = npm / "node_modules" / "@iconify-json"
    root.mkdir(parents=True)
    shutil.copyfile(icon_sets.PACKAGE_DIR / "package-lock.json", npm / "package-lock.json")
    shifted = {k: f'<g transform="translate(0.7 0.4) scale(0.95)">{_path(v)}</g>' for k, v in
               {"heart": HEART, "house": HOUSE, "star": STAR, "drop": DROP}.items()}
    _write_set(root, "mdi", {"heart": _path(HEART), "home": _path(HOUSE), "star": _path(STAR),
                             "water": _path(DROP), "arrow-drop-down": _path(DROP), "apple": _path(DISC),
                             "star-circle": _path(DISC)})
    _write_set(root, "fa6-solid", {"heart": shifted["heart"], "house": shifted["house"], "star": shifted["star"],
                                   "droplet": shifted["drop"]})
    _write_set(root, "ph", {"heart-fill": f'<g transform="rotate(8 12 12)">{_path(HEART)}</g>',
                            "house-fill": f'<g transform="rotate(-8 12 12)">{_path(HOUSE)}</g>',
                            "star-fill": f'<g transform="rotate(20 12 12)">{_path(STAR)}</g>',
                            "heart": _path(HOUSE)})  # ph's regular weight is not a filled variant: skipped
    _write_set(root, "twemoji", {"red-heart": _path(HEART, "#dd2e44"), "droplet": _path(DROP, "#5dadec"),
                                 "house": _path(HOUSE, "#c1694f"), "glowing-star": _path(STAR, "#ffac33")}, 36)
    # a library-only emoji set: a copy of the heart, another house, a plural star, a word nobody trains
    _write_set(root, "fxemoji", {"heart": shifted["heart"], "house": _path(CHIMNEY_HOUSE, "#c1694f"),
                                 "stars": _path(FOUR_STAR, "#ffac33"), "kite": _path(FOUR_STAR)})
    return cache


def test_head_words_drop_homonyms_and_map_synonyms() -> None:
    assert head_word("twemoji", "red-apple") == "apple"
    assert head_word("mdi", "food-apple") == "apple"
    assert head_word("mdi", "apple") is None  # the Apple logo
    assert head_word("ph", "apple-logo-fill") is None
    assert head_word("material-symbols", "arrow-drop-down") is None
    assert head_word("material-symbols", "account-tree") is None
    assert head_word("mdi", "car-brake-abs") is None
    assert head_word("ph", "paper-plane-fill") is None
    assert head_word("mdi", "sine-wave") is None
    assert head_word("mdi", "star-circle") is None  # a badge: the outline is the disc
    assert head_word("mdi", "heart-minus") is None  # a notch cut where the minus sign sits
    assert head_word("game-icons", "broken-heart") is None
    assert head_word("tabler", "egg-cracked-filled") is None
    assert head_word("mdi", "heart-outline") == "heart"
    assert head_word("twemoji", "droplet") == "raindrop"
    assert head_word("ph", "airplane-fill") == "plane"
    assert head_word("mdi", "home-variant") == "house"
    assert head_word("twemoji", "cat-face") == "cat"
    assert head_word("twemoji", "leaf-fluttering-in-wind") == "leaf"
    assert head_word("twemoji", "grinning-face") is None
    assert singular("cherries", {"cherry"}) == "cherry"
    assert singular("glasses", {"book"}) == "glasses"
    assert "drop" in caption_words("raindrop")


def test_colour_vote_prefers_plain_names_and_breaks_ties() -> None:
    red, green, yellow = (COLOUR_NAMES.index(c) for c in ("red", "green", "yellow"))
    votes = word_colour_votes([("leaf", "leaf-fluttering-in-wind", green), ("leaf", "maple-leaf", red),
                               ("lemon", "lemon", yellow), ("lemon", "lemon", yellow), ("cat", "cat", -1)])
    assert votes == {"leaf": green, "lemon": yellow}
    tie = word_colour_votes([("apple", "red-apple", red), ("apple", "green-apple", green)])
    assert tie == {"apple": red}  # COLOUR_HINTS breaks the red/green emoji tie


def test_silhouette_is_normalised_and_coloured() -> None:
    icon = icon_sets.Icon("twemoji", "red-heart", _path(HEART, "#dd2e44"), 0, 0, 24, 24)
    sil = silhouette(icon, with_colour=True)
    assert sil is not None
    lo, hi = sil.ring.min(axis=0), sil.ring.max(axis=0)
    assert max(hi - lo) == pytest.approx(1.0, abs=0.02)
    assert np.allclose((lo + hi) / 2, 0.5, atol=0.02)
    assert COLOUR_NAMES[sil.colour] == "red"
    apart = icon_sets.Icon("mdi", "two-dots", '<circle cx="5" cy="12" r="4"/><circle cx="19" cy="12" r="4"/>',
                           0, 0, 24, 24)
    assert silhouette(apart, with_colour=False) is None  # two equal parts: not one silhouette


def test_masks_follow_the_outline(fake_cache: Path) -> None:
    sil = silhouette(icon_sets.Icon("mdi", "star", _path(STAR), 0, 0, 24, 24), with_colour=False)
    rng = np.random.default_rng(0)
    cfg = SampleConfig()
    masks, kinds = masks_for(sil.ring, rng, cfg)
    assert masks.shape == (sum(cfg.per_kind), cfg.image_px, cfg.image_px)
    assert sorted(set(kinds.tolist())) == list(range(len(KINDS)))
    full = polygon_mask((sil.ring - 0.5) * 0.9 + 0.5, cfg.image_px).mean()
    for mask, kind in zip(masks, kinds, strict=True):
        assert mask.any(), KINDS[kind]
        if KINDS[kind] in ("silhouette", "outline"):
            assert 0.3 * full < mask.mean() < 1.3 * full  # about the star's own area, not its hull


TINY_TRAIN = dict(batch_size=16, solids_per_batch=2, junk_per_batch=2, near_miss_per_batch=2, warmup_steps=2, lr=3e-3)


def test_dataset_and_a_few_training_steps(fake_cache: Path, tmp_path: Path) -> None:
    import torch

    from planner.embedded import CONFIG_DIR, DEFAULT_MODEL
    from planner.torchcompat import import_open_clip
    from planner.training.train import TrainConfig, save_checkpoint, train

    cfg = DatasetConfig(sets=("mdi", "fa6-solid", "ph", "twemoji"), eval_sets=(), min_train_icons=2,
                        min_icons_for_val=4, workers=1)
    ds = build_dataset(fake_cache, cfg)
    assert set(ds.words) == {"heart", "house", "star", "raindrop"}
    assert "apple" not in ds.words and len(ds.indices("val")) >= 1
    assert ds.word_colours["raindrop"] in (COLOUR_NAMES.index("blue"), COLOUR_NAMES.index("cyan"))
    assert ds.stats["near_duplicates_removed"] >= 1  # twemoji's heart is mdi's heart

    tcfg = TrainConfig(steps=12, **TINY_TRAIN)
    model, history = train(ds, CONFIG_DIR, tcfg, SampleConfig(per_kind=(1, 1, 1, 1, 1)))
    assert history[0]["step"] == 0 and history[-1]["step"] == tcfg.steps - 1
    assert all(np.isfinite(h["loss"]) for h in history)
    out = tmp_path / "m.safetensors"
    save_checkpoint(model, out, {"test": True})
    assert json.loads(out.with_suffix(".json").read_text())["test"] is True
    open_clip = import_open_clip()
    loaded, _, _ = open_clip.create_model_and_transforms(DEFAULT_MODEL, pretrained=str(out))
    loaded.eval()
    x = torch.rand(2, 3, 64, 64)
    with torch.inference_mode():
        a, b = model.encode_image(x), loaded.encode_image(x)
    assert torch.allclose(a, b, atol=0.05 * float(a.abs().max()))  # fp16 storage, same weights


def test_hard_negative_rounds_mine_the_search_and_train_beside_the_fooled_word(fake_cache: Path) -> None:
    from planner.embedded import CONFIG_DIR
    from planner.training.mining import MineConfig, Mined
    from planner.training.train import RoundConfig, TrainConfig, _caption_batch, build_pool, train

    ds = build_dataset(fake_cache, DatasetConfig(sets=("mdi", "fa6-solid", "ph", "twemoji"), eval_sets=(),
                                                 min_train_icons=2, min_icons_for_val=4, workers=1))
    tcfg = TrainConfig(steps=4, mined_per_batch=4, **TINY_TRAIN)
    scfg = SampleConfig(per_kind=(1, 1, 1, 1, 1))
    # max_iou 1.01: every kept formation counts as a negative, so the round surely has some
    mcfg = MineConfig(words_per_round=2, population=16, iterations=2, keep_per_word=3, max_iou=1.01)
    model, history = train(ds, CONFIG_DIR, tcfg, scfg, None, RoundConfig(rounds=1, steps=3, warmup_steps=1), mcfg)
    rounds = [h for h in history if "mined" in h]
    assert len(rounds) == 1 and rounds[0]["searched"] == 2 and 0 < rounds[0]["mined"] <= 2 * 3
    assert [h["step"] for h in history if h["round"] == 1 and "step" in h] == [0, 2]

    # a batch with mined negatives holds each one's word and captions it like the prompt it fooled
    words = ds.vocabulary("train")
    idx = ds.indices("train")
    pool = build_pool(ds, idx, scfg, 0)
    rows_of = {int(i): np.flatnonzero(pool.icon == i) for i in idx}
    icons_of = {w: np.asarray([i for i in idx if ds.words[i] == w]) for w in words}
    mined = Mined(np.ones((3, 64, 64), bool), ["heart", "star", "heart"], np.array([0, 3, 0]), np.zeros(3), 2, 3)
    cfg = TrainConfig(batch_size=12, solids_per_batch=2, junk_per_batch=2, near_miss_per_batch=0, mined_per_batch=3)
    images, captions = _caption_batch(ds, pool, rows_of, words, icons_of, cfg, np.random.default_rng(0), None, mined)
    assert len(images) == len(captions) == 4 + 2 + 2 + 3 and len(set(captions)) == len(captions)
    assert sum(c.startswith(f"A {COLOUR_NAMES[0]} ") and c.endswith(" shape") for c in captions[-3:]) == 2
    word_captions = " ".join(captions[:4])
    assert "heart" in word_captions and "star" in word_captions


def test_cut_outlines_remove_a_visible_part_and_join_the_batch_beside_their_word(fake_cache: Path) -> None:
    from planner.alpha import alpha_limit
    from planner.contour import resample_closed
    from planner.render import render_contours
    from planner.training.samples import cut_outline
    from planner.training.train import TrainConfig, _caption_batch, build_pool, cut_bank

    # a disc: every kept cut takes a visible part away, at most 60 %
    t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    disc = 0.5 + 0.5 * np.c_[np.cos(t), np.sin(t)]  # span 1, as `place` scales it: drawn where the cut one is
    cfg = SampleConfig(rotate_deg=0.0, scale_range=(1.0, 1.0))
    pts = resample_closed(disc, 30, start=0)
    clean = render_contours(pts[None], np.array([alpha_limit(pts)]), (0, 0, 0), 64)[0][0, ..., 0] < 128
    rng = np.random.default_rng(3)
    cuts = [m for m in (cut_outline(disc, rng, cfg) for _ in range(20)) if m is not None]
    assert len(cuts) >= 10
    for m in cuts:
        assert m.shape == (64, 64) and m.dtype == bool
        assert 0.4 * clean.sum() <= m.sum() <= 0.98 * clean.sum()
        assert (clean & ~m).sum() >= 0.04 * clean.sum()  # 5 % gone, less the redrawn 30-gon's own pixels

    ds = build_dataset(fake_cache, DatasetConfig(sets=("mdi", "fa6-solid", "ph", "twemoji"), eval_sets=(),
                                                 min_train_icons=2, min_icons_for_val=4, workers=1))
    idx = ds.indices("train")
    bank = cut_bank(ds, idx, 12, SampleConfig(), np.random.default_rng(0))
    assert 0 < len(bank.words) <= 12 and bank.masks.shape[1:] == (64, 64)
    assert set(bank.words) <= set(ds.vocabulary("train"))
    assert ((bank.colours >= 0) & (bank.colours < len(COLOUR_NAMES))).all()

    words = ds.vocabulary("train")
    pool = build_pool(ds, idx, SampleConfig(per_kind=(1, 1, 1, 1, 1)), 0)
    rows_of = {int(i): np.flatnonzero(pool.icon == i) for i in idx}
    icons_of = {w: np.asarray([i for i in idx if ds.words[i] == w]) for w in words}
    bcfg = TrainConfig(batch_size=12, solids_per_batch=2, junk_per_batch=2, near_miss_per_batch=0)
    images, captions = _caption_batch(ds, pool, rows_of, words, icons_of, bcfg, np.random.default_rng(1), None,
                                      None, bank, cuts_per_batch=3)
    assert len(images) == len(captions) == len(words) + 2 + 2 + 3 and len(set(captions)) == len(captions)
    cut_caps = captions[-3:]
    assert all(c.startswith("A ") and c.endswith(" shape") for c in cut_caps)
    assert not any(w in c for c in cut_caps for w in words)  # captioned as junk, never as the word


def test_library_keeps_typical_distinct_outlines() -> None:
    from planner.training.library import typical

    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    near = square + [[0.02, 0.0], [0.0, 0.0], [0.0, 0.03], [0.0, 0.0]]
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]])
    picked = typical([tri, square, near, square * 1.1], per_word=2)
    assert picked[0] in (1, 2, 3) and 0 in picked  # a square-like one first, then the distinct triangle
    assert typical([square], per_word=2) == [0]


def test_library_reads_the_library_sets_and_puts_emoji_designs_first(fake_cache: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.library import normalise_outline
    from planner.training import library
    from planner.training.library import build_library, library_set_silhouettes, references

    ds = build_dataset(fake_cache, DatasetConfig(sets=("mdi", "fa6-solid", "ph", "twemoji"), eval_sets=(),
                                                 min_train_icons=2, min_icons_for_val=99, workers=1))
    vocab = set(ds.vocabulary("train"))
    extra = library_set_silhouettes(fake_cache, vocab, sets=("fxemoji",), workers=1)
    assert sorted(w for _, w, _, _ in extra) == ["heart", "house", "star"]  # plural folded, "kite" untrained
    refs = references(ds, extra)
    assert [s for s, _ in refs["heart"]].count("fxemoji") == 0  # a near-duplicate of mdi's heart
    assert [s for s, _ in refs["house"]].count("fxemoji") == 1 and [s for s, _ in refs["star"]].count("fxemoji") == 1
    assert set(refs) == vocab and all(s != "fxemoji" for w in vocab for s, _ in refs[w][:-1] if w != "heart")
    outlines, words = build_library(refs, per_word=2)
    assert sorted(set(words)) == sorted(vocab)
    # the four-pointed star is the least typical of the stars, but the only emoji design among them
    first = outlines[words.index("star")]
    assert [s for s, ring in refs["star"] if np.allclose(normalise_outline(ring), first)] == ["fxemoji"]
    # an emoji its word ranks below EMOJI_RANK for is not put first
    monkeypatch.setattr(library, "EMOJI_RANK", 0)
    outlines, words = build_library(refs, per_word=2)
    first = outlines[words.index("star")]
    assert "fxemoji" not in [s for s, ring in refs["star"] if np.allclose(normalise_outline(ring), first)]


def test_library_ranks_a_drawing_by_other_designers_not_by_its_twin(monkeypatch: pytest.MonkeyPatch) -> None:
    """emojione's colour ball and its monochrome twin are one drawing: the twin may not vouch for it."""
    from planner.contour import resample_closed
    from planner.training import library
    from planner.training.library import build_library

    t = np.linspace(0.0, 2.0 * np.pi, 128, endpoint=False)

    def oval(ry: float) -> np.ndarray:
        return np.stack([np.cos(t), ry * np.sin(t)], axis=1)

    def box(w: float) -> np.ndarray:
        return resample_closed(np.array([[-w, -1.0], [w, -1.0], [w, 1.0], [-w, 1.0]]), 128, start=0)

    refs = {
        # a square ball with its near-identical twin, and two other designers' round balls
        "ball": [("emojione", box(1.0)), ("emojione-monotone", box(0.98)), ("twemoji", oval(1.0)), ("mdi", oval(0.9))],
        "crate": [("mdi", box(1.0)), ("ph", box(0.9))],
        "egg": [("mdi", oval(0.7)), ("ph", oval(0.65))],
    }

    def first_ball() -> str:
        outlines, words = build_library(refs, per_word=2)
        first = outlines[words.index("ball")]
        return next(s for s, ring in refs["ball"] if np.allclose(library.normalise_outline(ring), first))

    assert first_ball() == "twemoji"  # the round ball the other designer agrees with
    # were the twin another designer, it would vouch for the square ball, which would come first
    monkeypatch.setattr(icon_sets, "DESIGN_FAMILIES", {})
    assert first_ball() == "emojione"


def test_depicts_alone_tells_the_object_from_scenes_homonyms_and_crowds() -> None:
    from planner.training.names import depicts_alone

    for name in ("balloon", "red-heart", "sun-with-face", "cat-face-with-tears-of-joy", "drop-of-blood",
                 "snowman-without-snow", "two-hump-camel", "four-leaf-clover", "hammer"):
        assert depicts_alone(name), name
    for name in ("speech-balloon", "thought-balloon", "house-with-garden", "sun-behind-cloud", "heart-on-fire",
                 "fork-and-knife", "leaf-fluttering-in-wind", "two-hearts", "wilted-flower", "derelict-house"):
        assert not depicts_alone(name), name


def test_library_references_are_the_object_alone_unless_a_word_has_nothing_else() -> None:
    """A speech balloon is captioned "balloon" by the dataset's names; the library's balloon is a balloon."""
    from planner.training.dataset import SilhouetteDataset
    from planner.training.library import references

    t = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
    disc = np.stack([np.cos(t), np.sin(t)], axis=1)
    bubble = np.concatenate([disc[:40], [[-0.2, -1.6]], disc[44:]])
    pear = np.stack([np.cos(t), 1.4 * np.sin(t) * (1.0 + 0.3 * np.cos(t))], axis=1)
    drawings = [("noto", "balloon", bubble, "speech-balloon"), ("mdi", "balloon", disc, "balloon"),
                ("twemoji", "nest", pear, "nest-with-eggs"), ("ph", "nest", pear * 0.9, "nest-with-eggs")]
    ds = SilhouetteDataset(rings=[d[2] for d in drawings], words=[d[1] for d in drawings], sets=[d[0] for d in drawings],
                           names=[d[3] for d in drawings], colours=np.full(4, -1), splits=["train"] * 4,
                           word_colours={}, stats={})
    extra = [("fxemoji", "balloon", bubble * 1.1 + 0.3, "thought-balloon"), ("fxemoji", "balloon", pear, "balloon")]
    refs = references(ds, extra)
    assert [s for s, _ in refs["balloon"]] == ["mdi", "fxemoji"]  # neither speech nor thought balloon
    assert np.allclose(refs["balloon"][1][1], pear)
    assert [s for s, _ in refs["nest"]] == ["twemoji", "ph"]  # only scenes: kept rather than no outline at all


def test_build_rejects_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    from planner.training.build import main

    assert main(["--steps", "0", "--quiet"]) == 2
    assert "--steps" in capsys.readouterr().err
    assert main(["--name", "no-such-model", "--quiet"]) == 2
