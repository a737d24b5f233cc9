"""The silhouette dataset: named, single-part, normalised icon outlines with a split and colours.

``build_dataset`` installs the pinned sets, renders every filled icon whose name cleans to a head
noun, keeps clean silhouettes, folds plurals, removes near-duplicates within each word (mask IoU
over :data:`DUPLICATE_IOU`, before the split, so no design leaks from train to validation), splits
the training sets into train/val per word, and marks the reserved sets as ``eval``.
"""

from __future__ import annotations

import hashlib
import pickle
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from planner.colours import COLOUR_NAMES
from planner.training import icons as icon_sets
from planner.training.errors import DataError
from planner.training.names import PREPOSITIONS, _participle, head_word, singular
from planner.training.raster import silhouette

#: Tie-breaks of the emoji colour vote (e.g. red-apple vs green-apple), hand-written; see docs/scorer.md.
COLOUR_HINTS: dict[str, str] = {"apple": "red", "leaf": "green", "pear": "green", "grape": "purple", "banana": "yellow"}
#: The paper's 50 test words (footnote of its §IV-A).
PAPER_WORDS: tuple[str, ...] = tuple(
    "apple avocado balloon banana bear bicycle bird boat book bottle butterfly car cat chair cherry cloud coin "
    "cup diamond drop fish flower hat heart house key kite leaf lemon lighthouse lightning moon mushroom orange "
    "pear plane puzzle raindrop robot rocket shoe spoon star strawberry sun tomato train tree wave "
    "watermelon".split()
)
#: Words whose silhouette may be a plain disc; any other word's disc is a badge (``allied-star``).
ROUND_WORDS = frozenset(
    "coin ball circle disc wheel clock plate button pizza cookie orange sun moon globe earth planet bubble "
    "donut doughnut egg melon tomato record cd dvd target dot".split()
)
DUPLICATE_IOU = 0.96
DUPLICATE_MASK_PX = 48
FORMAT_VERSION = 1


@dataclass(frozen=True)
class DatasetConfig:
    """How the silhouette dataset is built."""

    min_train_icons: int = 3
    #: The words users try first (the paper's test words) are kept from 2 training icons on.
    core_words: frozenset[str] = frozenset(PAPER_WORDS)
    min_train_icons_core: int = 2
    val_fraction: float = 0.12
    min_icons_for_val: int = 5
    seed: int = 0
    sets: tuple[str, ...] = icon_sets.TRAIN_SETS
    eval_sets: tuple[str, ...] = icon_sets.EVAL_SETS
    #: Keep at most this many icons per set (0: all); the smoke test uses a few.
    limit_per_set: int = 0
    #: Only names whose head word is in this set (empty: every word).
    words: frozenset[str] = field(default_factory=frozenset)
    workers: int = 2


@dataclass
class SilhouetteDataset:
    """Parallel lists, one entry per kept icon."""

    rings: list[np.ndarray]
    words: list[str]
    sets: list[str]
    names: list[str]
    colours: np.ndarray  # int, -1 = no real colour
    splits: list[str]  # "train" | "val" | "eval"
    word_colours: dict[str, int]
    stats: dict[str, int]

    def indices(self, split: str) -> np.ndarray:
        """Indices of one split."""
        return np.asarray([i for i, s in enumerate(self.splits) if s == split], dtype=np.int64)

    def vocabulary(self, split: str = "train") -> list[str]:
        """Sorted distinct words of a split."""
        return sorted({self.words[i] for i in self.indices(split)})

    def save(self, path: Path) -> None:
        """Pickle atomically (:func:`shows.io.write_atomic`)."""
        from shows.io import write_atomic

        write_atomic(path, pickle.dumps({"version": FORMAT_VERSION, "data": self.__dict__}, protocol=5))

    @classmethod
    def load(cls, path: Path) -> SilhouetteDataset:
        """Read a dataset written by :meth:`save`."""
        with path.open("rb") as fh:
            blob = pickle.load(fh)  # noqa: S301  (our own cache file)
        if blob.get("version") != FORMAT_VERSION:
            raise DataError(f"{path} has dataset version {blob.get('version')}, expected {FORMAT_VERSION}")
        return cls(**blob["data"])


