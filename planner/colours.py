"""The paper's 10 basic colours (prompt enrichment picks one per word)."""

from __future__ import annotations

#: name -> sRGB, in the paper's order (red, orange, yellow, green, cyan, blue, purple, magenta, pink, brown).
COLOURS: dict[str, tuple[int, int, int]] = {
    "red": (255, 0, 0),
    "orange": (255, 165, 0),
    "yellow": (255, 255, 0),
    "green": (0, 128, 0),
    "cyan": (0, 255, 255),
    "blue": (0, 0, 255),
    "purple": (128, 0, 128),
    "magenta": (255, 0, 255),
    "pink": (255, 192, 203),
    "brown": (139, 69, 19),
}

COLOUR_NAMES: tuple[str, ...] = tuple(COLOURS)


def colour_rgb(name: str) -> tuple[int, int, int]:
    """Return the sRGB triple of one of the 10 colour names (KeyError names the colour)."""
    return COLOURS[name]
