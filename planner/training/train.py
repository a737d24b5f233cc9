"""Contrastive training of the embedded scorer with open_clip's own model and ``ClipLoss``.

Batches are class-unique (every word at most once per batch, so the contrastive loss has no false
negatives from repeated words), class-balanced (each word equally likely, each of its icons
equally likely), and mix three caption kinds:

* ``"A {colour} {word} shape"`` and other colour templates, the mask filled with that colour;
* bare captions (``"{word}"``, ``"A {word} shape"`` …), the mask filled with the object's real colour
  (from the colour emoji; a random basic colour where none is known);
* a few solid colour images captioned by the colour name (the paper's colour set 𝒞).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from planner.colours import COLOUR_NAMES, COLOURS
from planner.training.dataset import SilhouetteDataset
from planner.training.names import caption_words
from planner.training.samples import KINDS, SampleConfig, colourise, cut_outline, masks_for, near_misses

COLOUR_TEMPLATES: tuple[str, ...] = (
    "A {c} {w} shape",
    "A {c} {w} shape",
    "a {c} {w}",
    "{c} {w}",
    "a {c} {w} silhouette",
    "A {c} shape of a {w}",
)
BARE_TEMPLATES: tuple[str, ...] = ("{w}", "{w}", "A {w} shape", "a {w}", "a {w} silhouette", "the shape of a {w}")
SOLID_TEMPLATES: tuple[str, ...] = ("{c}", "the colour {c}", "a {c} image", "{c} colour")
#: Captions of random formations (the planner's F_rnd and its broken shapes): hard negatives, so the
#: search cannot win with a blob no word describes. Each is used at most once per batch.
JUNK_CAPTIONS: tuple[str, ...] = (
    "a random shape", "an abstract shape", "a blob", "a shapeless blob", "random points", "a polygon",
    "an irregular shape", "a random polygon", "a scribble", "an abstract blob", "broken pieces", "a random blob",
    "a formless shape", "a messy shape", "an unknown shape", "nothing", "a random formation", "a distorted shape",
    "a jagged blob", "a lump", "a splotch", "an odd shape",
)
#: Nouns of the mined negatives' captions, "A {colour} {noun} shape" (as many as a batch may need per colour).
JUNK_NOUNS: tuple[str, ...] = (
    "blob", "random", "abstract", "lumpy", "formless", "irregular", "messy", "shapeless", "odd", "broken",
    "jagged", "distorted", "meaningless", "unknown", "squiggly", "misshapen", "crumpled", "warped", "splotchy",
    "nondescript", "amorphous", "garbled", "muddled", "scrambled",
)
PALETTE = np.asarray([COLOURS[c] for c in COLOUR_NAMES], dtype=np.uint8)
ZOOM = KINDS.index("zoom")


@dataclass(frozen=True)
class TrainConfig:
    """Training schedule (seeded: the same config and data give the same weights on the same machine)."""

    model_name: str = "clipswarm-contour-rn64"
    steps: int = 4000
    batch_size: int = 256
    lr: float = 1.5e-3
    weight_decay: float = 0.1
    warmup_steps: int = 150
    seed: int = 0
    threads: int = 2
    p_colour_caption: float = 0.5
    p_alt_word: float = 0.25
    solids_per_batch: int = 4
    junk_per_batch: int = 8
    #: Near misses per batch: convex hulls of concave objects and broken outlines (``samples.near_misses``).
    near_miss_per_batch: int = 8
    #: Mined negatives per batch (``planner.training.mining``), each beside a positive of its word.
    mined_per_batch: int = 24


@dataclass
class MaskPool:
    """Packed masks of every training silhouette: ``bits`` (N, S*S/8) uint8, ``icon``/``kind`` (N,)."""

    bits: np.ndarray
    icon: np.ndarray
    kind: np.ndarray
    size_px: int

    def masks(self, rows: np.ndarray) -> np.ndarray:
        """Unpacked masks (len(rows), S, S) bool."""
        s = self.size_px
        return np.unpackbits(self.bits[rows], axis=1)[:, : s * s].reshape(-1, s, s).astype(bool)


def build_pool(ds: SilhouetteDataset, indices: np.ndarray, cfg: SampleConfig, seed: int,
               near_miss: bool = False) -> MaskPool:
    """Render every variant of the given silhouettes (see :mod:`planner.training.samples`),
    or, with ``near_miss``, their near misses (kind -1)."""
    rng = np.random.default_rng(seed + 1 if near_miss else seed)
    bits, icon, kind = [], [], []
    for i in indices:
        if near_miss:
            masks = near_misses(ds.rings[i], rng, cfg)
            kinds = np.full(len(masks), -1, dtype=np.int8)
        else:
            masks, kinds = masks_for(ds.rings[i], rng, cfg)
        bits.append(np.packbits(masks.reshape(len(masks), -1), axis=1))
        icon.append(np.full(len(masks), i, dtype=np.int64))
        kind.append(kinds)
    return MaskPool(np.concatenate(bits), np.concatenate(icon), np.concatenate(kind), cfg.image_px)


def _caption_batch(ds: SilhouetteDataset, pool: MaskPool, rows_of: dict[int, np.ndarray], words: list[str],
                   icons_of: dict[str, np.ndarray], cfg: TrainConfig, rng: np.random.Generator,
                   misses: MaskPool | None = None, mined=None, cuts=None,
                   cuts_per_batch: int = 0):
    """One class-unique batch: images (B, S, S, 3) uint8 and captions.

    With ``mined`` negatives (:class:`planner.training.mining.Mined`), ``cfg.mined_per_batch`` of them
    join the junk, and the word each was found for is always among the batch's words, so the loss
    pushes that shape away from exactly the caption it fooled. ``cuts`` (the same kind of bank, from
    :func:`cut_bank`) adds ``cuts_per_batch`` cut outlines the same way.
    """
    negatives = [(bank, min(n, len(bank.words))) for bank, n in ((mined, cfg.mined_per_batch), (cuts, cuts_per_batch))
                 if bank is not None and len(bank.words) and n > 0]
    picked = [(bank, rng.choice(len(bank.words), size=n, replace=False)) for bank, n in negatives]
    n_neg = sum(len(r) for _, r in picked)
    n_words = cfg.batch_size - cfg.solids_per_batch - cfg.junk_per_batch - cfg.near_miss_per_batch - n_neg
    index = {w: k for k, w in enumerate(words)}
    forced = list(dict.fromkeys(index[bank.words[r]] for bank, rows in picked for r in rows if bank.words[r] in index))
    rest = np.setdiff1d(np.arange(len(words)), forced)
    chosen = np.concatenate([forced, rng.choice(rest, size=max(0, min(n_words, len(words)) - len(forced)),
                                                replace=False)]).astype(int)
    rows, fills, captions = [], [], []
    for wi in chosen:
        w = words[wi]
        icon = int(rng.choice(icons_of[w]))
        natural = int(ds.colours[icon]) if ds.colours[icon] >= 0 else ds.word_colours.get(w, -1)
        word = w
        alts = caption_words(w)
        if len(alts) > 1 and rng.random() < cfg.p_alt_word:
            word = str(rng.choice(alts[1:]))
        options = rows_of[icon]
        use_colour = rng.random() < (cfg.p_colour_caption if natural >= 0 else 0.7)
        if use_colour or natural < 0:
            options = options[pool.kind[options] != ZOOM]
        rows.append(int(rng.choice(options)))
        if use_colour:
            c = int(rng.integers(len(COLOUR_NAMES)))
            captions.append(str(rng.choice(COLOUR_TEMPLATES)).format(c=COLOUR_NAMES[c], w=word))
        else:
            c = natural if natural >= 0 else int(rng.integers(len(COLOUR_NAMES)))
            captions.append(str(rng.choice(BARE_TEMPLATES)).format(w=word))
        fills.append(c)
    images = colourise(pool.masks(np.asarray(rows)), PALETTE[np.asarray(fills)], rng)
    solid = rng.choice(len(COLOUR_NAMES), size=cfg.solids_per_batch, replace=False)
    solid_imgs = np.broadcast_to(PALETTE[solid][:, None, None, :], (len(solid), pool.size_px, pool.size_px, 3))
    captions += [str(rng.choice(SOLID_TEMPLATES)).format(c=COLOUR_NAMES[c]) for c in solid]
    junk = junk_images(cfg.junk_per_batch, pool.size_px, rng)
    parts = [images, solid_imgs, junk]
    n_junk = cfg.junk_per_batch
    if misses is not None and cfg.near_miss_per_batch:
        rows_m = rng.integers(len(misses.icon), size=cfg.near_miss_per_batch)
        parts.append(colourise(misses.masks(rows_m), PALETTE[rng.integers(len(PALETTE), size=len(rows_m))], rng))
        n_junk += len(rows_m)
    captions += [str(c) for c in rng.choice(JUNK_CAPTIONS, size=n_junk, replace=False)]
    if picked:
        # In the searched word's colour, captioned like the prompt it fooled ("A red blob shape").
        fill = np.concatenate([bank.colours[rows] for bank, rows in picked])
        parts.append(colourise(np.concatenate([bank.masks[rows] for bank, rows in picked]), PALETTE[fill], rng))
        nouns = {c: list(rng.permutation(JUNK_NOUNS)) for c in set(fill.tolist())}
        captions += [f"A {COLOUR_NAMES[c]} {nouns[c].pop()} shape" for c in fill.tolist()]
    return np.concatenate(parts), captions


def cut_bank(ds: SilhouetteDataset, indices: np.ndarray, n: int, sample_cfg: SampleConfig,
             rng: np.random.Generator, tries: int = 4):
    """``n`` training outlines (drawn at random) with a cut into them (:func:`planner.training.samples.cut_outline`),
    as a bank of negatives for their words, each in its word's colour (a random one where none is known)."""
    from planner.training.mining import Mined

    masks, out_words, colours = [], [], []
    for i in rng.choice(indices, size=n, replace=len(indices) < n):
        for _ in range(tries):
            mask = cut_outline(ds.rings[i], rng, sample_cfg)
            if mask is not None:
                break
        if mask is None:
            continue
        w = ds.words[i]
        c = ds.word_colours.get(w, -1)
        masks.append(mask)
        out_words.append(w)
        colours.append(c if c >= 0 else int(rng.integers(len(COLOUR_NAMES))))
    s = sample_cfg.image_px
    return Mined(np.asarray(masks, dtype=bool).reshape(-1, s, s), out_words, np.asarray(colours, dtype=np.int64),
                 np.zeros(len(masks)), n, len(masks))


