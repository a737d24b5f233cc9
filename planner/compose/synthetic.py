"""Synthetic formations (M points evenly along simple outlines in the unit square), for tests,
benchmarks and demos that must not depend on a CLIP search."""

from __future__ import annotations

import numpy as np


def resample_closed(poly: np.ndarray, m: int) -> np.ndarray:
    """m points (m, 2) evenly spaced by arc length along the closed polyline poly (K, 2)."""
    poly = np.asarray(poly, dtype=np.float64)
    seg = np.roll(poly, -1, axis=0) - poly
    length = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    s = np.arange(m) * cum[-1] / m
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(poly) - 1)
    u = (s - cum[k]) / np.where(length[k] > 0, length[k], 1.0)
    return poly[k] + u[:, None] * seg[k]


def _circle(k: int = 256) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return np.stack([0.5 + 0.4 * np.cos(a), 0.5 + 0.4 * np.sin(a)], axis=1)


def _heart(k: int = 256) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    x = 16 * np.sin(a) ** 3
    y = 13 * np.cos(a) - 5 * np.cos(2 * a) - 2 * np.cos(3 * a) - np.cos(4 * a)
    return np.stack([0.5 + x / 40, 0.55 + y / 40], axis=1)


def _star(k: int = 5) -> np.ndarray:
    a = np.pi / 2 + np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, 0.45, 0.2)
    return np.stack([0.5 + r * np.cos(a), 0.5 + r * np.sin(a)], axis=1)


SHAPES = {
    "circle": _circle,
    "square": lambda: np.array([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]]),
    "triangle": lambda: np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]]),
    "heart": _heart,
    "star": _star,
    "diamond": lambda: np.array([[0.5, 0.05], [0.95, 0.5], [0.5, 0.95], [0.05, 0.5]]),
}
#: Colours used with the synthetic shapes.
SHAPE_RGB = {
    "circle": (255, 255, 0), "square": (0, 0, 255), "triangle": (0, 255, 0),
    "heart": (255, 0, 0), "star": (255, 165, 0), "diamond": (128, 0, 128),
}


def synthetic_points(name: str, m: int) -> np.ndarray:
    """m points evenly along the outline of a named synthetic shape (see SHAPES)."""
    if name not in SHAPES:
        raise KeyError(f"unknown synthetic shape {name!r}; choose from {', '.join(SHAPES)}")
    return resample_closed(SHAPES[name](), m)


def main(argv: list[str] | None = None) -> int:
    """Write an example show of synthetic formations (no CLIP search): the files in shows/examples/."""
    import argparse
    from pathlib import Path

    from shows.io import write_show

    from .compose import FormationInput, compose_show

    p = argparse.ArgumentParser(prog="python -m planner.compose.synthetic", description=main.__doc__)
    p.add_argument("--drones", type=int, default=30, help="fleet size (default: %(default)s)")
    p.add_argument("--shapes", default="circle,heart,star", help=f"comma-separated, from {', '.join(SHAPES)}")
    p.add_argument("--out", type=Path, required=True, help="show file to write")
    args = p.parse_args(argv)
    names = [s.strip() for s in args.shapes.split(",")]
    forms = [FormationInput(w, synthetic_points(w, args.drones), w, SHAPE_RGB[w], prompt=f"synthetic {w}",
                            scorer="synthetic", score=0.0) for w in names]
    result = compose_show(forms, args.drones, title=f"synthetic {', '.join(names)} ({args.drones} drones)",
                          meta={"generator": "python -m planner.compose.synthetic"})
    write_show(result.show, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
