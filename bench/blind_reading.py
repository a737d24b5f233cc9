"""Blind reading: do people name a formation as its word, without being told the word?

    .venv/bin/python bench/blind_reading.py montage r.json [more.json ...] --out set.png [--seed S | --like other.key.json]
    .venv/bin/python bench/blind_reading.py prompt set.png [--open]
    .venv/bin/python bench/blind_reading.py score set.key.json answers.json [more answers ...]
    .venv/bin/python bench/blind_reading.py library --out-dir DIR [--words 100] [--seed 20261217]

``montage`` draws the final formations of ``bench/paper_assess.py --json`` runs as one unlabelled
montage, shuffled by a seed and numbered (each in its word's colour, with its drones, as
``paper_assess.py --montage`` draws them), and writes the answer key beside it (``set.key.json``:
number -> word). Show the picture, and nothing else, to a reader who has not seen the words.

``prompt`` prints the instructions a reader gets: by default a *closed* reading (the 92 candidate
words of ``bench/recognisability.py``, in alphabetical order, to choose from), with ``--open`` an
*open* one (no list: the reader names each shape in their own words, the stricter test: the
closed list tells the reader which objects to expect). Either way the reader gives 3 guesses per
shape, most likely first, as JSON ``{"1": ["cloud", "hat", "ghost"], ...}``.

``library`` draws the shape library's first and second outlines (as the 30 drones the search
starts from, ordered where the polygon is simple) of words no test uses (neither a paper, held-out
nor distractor word, with an emoji drawing among their training silhouettes: objects, not UI
glyphs), sampled with a seed, as four montages of 50 (``first0``, ``first1``, ``second0``,
``second1``: each word appears once in a first and once in a second montage, never twice in front
of one reader) with their keys and instructions (a closed list of the sampled words): does a
reader name a word's first outline more often than its second, as the library's order says?

``score`` counts, per reader, the shapes whose first guess is their word (named at once) and those
with their word among the 3 guesses. A closed answer (``--closed``) must be the word itself (drop and
raindrop are one class, as in the training captions). An open answer names the word when the answer, or one of its
words, is the word or one of its :data:`SYNONYMS` (a plural folded: "cherries" is "cherry", "maple
leaf" is "leaf", "airplane" is "plane"). The synonyms were written before any open answer was read
(session 11) and stay as they are, so that a reading cannot be scored to taste.

This is the judge the issue's "by eye" asks for, made blind: the labelled montage tells the eye
what to look for. Session 11's readers were helper sessions of the assistant that develops this
project (a vision-language model), each seeing only the picture: blind to the words, though not
independent of each other's training; their answers are in ``bench/readings/``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from paper_assess import montage_png  # noqa: E402
from wordsets import candidates  # noqa: E402

from planner.training.dataset import PAPER_WORDS  # noqa: E402
from shows.io import write_atomic  # noqa: E402

#: Other names an open reader may give a word (any of the answer's words may match).
SYNONYMS: dict[str, tuple[str, ...]] = {
    "bear": ("teddy",), "bicycle": ("bike", "cycle"),
    "bird": ("chick", "dove", "pigeon", "sparrow", "robin", "duck", "chicken", "hen", "rooster", "swallow", "parrot",
             "eagle", "owl", "songbird", "duckling"),
    "boat": ("ship", "sailboat", "yacht", "canoe", "ferry"), "car": ("automobile", "taxi", "sedan"),
    "cat": ("kitten", "kitty"), "cherry": ("cherries",), "cup": ("mug", "teacup"), "diamond": ("gem", "gemstone", "jewel"),
    "drop": ("droplet", "raindrop", "teardrop"), "raindrop": ("droplet", "drop", "teardrop"),
    "hat": ("cap", "bowler", "fedora"), "house": ("home", "hut", "cottage"), "lightning": ("bolt", "thunderbolt"),
    "moon": ("crescent",), "plane": ("airplane", "aeroplane", "jet", "aircraft", "airliner"), "puzzle": ("jigsaw",),
    "shoe": ("boot", "sneaker", "trainer"), "train": ("locomotive", "tram"), "tree": ("fir", "pine", "spruce"),
    "axe": ("ax", "hatchet"), "cap": ("hat",), "phone": ("telephone", "smartphone", "mobile", "cellphone", "handset"),
    "dagger": ("knife", "sword"), "dove": ("pigeon", "bird"), "wastebasket": ("bin", "trash", "wastebin", "basket"),
    "donkey": ("mule",), "eggplant": ("aubergine",), "cloth": ("towel", "fabric", "rag"), "chime": ("bell",),
    "nut": ("acorn", "hazelnut", "walnut", "peanut"), "briefcase": ("suitcase", "case"),
}

_ASK = ("For every number 1-{n}, give your 3 best guesses{source}, most likely first.\n\nReply with exactly one "
        'JSON object and nothing else, mapping each number (as a string) to a list of 3 {what}, e.g. '
        '{{"1": ["cloud", "hat", "bird"], "2": [...], ...}}.')
_INTRO = ("Look only at the image {png}: do not open any other file, run code or look anything up; the test is "
          "only valid if you judge from the picture alone.\n\nThe image shows {n} numbered silhouettes. Each is a "
          "formation of 30 drones (the black dots) in a light show, filled in the colour the show would light "
          "them.")


def names(word: str, answer: str) -> bool:
    """True when the open ``answer`` names ``word`` (see the module docstring)."""
    accepted = {word, *SYNONYMS.get(word, ())}
    text = answer.lower().strip().replace("-", " ")
    tokens = set(text.split())
    tokens |= {t[:-1] for t in tokens if t.endswith("s")} | {t[:-3] + "y" for t in tokens if t.endswith("ies")}
    return text in accepted or bool(tokens & accepted)


def write_numbered(rows: list[dict], png: Path) -> dict[str, str]:
    """Draw ``rows`` (``paper_assess.py --json`` words) in order as a montage numbered 1..n at ``png``,
    write its key (number -> word) beside it, ``.key.json``, and return the key."""
    montage_png(rows, png, titles=[str(i + 1) for i in range(len(rows))])
    key = {str(i + 1): row["word"] for i, row in enumerate(rows)}
    write_atomic(png.with_suffix(".key.json"), (json.dumps(key, indent=0) + "\n").encode())
    return key


def make_montage(runs: list[Path], out: Path, seed: int, like: Path | None = None) -> dict[str, str]:
    """Write the shuffled, numbered montage of ``runs``' formations to ``out`` and its key beside it;
    returns the key. ``like``: another montage's key: its words in its order instead (the same
    layout, other formations)."""
    rows = [row for run in runs for row in json.loads(run.read_text(encoding="utf-8"))["words"]]
    if like is not None:
        by_word = {row["word"]: row for row in rows}
        wanted = list(json.loads(like.read_text(encoding="utf-8")).values())
        if missing := [w for w in wanted if w not in by_word]:
            raise ValueError(f"{like}: the runs have no formation of {', '.join(missing)}")
        shuffled = [by_word[w] for w in wanted]
    else:
        order = np.random.default_rng(seed).permutation(len(rows))
        shuffled = [rows[i] for i in order]
    return write_numbered(shuffled, out)


def prompt(png: Path, n: int, open_reading: bool, words: list[str] | None = None) -> str:
    """The instructions a reader of the ``n``-shape montage ``png`` gets (a closed reading chooses among
    ``words``, by default the 92 candidates)."""
    intro = _INTRO.format(png=png, n=n)
    if open_reading:
        return (f"{intro} Each one is meant to depict one everyday object, animal, plant, food or symbol. Name "
                "each one as a member of the audience would, in your own words: one or two English words (a noun); "
                "no list is given. If a silhouette looks like nothing in particular, still give your best guess. "
                + _ASK.format(n=n, source="", what="short names"))
    words = sorted(words or candidates(list(PAPER_WORDS)))
    return (f"{intro} Each one is meant to depict one object, named by one word from this list of {len(words)} "
            f"words:\n\n{', '.join(words)}\n\nWords may repeat or not appear; judge each silhouette on its own, as "
            "a member of a light-show audience would: what does it look like? "
            + _ASK.format(n=n, source=" from the list", what="words"))


#: Candidate words that name one object (the dataset's captions use both for one class).
SAME_CLASS: dict[str, str] = {"drop": "raindrop"}


def named_closed(word: str, answer: str) -> bool:
    """True when the closed ``answer`` (a word of the list) is ``word``: the list's words are the
    choices, so another word of it is never a synonym, but for :data:`SAME_CLASS`."""
    def one(w: str) -> str:
        return SAME_CLASS.get(w, w)

    return one(answer.lower().strip()) == one(word)


def score(key: dict[str, str], answers: dict[str, list[str]], closed: bool = False) -> tuple[int, int, list[str]]:
    """(named first, named among the 3 guesses, the misses as "word->first guess", * where among the 3);
    ``closed``: answers chosen from a list (:func:`named_closed`), else open ones (:func:`names`)."""
    first = among = 0
    misses = []
    match = named_closed if closed else names
    for number, word in key.items():
        guesses = answers.get(number, [])
        hit = [match(word, g) for g in guesses[:3]]
        first += bool(hit and hit[0])
        among += any(hit)
        if not (hit and hit[0]):
            misses.append(f"{word}->{guesses[0] if guesses else '?'}{'*' if any(hit) else ''}")
    return first, among, sorted(misses)


def library_montages(out_dir: Path, n_words: int, seed: int) -> list[Path]:
    """Write the ``library`` montages, keys and instructions into ``out_dir``; returns the montages."""
    from collections import Counter

    from planner.colours import COLOURS
    from planner.library import load_library, word_formations
    from planner.scorers import create_scorer
    from planner.shape import pick_colour
    from planner.training.build import cached_dataset
    from planner.training.icons import EMOJI_SETS, default_cache_dir

    outlines = Counter(load_library()[1])
    ds = cached_dataset(default_cache_dir())
    objects = {ds.words[i] for i in ds.indices("train") if ds.sets[i] in EMOJI_SETS}
    tested = set(candidates(list(PAPER_WORDS)))
    pool = sorted(w for w, k in outlines.items() if k >= 2 and w not in tested and w in objects)
    if n_words > len(pool) or n_words % 2:
        raise ValueError(f"--words must be even and at most {len(pool)}")
    chosen = sorted(np.random.default_rng(seed).choice(pool, n_words, replace=False).tolist())
    scorer = create_scorer("embedded", device="cpu")
    colours = {w: COLOURS[pick_colour(scorer, w)] for w in chosen}
    formations = {w: word_formations(w, 30)[0] for w in chosen}  # the word's outlines, first first
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for k, which in enumerate(("first", "second")):
        for half in (0, 1):
            group = chosen[half * n_words // 2:(half + 1) * n_words // 2]
            rows = [{"word": w, "points": formations[w][k].tolist(), "colour_rgb": list(colours[w])} for w in group]
            order = np.random.default_rng(100 + half + 10 * k).permutation(len(rows))
            png = out_dir / f"{which}{half}.png"
            write_numbered([rows[i] for i in order], png)
            write_atomic(png.with_suffix(".prompt.txt"), (prompt(png, len(rows), False, chosen) + "\n").encode())
            written.append(png)
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("montage", help="an unlabelled, shuffled, numbered montage and its key")
    m.add_argument("runs", type=Path, nargs="+", help="paper_assess.py --json outputs")
    m.add_argument("--out", type=Path, required=True, help="the montage PNG (the key goes beside it, .key.json)")
    m.add_argument("--seed", type=int, default=0, help="the shuffle")
    m.add_argument("--like", type=Path, default=None, help="another montage's key: draw its words in its order")
    p = sub.add_parser("prompt", help="print the reader's instructions")
    p.add_argument("montage", type=Path)
    p.add_argument("--open", action="store_true", help="open naming: no list of words")
    s = sub.add_parser("score", help="score readers' answers against the key")
    s.add_argument("key", type=Path)
    s.add_argument("answers", type=Path, nargs="+")
    s.add_argument("--closed", action="store_true", help="the answers were chosen from a list: exact words only")
    lib = sub.add_parser("library", help="montages of the library's first and second outlines of validation words")
    lib.add_argument("--out-dir", type=Path, required=True)
    lib.add_argument("--words", type=int, default=100, help="words sampled (even)")
    lib.add_argument("--seed", type=int, default=20261217, help="the sample")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "library":
            for png in library_montages(args.out_dir, args.words, args.seed):
                print(f"montage: {png}, key: {png.with_suffix('.key.json')}, instructions: {png.with_suffix('.prompt.txt')}")
            return 0
        if args.cmd == "montage":
            key = make_montage(args.runs, args.out, args.seed, args.like)
            print(f"montage: {args.out} ({len(key)} shapes), key: {args.out.with_suffix('.key.json')}")
        elif args.cmd == "prompt":
            key = json.loads(args.montage.with_suffix(".key.json").read_text(encoding="utf-8"))
            print(prompt(args.montage, len(key), args.open))
        else:
            key = json.loads(args.key.read_text(encoding="utf-8"))
            for path in args.answers:
                first, among, misses = score(key, json.loads(path.read_text(encoding="utf-8")), args.closed)
                print(f"{path}: named at once {first}/{len(key)} ({100 * first / len(key):.0f} %), among 3 guesses "
                      f"{among}/{len(key)} ({100 * among / len(key):.0f} %)\n  missed: {', '.join(misses) or 'none'}")
    except (OSError, ValueError, KeyError) as exc:
        print(f"blind_reading: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