def junk_images(n: int, size_px: int, rng: np.random.Generator, m: int = 30) -> np.ndarray:
    """``n`` random formations as the planner draws them: convex hull (α = 0), at α_f, or past α_f (split)."""
    from planner.alpha import alpha_limit
    from planner.render import render_formations

    pts = rng.uniform(0.0, 1.0, size=(n, m, 2))
    alphas = np.empty(n)
    for k in range(n):
        a_f = alpha_limit(pts[k])
        u = rng.random()
        alphas[k] = 0.0 if u < 0.3 else a_f if u < 0.7 else a_f * rng.uniform(1.2, 3.0)
    return render_formations(pts, alphas, PALETTE[rng.integers(len(PALETTE), size=n)], size_px)


@dataclass(frozen=True)
class RoundConfig:
    """Hard-negative rounds after the base schedule: mine (``planner.training.mining``), then fine-tune."""

    rounds: int = 2
    steps: int = 300
    lr: float = 5e-4
    warmup_steps: int = 40
    #: Cut outlines made per round (:func:`cut_bank`), beside the mined negatives, and used per batch.
    cuts: int = 800
    cuts_per_batch: int = 16


def train(
    ds: SilhouetteDataset,
    config_dir: Path,
    cfg: TrainConfig = TrainConfig(),  # noqa: B008
    sample_cfg: SampleConfig = SampleConfig(),  # noqa: B008
    log: Callable[[str], None] | None = None,
    round_cfg: RoundConfig = RoundConfig(rounds=0),  # noqa: B008
    mine_cfg=None,
    init_weights: Path | None = None,
):
    """Train the embedded model from scratch on the ``train`` split, then run ``round_cfg.rounds``
    hard-negative rounds; returns ``(model, history)`` (history rows carry their ``round``, 0 = base).
    ``init_weights`` (a checkpoint of the same config) replaces the random start."""
    import torch

    from planner.torchcompat import import_open_clip

    open_clip = import_open_clip()
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    open_clip.add_model_config(config_dir)
    model, _, preprocess = open_clip.create_model_and_transforms(cfg.model_name, pretrained=None)
    if init_weights is not None:
        from safetensors.torch import load_file

        model.load_state_dict({k: v.float() if v.is_floating_point() else v
                               for k, v in load_file(str(init_weights)).items()})
    tokenizer = open_clip.get_tokenizer(cfg.model_name)
    mean, std = _normalisation(preprocess)
    mean_t = torch.tensor(mean).view(1, 3, 1, 1)
    std_t = torch.tensor(std).view(1, 3, 1, 1)

    t0 = time.time()
    train_idx = ds.indices("train")
    pool = build_pool(ds, train_idx, sample_cfg, cfg.seed)
    misses = build_pool(ds, train_idx, sample_cfg, cfg.seed, near_miss=True) if cfg.near_miss_per_batch else None
    rows_of = {int(i): np.flatnonzero(pool.icon == i) for i in train_idx}
    words = ds.vocabulary("train")
    icons_of = {w: np.asarray([i for i in train_idx if ds.words[i] == w]) for w in words}
    if log:
        log(f"pool: {len(pool.icon)} masks of {len(train_idx)} silhouettes, {len(words)} words, {time.time() - t0:.0f} s")

    decay = [p for n, p in model.named_parameters() if p.ndim >= 2 and "logit_scale" not in n]
    no_decay = [p for n, p in model.named_parameters() if p.ndim < 2 or "logit_scale" in n]
    opt = torch.optim.AdamW(
        [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}],
        lr=cfg.lr, betas=(0.9, 0.98), eps=1e-6,
    )
    loss_fn = open_clip.ClipLoss()
    history: list[dict] = []

    def fit(steps: int, peak_lr: float, warmup: int, round_no: int, mined=None, cuts=None) -> None:
        model.train()
        t_train = time.time()
        for step in range(steps):
            lr = peak_lr * min(1.0, (step + 1) / warmup) * 0.5 * (1 + math.cos(math.pi * step / steps))
            for g in opt.param_groups:
                g["lr"] = lr
            images, captions = _caption_batch(ds, pool, rows_of, words, icons_of, cfg, rng, misses, mined, cuts,
                                              round_cfg.cuts_per_batch)
            x = torch.from_numpy(images).permute(0, 3, 1, 2).float().div_(255.0)
            x = (x - mean_t) / std_t
            out = model(x, tokenizer(captions))
            img_f, txt_f, scale = (out["image_features"], out["text_features"], out["logit_scale"]) if isinstance(
                out, dict) else out[:3]
            loss = loss_fn(img_f, txt_f, scale)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            with torch.no_grad():
                model.logit_scale.clamp_(0, math.log(100))
            if step % 50 == 0 or step == steps - 1:
                rate = (step + 1) * cfg.batch_size / (time.time() - t_train)
                history.append({"round": round_no, "step": step, "loss": loss.item(), "lr": lr, "img_per_s": rate})
                if log:
                    log(f"round {round_no} step {step}/{steps} loss {loss.item():.3f} lr {lr:.2e} {rate:.0f} img/s")
        model.eval()

    fit(cfg.steps, cfg.lr, cfg.warmup_steps, 0)
    if round_cfg.rounds:
        from planner.training.mining import MineConfig, mine, scorer_for

        mine_cfg = mine_cfg or MineConfig()
        bank = None
        for r in range(1, round_cfg.rounds + 1):
            t_m = time.time()
            subset = [words[i] for i in rng.choice(len(words), size=min(mine_cfg.words_per_round, len(words)),
                                                   replace=False)]
            # a fresh scorer each round: its text embeddings belong to the model as it is now
            scorer = scorer_for(model, tokenizer, sample_cfg.image_px, mean, std)
            found = mine(scorer, ds, subset, ds.word_colours, mine_cfg, int(rng.integers(2**31)), log=log)
            bank = found if bank is None else bank.extend(found)
            history.append({"round": r, "mined": len(found.words), "kept": found.kept, "searched": found.searched,
                            "bank": len(bank.words), "mine_s": round(time.time() - t_m, 1)})
            if log:
                log(f"round {r}: {len(found.words)} negatives from {found.kept} formations of {found.searched} "
                    f"words in {time.time() - t_m:.0f} s (bank {len(bank.words)})")
            cuts = cut_bank(ds, train_idx, round_cfg.cuts, sample_cfg, rng) if round_cfg.cuts else None
            fit(round_cfg.steps, round_cfg.lr, round_cfg.warmup_steps, r, bank, cuts)
    return model, history


def _normalisation(preprocess) -> tuple[tuple[float, ...], tuple[float, ...]]:
    for step in getattr(preprocess, "transforms", []):
        if type(step).__name__ == "Normalize":
            return tuple(float(v) for v in step.mean), tuple(float(v) for v in step.std)
    raise ValueError("preprocess has no Normalize step")


def save_checkpoint(model, path: Path, meta: dict) -> None:
    """Weights as fp16 safetensors (integer buffers kept) plus a ``.json`` sidecar, both written atomically."""
    import torch
    from safetensors.torch import save

    from shows.io import write_atomic

    state = {
        k: (v.detach().to(torch.float16) if v.is_floating_point() else v.detach()).contiguous()
        for k, v in model.state_dict().items()
    }
    write_atomic(path, save(state))
    write_atomic(path.with_suffix(".json"), json.dumps(meta, indent=1, default=str).encode("utf-8"))


def config_dict(cfg: TrainConfig, sample_cfg: SampleConfig) -> dict:
    """Both configs as plain JSON-able dicts."""
    return {"train": asdict(cfg), "samples": asdict(sample_cfg)}
