"""Zero-shot evaluation of a scorer on held-out silhouettes, and the paper's colour pick.

Retrieval: each held-out icon is drawn the way the planner draws (``silhouette``: its outline
polygon; ``outline30``: 30 robots evenly on the outline, as the planner's final contour), filled
with its real colour where known (else a basic colour fixed by the icon's name), centred at 90 % of
the frame; its caption is ranked against ``"A {word} shape"`` for every word of a vocabulary.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from planner.colours import COLOUR_NAMES, COLOURS
from planner.contour import resample_closed
from planner.training.dataset import PAPER_WORDS, SilhouetteDataset
from planner.training.samples import polygon_mask

#: Colour picks the paper reports (Fig. 7 and its show).
PAPER_COLOURS: dict[str, str] = {
    "cat": "magenta", "lemon": "yellow", "apple": "red", "raindrop": "cyan", "heart": "magenta", "leaf": "green",
}
PALETTE = np.asarray([COLOURS[c] for c in COLOUR_NAMES], dtype=np.uint8)


@dataclass(frozen=True)
class Retrieval:
    """Top-k accuracy of one evaluation."""

    n_images: int
    n_words: int
    top1: float
    top5: float


def held_out_images(ds: SilhouetteDataset, indices: np.ndarray, mode: str, size_px: int) -> np.ndarray:
    """Images (N, S, S, 3) uint8 of the given silhouettes (``mode``: ``silhouette`` or ``outline30``)."""
    out = np.empty((len(indices), size_px, size_px, 3), dtype=np.uint8)
    for k, i in enumerate(indices):
        ring = (ds.rings[i].astype(np.float64) - 0.5) * 0.9 + 0.5
        if mode == "outline30":
            ring = resample_closed(ring, 30)
        elif mode != "silhouette":
            raise ValueError(f"unknown mode {mode!r}")
        mask = polygon_mask(ring, size_px)
        c = int(ds.colours[i]) if ds.colours[i] >= 0 else ds.word_colours.get(ds.words[i], -1)
        if c < 0:
            c = int.from_bytes(hashlib.sha256(ds.names[i].encode()).digest()[:2], "big") % len(COLOUR_NAMES)
        img = np.full((size_px, size_px, 3), 255, dtype=np.uint8)
        img[mask] = PALETTE[c]
        out[k] = img
    return out


def retrieval(scorer, ds: SilhouetteDataset, split: str, vocabulary: list[str], mode: str) -> Retrieval:
    """Zero-shot top-1/top-5 of ``split`` icons whose word is in ``vocabulary``, ranked over ``vocabulary``."""
    vocab = list(dict.fromkeys(vocabulary))
    pos = {w: k for k, w in enumerate(vocab)}
    idx = np.asarray([i for i in ds.indices(split) if ds.words[i] in pos], dtype=np.int64)
    if len(idx) == 0:
        return Retrieval(0, len(vocab), float("nan"), float("nan"))
    text = scorer.encode_texts([f"A {w} shape" for w in vocab])
    img = scorer.encode_images(held_out_images(ds, idx, mode, scorer.image_size))
    sims = img @ text.T
    truth = np.asarray([pos[ds.words[i]] for i in idx])
    rank = (sims > sims[np.arange(len(idx)), truth][:, None]).sum(axis=1)
    return Retrieval(len(idx), len(vocab), float((rank < 1).mean()), float((rank < 5).mean()))


def colour_picks(scorer, words: list[str] | tuple[str, ...]) -> dict[str, str]:
    """The paper's colour pick: the basic colour whose solid image is most similar to the bare word."""
    from planner.render import solid_colour_images

    img = scorer.encode_images(solid_colour_images(PALETTE, scorer.image_size))
    text = scorer.encode_texts(list(words))
    best = (text @ img.T).argmax(axis=1)
    return {w: COLOUR_NAMES[int(b)] for w, b in zip(words, best, strict=True)}


def top_vocabulary(ds: SilhouetteDataset, n: int, include: tuple[str, ...] = PAPER_WORDS) -> list[str]:
    """The ``n`` training words with the most icons, always including ``include`` words that are trained."""
    from collections import Counter

    counts = Counter(ds.words[i] for i in ds.indices("train"))
    trained = [w for w in include if w in counts]
    rest = [w for w, _ in counts.most_common() if w not in trained]
    return trained + rest[: max(0, n - len(trained))]
