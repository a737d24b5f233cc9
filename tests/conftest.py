"""Shared test fixtures: offline hub, and a tiny real open_clip model saved to disk."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pytest

# A missing weight must fail at once, never wait on a hub that cannot be reached.
os.environ["HF_HUB_OFFLINE"] = "1"
os.environ.setdefault("MPLBACKEND", "Agg")
# The SITL keeps signing stream timestamps across restarts (sitl/signing.py); tests keep theirs apart
# from the developer's own state folder.
os.environ["CLIPSWARM_STATE_DIR"] = tempfile.mkdtemp(prefix="clipswarm-test-state-")

#: A tiny CLIP-architecture config: real open_clip code, small enough to build in a second.
TINY_MODEL_CFG = {
    "embed_dim": 32,
    "vision_cfg": {"image_size": 32, "layers": 2, "width": 64, "patch_size": 8, "head_width": 32},
    "text_cfg": {"context_length": 16, "vocab_size": 49408, "width": 32, "heads": 2, "layers": 1},
}


def build_tiny_model_dir(folder: Path, seed: int = 0) -> Path:
    """Build a random tiny open_clip model and save it as an open_clip ``local-dir:`` folder."""
    import torch

    from planner.torchcompat import import_open_clip

    open_clip = import_open_clip()
    folder.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    model = open_clip.CLIP(**TINY_MODEL_CFG)
    torch.save(model.state_dict(), folder / "open_clip_pytorch_model.bin")
    (folder / "open_clip_config.json").write_text(
        json.dumps({"model_cfg": TINY_MODEL_CFG, "preprocess_cfg": {}}), encoding="utf-8"
    )
    return folder


@pytest.fixture(scope="session")
def tiny_model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A saved tiny open_clip model folder (session-wide; never modify it)."""
    return build_tiny_model_dir(tmp_path_factory.mktemp("tiny-clip") / "model")


@pytest.fixture(scope="session")
def tiny_scorer_spec(tiny_model_dir: Path) -> str:
    """Scorer spec of the tiny model, loaded through open_clip's own local-dir path."""
    return f"openclip:local-dir:{tiny_model_dir}"
