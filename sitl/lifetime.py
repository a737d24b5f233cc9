"""Processes that never outlive the one that started them (Linux ``prctl(PR_SET_PDEATHSIG)``)."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys

#: <linux/prctl.h>
PR_SET_PDEATHSIG = 1
#: a ground station that starts a fleet sets this to its own pid (see ``gcs/rehearse.py``)
PARENT_PID_ENV = "CLIPSWARM_PARENT_PID"


def die_with_parent(sig: int = signal.SIGTERM) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies, even by ``kill -9``.
    True when set (Linux), False where there is no such call."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def parent_is_gone() -> bool:
    """After :func:`die_with_parent`: True when the parent named in $CLIPSWARM_PARENT_PID already died
    before the call (then no signal would come; we were re-parented)."""
    want = os.environ.get(PARENT_PID_ENV, "")
    return want.isdigit() and os.getppid() != int(want)
