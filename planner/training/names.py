"""Icon names to caption words: head nouns, homonyms out, synonyms mapped, plurals folded.

A kebab-case name is cut at its first preposition, stripped of style/modifier tokens, and kept when
at most two tokens remain; the last one is the head noun (``red-apple`` -> apple, ``cat-face`` ->
cat, ``apple-logo`` -> rejected). Names holding a UI, brand or homonym token are rejected
(``arrow-drop-down``, ``account-tree``, ``car-brake-abs``, ``paper-plane``, ``sine-wave``).
"""

from __future__ import annotations

import re

PREPOSITIONS = frozenset(
    "with of behind and in on at for from to without under over into across between around by near inside "
    "outside against through".split()
)
#: Tokens dropped from a name (style, framing, direction, colour, size, number).
MODIFIERS = frozenset(
    "outline outlined fill filled variant alt solid rounded sharp left right up down "
    "small big large simple thin bold light dark medium multiple face emoji symbol sign icon "
    "shape full new whole other two one three four 2 3 red green blue yellow orange black white purple brown "
    "pink grey gray gold golden silver cute happy sad angry filled2 flat front side top bottom back round "
    "tilted horizontal vertical".split()
)
#: A badge: the silhouette is the frame, not the object (``star-circle`` is a disc).
FRAMES = frozenset("circle circled box boxed square rectangle hexagon octagon badge bubble frame".split())
#: ``calendar-star``, ``shield-cat``, ``battery-heart``: the outline is the first object, not the named one.
CONTAINERS = frozenset(
    "calendar message chat comment monitor shield bookmark battery tag head hand puzzle cloud card cards movie "
    "book cart bag lock emergency award kid cable railway tram face glass cup bowl plate house home box hat "
    "shirt pot store shop truck car bus map phone cellphone laptop tablet watch clock timer camera".split()
)
#: A name holding any of these tokens is not an object silhouette (UI, brands, text, homonyms).
REJECT = frozenset(
    "arrow arrows chevron account logo brand brands menu format text letter alpha numeric number numbers "
    "keyboard cursor abs esp sine sawtooth binary sitemap file folder database paper family google "
    "microsoft android windows linux github twitter facebook instagram youtube amazon dropbox slack spotify "
    "playstation xbox nintendo steam discord reddit paypal bitcoin ethereum chart graph table view layout "
    "grid list sort filter align indent wrap subscript superscript code terminal console script "
    "alert badge notification settings cog sync refresh cached history restore update upload download "
    "import export share link unlink login logout signal wifi network bluetooth usb hdmi ethernet "
    "button buttons toggle switch checkbox radio slider kbd mark exclamation question location place "
    "navigation route directions ab test testing half quarter".split()
)
#: A name holding any of these tokens is the object with a part cut away or an overlay cut into it
#: (mdi's ``heart-minus`` has a notch where the minus sign sits; ``broken-heart``, ``chewed-heart``,
#: ``egg-crack``): as a positive it teaches the scorer that a slot in a shape is still the shape, and
#: the formation search then cuts slots into everything.
DAMAGED = frozenset("plus minus off remove broken crack cracked chewed bite bitten bleeding inside".split())
#: Whole-name homonyms per set (the Apple logo, not the fruit).
REJECT_NAMES = frozenset({("mdi", "apple"), ("openmoji", "apple"), ("ph", "apple-logo-fill")})
#: Multi-token names that are one concept.
COMPOUNDS: dict[str, str] = {
    "puzzle-piece": "puzzle",
    "water-drop": "raindrop",
    "water-droplet": "raindrop",
    "rain-drop": "raindrop",
    "high-voltage": "lightning",
    "lightning-bolt": "lightning",
    "ice-cream": "icecream",
    "hot-dog": "hotdog",
    "light-bulb": "lightbulb",
    "race-car": "car",
    "sail-boat": "sailboat",
    "speed-boat": "speedboat",
    "hot-air-balloon": "balloon",
    "tea-cup": "cup",
    "coffee-cup": "cup",
    "teddy-bear": "bear",
    "polar-bear": "bear",
    "paper-plane": "",
    "square-wave": "",
    "triangle-wave": "",
}
#: Canonical word of a synonym (the class the icon belongs to).
SYNONYMS: dict[str, str] = {
    "airplane": "plane",
    "aeroplane": "plane",
    "airplanemode": "plane",
    "home": "house",
    "droplet": "raindrop",
    "bike": "bicycle",
    "automobile": "car",
    "tangerine": "orange",
    "mug": "cup",
    "teacup": "cup",
    "bolt": "lightning",
    "zap": "lightning",
    "thunderbolt": "lightning",
    "sunny": "sun",
    "kitty": "cat",
    "doggy": "dog",
    "puppy": "dog",
    "cherries": "cherry",
}
#: Extra caption words for a class (hypernyms and second names): a class's captions use its own word
#: or, sometimes, one of these.
ALT_WORDS: dict[str, tuple[str, ...]] = {
    "raindrop": ("drop", "droplet", "water drop"),
    "drop": ("raindrop", "droplet"),
    "plane": ("airplane", "aeroplane"),
    "house": ("home",),
    "bicycle": ("bike",),
    "lightning": ("lightning bolt", "bolt"),
    "cup": ("mug",),
    "sailboat": ("boat",),
    "speedboat": ("boat",),
    "canoe": ("boat",),
    "ship": ("boat",),
    "rowboat": ("boat",),
    "yacht": ("boat",),
    "eagle": ("bird",),
    "owl": ("bird",),
    "parrot": ("bird",),
    "dove": ("bird",),
    "duck": ("bird",),
    "swan": ("bird",),
    "crow": ("bird",),
    "raven": ("bird",),
    "pigeon": ("bird",),
    "flamingo": ("bird",),
    "peacock": ("bird",),
    "hummingbird": ("bird",),
    "penguin": ("bird",),
    "rooster": ("bird",),
    "rose": ("flower",),
    "tulip": ("flower",),
    "blossom": ("flower",),
    "hibiscus": ("flower",),
    "sunflower": ("flower",),
    "daisy": ("flower",),
    "lotus": ("flower",),
    "sneaker": ("shoe",),
    "boot": ("shoe",),
    "sandal": ("shoe",),
    "locomotive": ("train",),
    "orange": ("tangerine",),
}
#: Head words that are UI verbs, adjectives or abstractions rather than objects with a shape.
JUNK_HEADS = frozenset(
    "check abstract index remove open low empty play bar dot percent caret high add slash line close forward "
    "stop double brightness auto image search tab crop call page score mode heavy info level support lift move "
    "fat struck edit unknown information opacity delete pick broken merge message reply point radius end "
    "stroke user size angle time strip block track panel emblem field web station label construction medical "
    "emergency electric traffic variant polygon blob shot beam pile not love fast double seat ballot chip "
    "dashboard presentation cancer transgender female male gps".split()
)
_NOT_ING = frozenset("ring king wing string swing sling spring building ceiling pudding dumpling earring".split())
_WORD = re.compile(r"^[a-z]{3,}$")


