"""Import open_clip safely next to the CPU build of torch 2.13.

PyPI's torchvision 0.28.0 is a CUDA build; next to a CPU torch its compiled ops fail to load and
``torchvision/_meta_registrations.py`` then registers fake kernels for ``nms``/``qnms`` that do not
exist, so ``import torchvision`` raises. Defining the two operator schemas first lets torchvision
import (its compiled ops stay unavailable; open_clip does not use them). A matching torchvision
imports on the first try and is left alone.
"""

from __future__ import annotations

import functools
import sys
from types import ModuleType


@functools.cache
def import_open_clip() -> ModuleType:
    """Return the ``open_clip`` module, applying the torchvision shim first when it is needed."""
    import torch

    try:
        import torchvision  # noqa: F401
    except RuntimeError as exc:
        if "torchvision::nms" not in str(exc):
            raise
        for name in [m for m in sys.modules if m == "torchvision" or m.startswith("torchvision.")]:
            del sys.modules[name]
        lib = torch.library.Library("torchvision", "DEF")
        lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
        lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
        # The Library object must outlive this call or its definitions are dropped.
        torch._clipswarm_torchvision_shim = lib  # type: ignore[attr-defined]
        import torchvision  # noqa: F401
    import open_clip

    return open_clip
