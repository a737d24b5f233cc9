"""Word sets of the fidelity benchmarks, fixed before any tuning for issue 11.

``HELDOUT_WORDS``: 30 words of the embedded scorer's vocabulary outside the paper's 50, each with
at least 2 reserved (evaluation) and 3 training silhouettes, drawn once with
``numpy.random.default_rng(20261216).choice`` from the 389 such words (sorted). They were written
here before the search or the scorer was changed for the issue, so nothing was tuned on them.
``DISTRACTORS``: the next 12 words of the same draw; they only widen the judge's candidate pool.

The judge (``bench/recognisability.py``) ranks a formation's word among :data:`CANDIDATES`: the
paper's words that have reserved silhouettes (49), the 30 held-out words and the 12 distractors.
"""

from __future__ import annotations

HELDOUT_WORDS: tuple[str, ...] = (
    "ghost", "axe", "bookmark", "technologist", "cap", "wheelchair", "ball", "umbrella", "bomb", "wolf",
    "bus", "cloth", "guitar", "dragon", "donkey", "magnet", "phone", "hotel", "worm", "chime",
    "eggplant", "dagger", "nest", "dove", "judge", "nut", "briefcase", "toilet", "food", "wastebasket",
)
DISTRACTORS: tuple[str, ...] = (
    "locomotive", "bag", "skull", "taco", "thread", "mosque", "shirt", "store", "rose", "person",
    "spaghetti", "ladder",
)


def candidates(paper_words: tuple[str, ...] | list[str]) -> list[str]:
    """The judge's candidate pool: the paper's words, the held-out words and the distractors."""
    return list(dict.fromkeys([*paper_words, *HELDOUT_WORDS, *DISTRACTORS]))