def head_word(set_name: str, name: str) -> str | None:
    """The caption word of an icon name, or ``None`` when the name is not a clean object noun."""
    if (set_name, name) in REJECT_NAMES:
        return None
    if name in ("orange", "orange-fruit"):
        return "orange"  # the fruit (the colour is only ever a modifier)
    tokens = name.lower().split("-")
    if any(t in REJECT or t in DAMAGED for t in tokens):
        return None
    if len(tokens) > 1 and any(t in FRAMES for t in tokens):
        return None
    second = tokens[1] if len(tokens) > 1 else ""
    if tokens[0] in CONTAINERS and second and second not in MODIFIERS | PREPOSITIONS and not second.isdigit():
        return None
    for i, t in enumerate(tokens):
        if t in PREPOSITIONS and i > 0:
            tokens = tokens[:i]
            break
    tokens = [t for t in tokens if t not in MODIFIERS and not t.isdigit()]
    joined = "-".join(tokens)
    for compound, word in COMPOUNDS.items():
        if joined == compound or joined.endswith("-" + compound):
            return word or None
    while tokens and _participle(tokens[-1]):  # leaf-fluttering -> leaf; grinning -> nothing
        tokens = tokens[:-1]
    if not tokens or len(tokens) > 2:
        return None
    word = tokens[-1]
    if not _WORD.match(word) or word in JUNK_HEADS:
        return None
    return SYNONYMS.get(word, word)


def _participle(token: str) -> bool:
    return (token.endswith("ing") and token not in _NOT_ING) or (token.endswith("ed") and len(token) > 4)


def singular(word: str, vocabulary: set[str]) -> str:
    """Fold a plural onto its singular when the singular is itself a word of ``vocabulary``."""
    for suffix, repl in (("ies", "y"), ("ves", "f"), ("es", ""), ("s", "")):
        if word.endswith(suffix) and len(word) > len(suffix) + 2:
            cand = word[: -len(suffix)] + repl
            if cand in vocabulary:
                return cand
    return word


def caption_words(word: str) -> tuple[str, ...]:
    """The words a caption of class ``word`` may use: the word itself first, then its alternatives."""
    return (word, *ALT_WORDS.get(word, ()))


#: Prepositions after which a name goes on to a second object or a setting (``house-with-garden``,
#: ``sun-behind-cloud``, ``fork-and-knife``); ``of`` names the object's stuff (``drop-of-blood``),
#: ``without`` takes something away (``snowman-without-snow``).
SCENE_PREPOSITIONS = PREPOSITIONS - {"of", "without"}
#: What may follow such a preposition and still be the object alone: a face drawn inside it.
FACE_TOKENS = frozenset("face faces eyes eye tears smile smiling mouth halo".split())
#: Tokens of a name whose drawing is the object in a state that changes its outline.
STATE_TOKENS = frozenset("wilted withered derelict".split())
#: Whole names whose head word is a homonym of the drawing (a speech balloon is no balloon).
HOMONYM_NAMES = frozenset({"speech-balloon", "thought-balloon", "ear-of-corn"})
#: Numbers that, before a plural head, say the drawing shows several of the object (``two-hearts``).
COUNT_TOKENS = frozenset("two three four multiple".split())


def depicts_alone(name: str) -> bool:
    """True when an icon name says its drawing is its head object alone, in its usual state: not
    a scene (``house-with-garden``, ``cloud-with-rain``, ``heart-on-fire``; ``sun-with-face`` is
    the sun), not a homonym (``speech-balloon``), not several of it (``two-hearts``), not wilted or
    derelict. The shape library's outlines are drawings of one object (:mod:`planner.training.library`);
    the dataset's captions keep these names (a scene still shows its object)."""
    tokens = name.lower().split("-")
    if name.lower() in HOMONYM_NAMES or any(t in STATE_TOKENS for t in tokens):
        return False
    if tokens[-1].endswith("s") and any(t in COUNT_TOKENS for t in tokens[:-1]):
        return False
    for i, t in enumerate(tokens[1:-1], start=1):
        if t in SCENE_PREPOSITIONS:
            return bool(set(tokens[i + 1 :]) & FACE_TOKENS)
    return True
