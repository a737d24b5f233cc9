"""The embedded scorer's vocabulary: the words it was trained on, and the warning for the others.

The embedded model learnt shapes for a fixed list of words (its build sidecar,
``planner/embedded/<name>.json``, field ``vocabulary``). A word outside that list still gets a
formation, but its text embedding was never trained against a silhouette, so the formation is a
guess: the user is told so, with the nearest known words and the general-CLIP alternative.
General open_clip scorers have no such list (:func:`scorer_vocabulary` returns ``None``).

    clipswarm words [--scorer embedded] [--json]
"""

from __future__ import annotations

import argparse
import difflib
import json
import sys
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

from planner.errors import PlannerError, ScorerError

#: How many nearest known words a warning names.
NEAREST = 3
#: The general CLIP scorer the warning points to (the paper's).
GENERAL_SCORER = "openclip:ViT-B-32/openai"


@lru_cache(maxsize=8)
def _read_vocabulary(path: str, mtime_ns: int) -> tuple[str, ...]:
    try:
        words = json.loads(Path(path).read_text())["vocabulary"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ScorerError(f"embedded model sidecar {path} has no readable vocabulary ({exc})") from exc
    if not isinstance(words, list) or not all(isinstance(w, str) for w in words):
        raise ScorerError(f"embedded model sidecar {path}: 'vocabulary' must be a list of words")
    return tuple(sorted(set(words)))


def scorer_vocabulary(spec: str) -> tuple[str, ...] | None:
    """The sorted words the scorer named by ``spec`` was trained on, or ``None`` for a general model."""
    from planner.scorers import scorer_backend

    prefix, rest = scorer_backend(spec)  # UnknownScorer for a spec no backend reads
    if prefix != "embedded":
        return None
    from planner.embedded import DEFAULT_MODEL, EMBEDDED_DIR

    path = EMBEDDED_DIR / f"{rest or DEFAULT_MODEL}.json"
    if not path.is_file():
        raise ScorerError(f"embedded model {rest or DEFAULT_MODEL!r} has no sidecar {path}")
    return _read_vocabulary(str(path), path.stat().st_mtime_ns)


def nearest_words(word: str, vocabulary: Sequence[str], n: int = NEAREST) -> list[str]:
    """Up to ``n`` known words closest in spelling (plural, typo, compound), best first."""
    close = difflib.get_close_matches(word, vocabulary, n=n, cutoff=0.6)
    parts = [p for p in word.replace("-", " ").split() if p in vocabulary]
    more = difflib.get_close_matches(word, vocabulary, n=n + len(close), cutoff=0.3)
    return list(dict.fromkeys([*parts, *close, *more]))[:n]


def oov_warning(word: str, spec: str) -> str | None:
    """One warning line when ``word`` is outside the vocabulary of scorer ``spec``; ``None`` when it is known
    (or the scorer is a general model)."""
    vocab = scorer_vocabulary(spec)
    if vocab is None or word in vocab:
        return None
    near = nearest_words(word, vocab)
    hint = f"nearest known: {', '.join(near)}; " if near else ""
    return (f"warning: {word!r} is outside the embedded scorer's vocabulary of {len(vocab)} words "
            f"({hint}its formation is a guess); --scorer {GENERAL_SCORER} uses a general CLIP model")


def words_main(argv: Sequence[str] | None = None) -> int:
    """``clipswarm words``: list the vocabulary, one word a line (``--json``: a JSON list)."""
    p = argparse.ArgumentParser(prog="clipswarm words",
                                description="List the words the embedded scorer was trained on (one a line).")
    p.add_argument("--scorer", default="embedded", help="an embedded scorer spec (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print a JSON list instead")
    args = p.parse_args(argv)
    try:
        vocab = scorer_vocabulary(args.scorer)
    except PlannerError as exc:
        print(f"clipswarm words: {exc}", file=sys.stderr)
        return 2
    if vocab is None:
        print(f"clipswarm words: {args.scorer!r} is a general CLIP model with no fixed vocabulary", file=sys.stderr)
        return 2
    print(json.dumps(list(vocab)) if args.json else "\n".join(vocab))
    return 0
