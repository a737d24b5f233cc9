"""A judge of formations that owes nothing to any CLIP model: does the contour *look like* the word?

A formation's contour and every reserved silhouette (the ``eval`` split: sets never used for
training or model selection) are normalised the same way (bounding box centred, longer side
scaled to :data:`planner.render.MASK_SPAN`) and filled into masks; the score of a word is the best mask IoU over that
word's silhouettes, mirror images included. The judge ranks the candidate words by that score:
a formation is *recognised* when its own word ranks first among the candidates, and *close* when
it ranks in the top five.

IoU is a strict reader of shape: a round blob matches apple, coin and tomato silhouettes well and a
heart without its notch does not rank "heart" first. It stands in for a person looking at the
montage, so the embedded scorer can be improved against a number instead of a feeling.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from planner.render import normalised_mask

__all__ = ["MASK_PX", "SilhouetteJudge", "Verdict", "normalised_mask", "summarise"]

#: Side of the judge's masks in pixels (the longer side of a shape spans planner.render.MASK_SPAN of it).
MASK_PX = 64


@dataclass
class Verdict:
    """The judge's reading of one formation."""

    word: str
    iou: float  # best IoU with a silhouette of its own word
    rank: int  # 1 = its own word matches best among the candidates
    best_word: str  # the candidate that matches best
    best_iou: float


class SilhouetteJudge:
    """Reference silhouettes by word; :meth:`judge` ranks candidate words for a contour."""

    def __init__(self, rings_by_word: dict[str, list[np.ndarray]], size_px: int = MASK_PX):
        if not rings_by_word:
            raise ValueError("the judge needs at least one reference silhouette")
        self.size_px = size_px
        self.words = sorted(rings_by_word)
        masks, owner = [], []
        for k, w in enumerate(self.words):
            for ring in rings_by_word[w]:
                masks.append(normalised_mask(ring, size_px).reshape(-1))
                owner.append(k)
        self._masks = np.stack(masks)
        self._area = self._masks.sum(axis=1).astype(np.float64)
        self._owner = np.asarray(owner)

    @property
    def silhouettes(self) -> int:
        """How many reference silhouettes the judge holds."""
        return len(self._owner)

    @classmethod
    def from_dataset(cls, ds, split: str = "eval", words: Iterable[str] | None = None,
                     alone: bool = False) -> SilhouetteJudge:
        """The silhouettes of one split of a :class:`planner.training.dataset.SilhouetteDataset`,
        restricted to ``words`` (those without a silhouette there are left out). ``alone``: only
        drawings of the object alone (:func:`planner.training.names.depicts_alone`), where a word
        has any."""
        from planner.training.names import depicts_alone

        keep = set(words) if words is not None else None
        by_word: dict[str, list[np.ndarray]] = {}
        objects: dict[str, list[np.ndarray]] = {}
        for i in ds.indices(split):
            w = ds.words[i]
            if keep is None or w in keep:
                by_word.setdefault(w, []).append(ds.rings[i])
                if depicts_alone(ds.names[i]):
                    objects.setdefault(w, []).append(ds.rings[i])
        return cls({w: objects.get(w) or v for w, v in by_word.items()} if alone else by_word)

    def first_index(self, word: str) -> int:
        """Index of ``word``'s first silhouette among the judge's (they follow in the order given)."""
        return int(np.flatnonzero(self._owner == self.words.index(word))[0])

    def reference_ious(self, ring: np.ndarray) -> np.ndarray:
        """IoU of ``ring`` with every reference silhouette (the better of it and its mirror image),
        in the judge's order (see :meth:`first_index`)."""
        best = np.zeros(len(self._owner))
        for mirror in (False, True):
            m = normalised_mask(ring, self.size_px, mirror).reshape(-1)
            inter = self._masks @ m.astype(np.float64)
            best = np.maximum(best, inter / np.maximum(self._area + m.sum() - inter, 1.0))
        return best

    def word_scores(self, ring: np.ndarray, exclude: int | Sequence[int] | None = None) -> np.ndarray:
        """Best IoU per candidate word (aligned with :attr:`words`), mirror images included;
        ``exclude`` leaves reference silhouettes out (by index, see :meth:`first_index`)."""
        iou = self.reference_ious(ring)
        if exclude is not None:
            iou[np.asarray(exclude, dtype=np.intp)] = 0.0
        best = np.zeros(len(self.words))
        np.maximum.at(best, self._owner, iou)
        return best

    def judge(self, ring: np.ndarray, word: str) -> Verdict:
        """Rank of ``word`` among the candidates for this contour (``word`` must be a candidate)."""
        if word not in self.words:
            raise KeyError(f"the judge has no reference silhouette of {word!r}")
        scores = self.word_scores(ring)
        own = scores[self.words.index(word)]
        top = int(np.argmax(scores))
        return Verdict(word, float(own), int((scores > own).sum()) + 1, self.words[top], float(scores[top]))


def summarise(verdicts: list[Verdict]) -> dict[str, float]:
    """Top-1 and top-5 shares, mean own IoU and mean rank of a list of verdicts."""
    if not verdicts:
        return {"n": 0, "top1": 0.0, "top5": 0.0, "mean_iou": 0.0, "mean_rank": 0.0}
    ranks = np.asarray([v.rank for v in verdicts])
    return {"n": len(verdicts), "top1": float(np.mean(ranks == 1)), "top5": float(np.mean(ranks <= 5)),
            "mean_iou": float(np.mean([v.iou for v in verdicts])), "mean_rank": float(ranks.mean())}
