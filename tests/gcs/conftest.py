"""Fixtures for ground-station tests against real SITL vehicles over UDP on 127.0.0.1."""

from __future__ import annotations

import socket

import pytest


def _free_run(n: int, start: int) -> int | None:
    socks = []
    try:
        for k in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(s)
            s.bind(("127.0.0.1", start + k))
        return start
    except OSError:
        return None
    finally:
        for s in socks:
            s.close()


@pytest.fixture
def free_ports():  # noqa: ANN201
    """free_ports(n) -> a base port with n consecutive free UDP ports (never the same twice per session)."""
    used = free_ports.used  # type: ignore[attr-defined]

    def get(n: int) -> int:
        base = 21000 + used[0]
        while True:
            got = _free_run(n, base)
            used[0] = base - 21000 + n + 1
            if got is not None:
                return got
            base += n + 1

    return get


free_ports.used = [0]  # type: ignore[attr-defined]
