"""Fixtures for ground-station tests against real SITL vehicles over UDP on 127.0.0.1."""

from __future__ import annotations

import pytest

from tests.ports import WORKER_SPAN, ports_free, worker_base


@pytest.fixture
def free_ports():
    """free_ports(n) -> a base port with n consecutive free UDP ports (never the same twice per session),
    from this pytest-xdist worker's own range."""
    used = free_ports.used  # type: ignore[attr-defined]
    start = worker_base(21000)

    def get(n: int) -> int:
        base = start + used[0]
        while True:
            if base + n > start + WORKER_SPAN:
                raise RuntimeError(f"free_ports: this worker's {WORKER_SPAN} ports from {start} are used up")
            got = base if ports_free(base, n) else None
            used[0] = base - start + n + 1
            if got is not None:
                return got
            base += n + 1

    return get


free_ports.used = [0]  # type: ignore[attr-defined]
