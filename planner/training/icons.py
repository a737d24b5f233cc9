"""Iconify icon sets from npm: pinned install into a cache outside the repository, and loading.

The sets and versions are pinned in ``planner/training/icons/package.json`` and its lockfile; the
install is ``npm ci`` into ``<cache>/npm`` (about 90 MB, a few seconds). Per-set style rules keep
the filled variants only (see ``shared/reference/icons.md`` §1).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from planner.training.errors import DataError

PACKAGE_DIR = Path(__file__).with_name("icons")

#: Sets used for training (and the train/validation split).
TRAIN_SETS: tuple[str, ...] = (
    "game-icons",
    "mdi",
    "fa6-solid",
    "material-symbols",
    "ph",
    "tabler",
    "healthicons",
    "emojione-monotone",
    "twemoji",
    "noto",
)
#: Emoji sets that only the shape library reads (:mod:`planner.training.library`): more designers'
#: drawings of the vocabulary's objects to pick and judge outlines among. The model never sees them.
#: None of them redraws a reserved design (fluent-emoji's 3D set would, and is left out).
LIBRARY_SETS: tuple[str, ...] = ("fxemoji", "streamline-emojis", "noto-v1", "emojione")
#: Sets reserved for evaluation: never trained on, never used for model selection.
EVAL_SETS: tuple[str, ...] = ("fluent-emoji-flat", "fluent-emoji-high-contrast", "openmoji")
#: Sets whose icons carry real colours (the silhouette is the alpha channel; the fill is the object's colour).
COLOUR_SETS: frozenset[str] = frozenset({"twemoji", "noto", "fluent-emoji-flat", "openmoji"})
EMOJI_SETS: frozenset[str] = frozenset(
    {"twemoji", "noto", "emojione-monotone", "fluent-emoji-flat", "fluent-emoji-high-contrast", "openmoji", *LIBRARY_SETS}
)
#: Sets drawn by the designers of another set (a vendor's colour and monochrome sets, its first and
#: current designs), by the set they belong with; every other set is a family of its own.
DESIGN_FAMILIES: dict[str, str] = {"emojione-monotone": "emojione", "noto-v1": "noto"}


def design_family(set_name: str) -> str:
    """The family of designers who drew ``set_name`` (see :data:`DESIGN_FAMILIES`)."""
    return DESIGN_FAMILIES.get(set_name, set_name)


def default_cache_dir() -> Path:
    """``$CLIPSWARM_CACHE`` or ``~/.cache/clipswarm``: downloads and intermediate data, never in the repository."""
    return Path(os.environ.get("CLIPSWARM_CACHE", Path.home() / ".cache" / "clipswarm"))


@dataclass(frozen=True)
class Icon:
    """One Iconify icon: its set, name, SVG body and viewBox."""

    set: str
    name: str
    body: str
    left: float
    top: float
    width: float
    height: float

    def svg(self, size_px: int) -> str:
        """A standalone SVG document of the icon at ``size_px`` (``currentColor`` painted black)."""
        body = self.body.replace("currentColor", "#000")
        return (
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{size_px}" height="{size_px}" '
            f'viewBox="{self.left} {self.top} {self.width} {self.height}">{body}</svg>'
        )


def install_sets(cache_dir: Path) -> Path:
    """Install the pinned sets with ``npm ci`` into ``cache_dir/npm`` (skipped when already there).

    Returns the ``node_modules/@iconify-json`` folder. Raises ``DataError`` if npm is missing or fails.
    """
    root = cache_dir / "npm"
    target = root / "node_modules" / "@iconify-json"
    lock = (PACKAGE_DIR / "package-lock.json").read_text(encoding="utf-8")
    if target.is_dir() and (root / "package-lock.json").is_file():
        if (root / "package-lock.json").read_text(encoding="utf-8") == lock:
            return target
    npm = shutil.which("npm")
    if npm is None:
        raise DataError("npm is not on PATH; it is needed once to download the Iconify icon sets")
    root.mkdir(parents=True, exist_ok=True)
    for name in ("package.json", "package-lock.json"):
        shutil.copyfile(PACKAGE_DIR / name, root / name)
    proc = subprocess.run(
        [npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts", "--prefix", str(root)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0 or not target.is_dir():
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise DataError(f"npm ci of the icon sets failed: {tail[0]}")
    return target


def _keep_name(set_name: str, name: str) -> bool:
    """Style rules: filled variants only, no skin tones, flags or keycaps."""
    tokens = name.split("-")
    if set_name == "mdi":
        return "outline" not in tokens
    if set_name == "material-symbols":
        return not any("outline" in t for t in tokens)
    if set_name == "ph":
        return name.endswith("-fill")
    if set_name == "tabler":
        return name.endswith("-filled")
    if set_name == "healthicons":
        return not any(t in ("outline", "outlined", "negative", "24px") for t in tokens)
    if set_name in EMOJI_SETS:
        if "tone" in tokens or any(t.startswith("tone") and t[4:].isdigit() for t in tokens):
            return False
        if tokens[0] in ("flag", "keycap", "regional") or name.isdigit():
            return False
    return True


def load_set(folder: Path, set_name: str) -> list[Icon]:
    """The filled, visible icons of one installed set (aliases are not duplicated)."""
    path = folder / set_name / "icons.json"
    if not path.is_file():
        raise DataError(f"icon set {set_name!r} is not installed under {folder}")
    data = json.loads(path.read_text(encoding="utf-8"))
    width0 = float(data.get("width", 16))
    height0 = float(data.get("height", 16))
    out = []
    for name, icon in data["icons"].items():
        if icon.get("hidden") or not _keep_name(set_name, name):
            continue
        if icon.get("rotate") or icon.get("hFlip") or icon.get("vFlip"):
            continue
        out.append(
            Icon(
                set=set_name,
                name=name,
                body=icon["body"],
                left=float(icon.get("left", 0)),
                top=float(icon.get("top", 0)),
                width=float(icon.get("width", width0)),
                height=float(icon.get("height", height0)),
            )
        )
    return out


def set_licences(folder: Path, sets: tuple[str, ...]) -> dict[str, dict[str, str]]:
    """Licence and author of each installed set, from its ``info.json``."""
    out = {}
    for s in sets:
        info = json.loads((folder / s / "info.json").read_text(encoding="utf-8"))
        lic = info.get("license", {})
        author = info.get("author", {})
        out[s] = {
            "name": str(info.get("name", s)),
            "licence": str(lic.get("spdx", lic.get("title", "?"))),
            "author": str(author.get("name", "?")),
            "url": str(author.get("url", "")),
        }
    return out