def _render_job(job: tuple[icon_sets.Icon, bool]):
    icon, with_colour = job
    return silhouette(icon, with_colour)


def render_silhouettes(jobs: list[tuple[icon_sets.Icon, bool]], workers: int) -> list:
    """:func:`planner.training.raster.silhouette` of each ``(icon, with_colour)``, in order (``None``
    where it is not clean), on ``workers`` processes when there are enough icons to be worth it."""
    if workers > 1 and len(jobs) > 200:
        with ProcessPoolExecutor(workers) as pool:
            return list(pool.map(_render_job, jobs, chunksize=64))
    return [_render_job(j) for j in jobs]


def ring_mask(ring: np.ndarray, size_px: int = 32) -> np.ndarray:
    """A normalised ring filled into a (size_px, size_px) bool mask (for duplicate detection)."""
    img = Image.new("L", (size_px, size_px), 0)
    pts = np.column_stack([ring[:, 0] * size_px, (1.0 - ring[:, 1]) * size_px])
    ImageDraw.Draw(img).polygon([tuple(p) for p in pts.tolist()], fill=1)
    return np.asarray(img, dtype=bool)


def is_badge(word: str, ring: np.ndarray) -> bool:
    """A disc or tile outline named by a word that is not round (:data:`ROUND_WORDS`): a badge, the
    frame of the object and not the object (:func:`is_disc`)."""
    return word not in ROUND_WORDS and is_disc(ring)


def is_disc(ring: np.ndarray) -> bool:
    """True for a near-circular disc or a square/rounded-square tile (the outline of a badge, not of an object)."""
    from shapely.geometry import Polygon

    poly = Polygon(ring)
    if not poly.is_valid or poly.area <= 0:
        return False
    solidity = poly.area / poly.convex_hull.area
    lo, hi = ring.min(axis=0), ring.max(axis=0)
    w, h = hi - lo
    fill = poly.area / max(w * h, 1e-9)
    return solidity > 0.97 and min(w, h) > 0.85 * max(w, h) and fill > 0.74


def word_colour_votes(items: list[tuple[str, str, int]]) -> dict[str, int]:
    """The natural colour of each word from its colour icons ``(word, icon name, colour index)``.

    An icon named by the word alone (``lemon``, ``leaf-fluttering-in-wind``) votes twice, a kind of
    it (``maple-leaf``, ``green-apple``) once; the plurality wins when it holds at least 40 % of
    the votes. Ties are broken by :data:`COLOUR_HINTS`, else by the paper's colour order.
    """
    votes: dict[str, Counter[int]] = defaultdict(Counter)
    for word, name, colour in items:
        if colour < 0:
            continue
        votes[word][colour] += 2 if _plain_name(name) else 1
    out = {}
    for w, v in votes.items():
        ranked = v.most_common()
        best = ranked[0][1]
        tied = sorted(c for c, n in ranked if n == best)
        if best < 0.4 * sum(v.values()):
            continue
        hint = COLOUR_NAMES.index(COLOUR_HINTS[w]) if w in COLOUR_HINTS else -1
        out[w] = hint if hint in tied else int(tied[0])
    return out


def _plain_name(name: str) -> bool:
    """True when an icon name is one word, participles aside (``lemon``, ``leaf-fluttering-in-wind``)."""
    tokens = name.split("-")
    for i, t in enumerate(tokens):
        if t in PREPOSITIONS:
            tokens = tokens[:i]
            break
    return len([t for t in tokens if not _participle(t)]) == 1


def _stable_key(seed: int, text: str) -> int:
    return int.from_bytes(hashlib.sha256(f"{seed}:{text}".encode()).digest()[:8], "big")


