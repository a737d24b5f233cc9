"""The embedded scorer: a small contour-trained CLIP model shipped in the repository.

Specs ``embedded`` (the default model) and ``embedded:<name>`` build it through the same open_clip
path as every other scorer: the config in ``planner/embedded/configs/<name>.json`` is registered
with ``open_clip.add_model_config`` and the weights ``planner/embedded/<name>.safetensors`` are
passed as ``pretrained=`` to ``open_clip.create_model_and_transforms``.

Rebuild the weights with ``python -m planner.training.build`` (see docs/scorer.md).
"""

from __future__ import annotations

from pathlib import Path

from planner.errors import ScorerError, UnknownScorer
from planner.scorers import Scorer, register_scorer, scorer_from_open_clip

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


def _factory(rest: str) -> Scorer:
    """``embedded`` or ``embedded:<name>``."""
    name = rest or DEFAULT_MODEL
    if not (CONFIG_DIR / f"{name}.json").is_file():
        known = ", ".join(sorted(p.stem for p in CONFIG_DIR.glob("*.json"))) or "none"
        raise UnknownScorer(f"no embedded model {name!r} (known: {known})")
    weights = weights_path(name)
    if not weights.is_file():
        raise ScorerError(
            f"embedded model {name!r} has no weights at {weights}; rebuild them with "
            f"`python -m planner.training.build --name {name}`"
        )
    register_configs()
    return scorer_from_open_clip(f"embedded:{name}", name, str(weights))


register_scorer(
    "embedded",
    _factory,
    f"the project's contour-trained CLIP model (default {DEFAULT_MODEL})",
    lambda rest: [weights_path(rest or DEFAULT_MODEL)],
)
