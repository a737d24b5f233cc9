"""The shape library: outlines of named silhouettes that join the search's initial pool F⁰.

The paper seeds F⁰ with 5 predefined shapes (rhombus, triangles, hexagon, square) and random
formations. The library widens F_Δ to the outlines the embedded scorer was trained on: up to two
typical silhouettes per training word (``python -m planner.training.library`` picks and writes
them). The outlines carry no names into the search: CLIP alone decides which of them, if any,
fits the prompt, and the search refines from there like from any other formation. With
``--library 0`` the search is the paper's.

File: ``planner/embedded/shape-library.npz`` with ``outlines`` (K, P, 2) float16 (closed, counter-
clockwise, unit square, longer side :data:`SPAN`, evenly spaced points) and ``words`` (K,) str
(provenance only).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from planner.contour import fit_centred, resample_closed
from planner.errors import InvalidInput

LIBRARY_PATH = Path(__file__).resolve().parent / "embedded" / "shape-library.npz"
#: Points stored per outline and the share of the unit square an outline's longer side spans.
STORED_POINTS = 96
SPAN = 0.9


@lru_cache(maxsize=4)
def _load(path: str, mtime_ns: int) -> tuple[np.ndarray, tuple[str, ...]]:
    with np.load(path, allow_pickle=False) as z:
        return z["outlines"].astype(np.float64), tuple(str(w) for w in z["words"])


def load_library(path: Path = LIBRARY_PATH) -> tuple[np.ndarray, tuple[str, ...]]:
    """The stored outlines (K, P, 2) and their words; a missing or broken file is a one-line error."""
    try:
        return _load(str(path), path.stat().st_mtime_ns)
    except (OSError, KeyError, ValueError) as exc:
        raise InvalidInput(f"shape library {path} is unreadable ({exc}); rebuild it with "
                           "`python -m planner.training.library` or search with --library 0") from exc


#: Closing radius (unit square) and tries of :func:`simple_formation`'s repair.
REPAIR_RADIUS = 0.004
REPAIR_TRIES = 4


def simple_formation(outline: np.ndarray, m: int) -> np.ndarray | None:
    """``m`` robots evenly on ``outline`` whose polygon, in order, does not cross itself: (m, 2), or
    ``None``. Where the plain resampling crosses (a part thinner than the robots' spacing), the
    polygon is closed morphologically (a small buffer out and in, the largest part kept) and
    resampled again, a few times."""
    from shapely.geometry import Polygon

    from planner.alpha import is_simple_ring

    ring = resample_closed(outline, m, start=0)
    for _ in range(REPAIR_TRIES):
        if is_simple_ring(ring):
            return ring
        shape = Polygon(ring).buffer(REPAIR_RADIUS).buffer(-REPAIR_RADIUS)
        if shape.geom_type == "MultiPolygon":
            shape = max(shape.geoms, key=lambda g: g.area)
        if shape.is_empty or shape.geom_type != "Polygon":
            return None
        ring = resample_closed(np.asarray(shape.exterior.coords)[:-1], m, start=0)
    return ring if is_simple_ring(ring) else None


def compute_formations(outlines: np.ndarray, m: int, ordered: bool) -> tuple[np.ndarray, np.ndarray]:
    """Outlines (K, P, 2) as formations of ``m`` robots and their α (see :func:`library_formations`),
    worked out (the repair of crossing outlines takes seconds for the whole library)."""
    from planner.alpha import ORDERED, alpha_limit, simple_rings

    pts = np.stack([resample_closed(o, m, start=0) for o in outlines])
    if not ordered:
        return pts, np.array([alpha_limit(p) for p in pts])
    # an outline whose m-robot polygon crosses itself for good (thin parts) is drawn at its alpha_f
    plain = simple_rings(pts)  # simple_formation returns these as they are; only the rest are repaired
    simple = [p if ok else simple_formation(o, m) for p, o, ok in zip(pts, outlines, plain, strict=True)]
    pts = np.stack([p if q is None else q for p, q in zip(pts, simple, strict=True)])
    alphas = np.array([ORDERED if q is not None else alpha_limit(p) for p, q in zip(pts, simple, strict=True)])
    return pts, alphas


#: Fleet sizes whose library formations are worked out ahead and stored beside the library
#: (:func:`stored_formations_path`), so a search does not repair the outlines at every start.
STORED_DRONES = (30,)


def stored_formations_path(path: Path = LIBRARY_PATH) -> Path:
    """Where the formations worked out ahead for the library at ``path`` are stored."""
    return path.with_name(path.stem + "-formations.npz")


def save_stored_formations(path: Path = LIBRARY_PATH, drones: tuple[int, ...] = STORED_DRONES) -> Path:
    """Work out the library's formations for each fleet size in ``drones`` (both ways of drawing them)
    and store them, with the library's digest, atomically beside it: the outlines that the repair
    changed (index and points) and every α. Returns the file written."""
    import io

    from shows.io import write_atomic

    outlines, _ = load_library(path)
    arrays: dict[str, np.ndarray] = {"library_digest": np.array(library_digest(path))}
    for m in drones:
        plain = np.stack([resample_closed(o, m, start=0) for o in outlines])
        pts, alphas = compute_formations(outlines, m, ordered=True)
        changed = np.flatnonzero((pts != plain).any(axis=(1, 2)))
        arrays[f"m{m}_changed"] = changed
        arrays[f"m{m}_changed_points"] = pts[changed]
        arrays[f"m{m}_ordered_alphas"] = alphas
        arrays[f"m{m}_alpha_f"] = compute_formations(outlines, m, ordered=False)[1]
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    out = stored_formations_path(path)
    write_atomic(out, buf.getvalue())
    return out


def _stored_formations(path: Path, outlines: np.ndarray, m: int, ordered: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """The stored formations of the library at ``path``, when stored for ``m`` from this very library."""
    stored = stored_formations_path(path)
    try:
        with np.load(stored, allow_pickle=False) as z:
            if str(z["library_digest"]) != library_digest(path) or f"m{m}_alpha_f" not in z:
                return None
            pts = np.stack([resample_closed(o, m, start=0) for o in outlines])
            if not ordered:
                return pts, z[f"m{m}_alpha_f"].astype(np.float64)
            pts[z[f"m{m}_changed"]] = z[f"m{m}_changed_points"]
            return pts, z[f"m{m}_ordered_alphas"].astype(np.float64)
    except (OSError, KeyError, ValueError):
        return None


@lru_cache(maxsize=8)
def _formations(path: str, mtime_ns: int, m: int, ordered: bool) -> tuple[np.ndarray, np.ndarray]:
    outlines, _ = _load(path, mtime_ns)
    found = _stored_formations(Path(path), outlines, m, ordered)
    pts, alphas = found if found is not None else compute_formations(outlines, m, ordered)
    pts.setflags(write=False)
    alphas.setflags(write=False)
    return pts, alphas


def library_formations(m: int, path: Path = LIBRARY_PATH, ordered: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Every outline as a formation of ``m`` robots evenly on it, with the α that draws it: points
    (K, m, 2) and alphas (K,). ``ordered``: drawn as the outline itself (α = ``planner.alpha.ORDERED``,
    the robots in order) where that polygon is simple; otherwise as its α-shape at α_f. Read-only views
    of a cache: copy before changing."""
    load_library(path)  # one clear error for a missing file
    # stored ahead for the common fleet sizes (save_stored_formations); worked out otherwise
    return _formations(str(path), path.stat().st_mtime_ns, m, ordered)


def word_formations(word: str, m: int, path: Path = LIBRARY_PATH) -> tuple[np.ndarray, np.ndarray]:
    """The library outlines of ``word`` (most recognisable first) as ordered formations of ``m``
    robots (drawn as the outline itself): points (K, m, 2) and alphas (K,), K = 0 when the library
    has no outline of the word."""
    points, alphas = library_formations(m, path, ordered=True)
    _, words = load_library(path)
    idx = [i for i, w in enumerate(words) if w == word]
    return points[idx].copy(), alphas[idx].copy()


def library_digest(path: Path = LIBRARY_PATH) -> str:
    """Digest of the library file (part of the plan cache key, so a rebuilt library is searched anew)."""
    from planner.scorers import file_digest

    st = path.stat() if path.is_file() else None
    return file_digest(str(path), st.st_size, st.st_mtime_ns) if st else "missing"


def normalise_outline(ring: np.ndarray, points: int = STORED_POINTS) -> np.ndarray:
    """A closed ring resampled to ``points`` evenly spaced points, centred, longer side :data:`SPAN`."""
    return fit_centred(resample_closed(np.asarray(ring, dtype=np.float64), points, start=0), SPAN)


def save_library(outlines: np.ndarray, words: list[str], path: Path = LIBRARY_PATH) -> None:
    """Write the library atomically."""
    import io

    from shows.io import write_atomic

    buf = io.BytesIO()
    np.savez_compressed(buf, outlines=np.asarray(outlines, dtype=np.float16), words=np.asarray(words))
    write_atomic(path, buf.getvalue())