def build_dataset(cache_dir: Path, cfg: DatasetConfig = DatasetConfig()) -> SilhouetteDataset:  # noqa: B008
    """Install, render, clean, deduplicate and split (see the module docstring)."""
    folder = icon_sets.install_sets(cache_dir)
    stats: Counter[str] = Counter()
    candidates: list[tuple[icon_sets.Icon, str]] = []
    for set_name in (*cfg.sets, *cfg.eval_sets):
        kept = 0
        for icon in icon_sets.load_set(folder, set_name):
            stats["filled_icons"] += 1
            word = head_word(set_name, icon.name)
            if word is None or (cfg.words and word not in cfg.words):
                continue
            candidates.append((icon, word))
            kept += 1
            if cfg.limit_per_set and kept >= cfg.limit_per_set:
                break
    stats["named_icons"] = len(candidates)
    sils = render_silhouettes([(icon, icon.set in icon_sets.COLOUR_SETS) for icon, _ in candidates], cfg.workers)
    rows = [(icon, word, sil) for (icon, word), sil in zip(candidates, sils, strict=True) if sil is not None]
    stats["clean_silhouettes"] = len(rows)

    train_sets = set(cfg.sets)
    vocab = {w for icon, w, _ in rows if icon.set in train_sets}
    rows = [(icon, singular(w, vocab), sil) for icon, w, sil in rows]
    before = len(rows)
    rows = [r for r in rows if not is_badge(r[1], r[2].ring)]
    stats["discs_removed"] = before - len(rows)
    counts = Counter(w for icon, w, _ in rows if icon.set in train_sets)

    def minimum(word: str) -> int:
        return cfg.min_train_icons_core if word in cfg.core_words else cfg.min_train_icons

    # Near-duplicates (style variants, mdi vs material-symbols): keep the first of each group, per word.
    by_word: dict[str, list[int]] = defaultdict(list)
    for i, (_icon, w, _) in enumerate(rows):
        if counts[w] >= minimum(w):
            by_word[w].append(i)
    keep: list[int] = []
    for idx in by_word.values():
        reps: list[tuple[np.ndarray, str]] = []
        for i in idx:
            icon, _, sil = rows[i]
            m = ring_mask(sil.ring, DUPLICATE_MASK_PX)
            group = "eval" if icon.set not in train_sets else "train"
            dup = any(
                g == group and (np.count_nonzero(m & r) / max(int(np.count_nonzero(m | r)), 1)) > DUPLICATE_IOU
                for r, g in reps
            )
            if dup:
                stats["near_duplicates_removed"] += 1
                continue
            reps.append((m, group))
            keep.append(i)
    keep.sort()

    # Split each word's training-set icons, deterministically.
    splits: dict[int, str] = {}
    per_word: dict[str, list[int]] = defaultdict(list)
    for i in keep:
        icon, w, _ = rows[i]
        if icon.set in train_sets:
            per_word[w].append(i)
        else:
            splits[i] = "eval"
    for idx in per_word.values():
        idx.sort(key=lambda i: _stable_key(cfg.seed, f"{rows[i][0].set}:{rows[i][0].name}"))
        n_val = int(len(idx) * cfg.val_fraction) if len(idx) >= cfg.min_icons_for_val else 0
        n_val = max(n_val, 1) if len(idx) >= cfg.min_icons_for_val else 0
        for k, i in enumerate(idx):
            splits[i] = "val" if k < n_val else "train"
    final = [i for i in keep if i in splits]
    # Words whose train split ended up under the minimum are dropped everywhere.
    train_counts = Counter(rows[i][1] for i in final if splits[i] == "train")
    final = [i for i in final if train_counts[rows[i][1]] >= max(1, minimum(rows[i][1]) - 1)]

    # Colours vote before deduplication (a red-heart emoji is a duplicate of a glyph heart, not of its colour).
    word_colours = word_colour_votes(
        [(w, icon.name, sil.colour) for icon, w, sil in rows if icon.set in train_sets]
    )

    ds = SilhouetteDataset(
        rings=[rows[i][2].ring for i in final],
        words=[rows[i][1] for i in final],
        sets=[rows[i][0].set for i in final],
        names=[rows[i][0].name for i in final],
        colours=np.asarray([rows[i][2].colour for i in final], dtype=np.int64),
        splits=[splits[i] for i in final],
        word_colours=word_colours,
        stats=dict(stats),
    )
    for split in ("train", "val", "eval"):
        ds.stats[f"{split}_icons"] = len(ds.indices(split))
        ds.stats[f"{split}_words"] = len(ds.vocabulary(split))
    return ds
