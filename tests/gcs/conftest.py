"""Fixtures for ground-station tests against real SITL vehicles over UDP on 127.0.0.1."""

from __future__ import annotations

import pytest

from tests.ports import ports_free


@pytest.fixture
def free_ports():
    """free_ports(n) -> a base port with n consecutive free UDP ports (never the same twice per session)."""
    used = free_ports.used  # type: ignore[attr-defined]

    def get(n: int) -> int:
        base = 21000 + used[0]
        while True:
            got = base if ports_free(base, n) else None
            used[0] = base - 21000 + n + 1
            if got is not None:
                return got
            base += n + 1

    return get


free_ports.used = [0]  # type: ignore[attr-defined]
