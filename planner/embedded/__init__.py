"""The embedded scorer: a small contour-trained CLIP model shipped in the repository.

Specs ``embedded`` (the default model) and ``embedded:<name>`` build it through the same open_clip
path as every other scorer: the config in ``planner/embedded/configs/<name>.json`` is registered
with ``open_clip.add_model_config`` and the weights ``planner/embedded/<name>.safetensors`` are
passed as ``pretrained=`` to ``open_clip.create_model_and_transforms``.

This package holds the files and their paths; the scorer backend that builds from them is
``embedded`` in :mod:`planner.scorers`' list of backends (imports point one way: scorers → embedded).
Rebuild the weights with ``python -m planner.training.build`` (see docs/scorer.md).
"""

from __future__ import annotations

from pathlib import Path

EMBEDDED_DIR = Path(__file__).resolve().parent
CONFIG_DIR = EMBEDDED_DIR / "configs"
DEFAULT_MODEL = "clipswarm-contour-rn64"


def available_models() -> list[str]:
    """Names of the embedded models whose config and weights are both present."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.json") if weights_path(p.stem).is_file())


def weights_path(name: str) -> Path:
    """Where the weights of embedded model ``name`` live."""
    return EMBEDDED_DIR / f"{name}.safetensors"


def register_configs() -> None:
    """Register the shipped model configs with open_clip (idempotent)."""
    from planner.torchcompat import import_open_clip

    import_open_clip().add_model_config(CONFIG_DIR)
