"""Fixtures for ground-station tests against real SITL vehicles over UDP on 127.0.0.1."""

from __future__ import annotations

import pytest

from tests.ports import PortCursor

#: the ground-station tests' ports: this pytest-xdist worker's own range from 21000 (below the OS's
#: ephemeral ports, apart from free_udp_base's)
_PORTS = PortCursor(21000)


@pytest.fixture
def free_ports():
    """free_ports(n) -> a base port with n consecutive free UDP ports, from this pytest-xdist worker's
    own range (never the same twice until the range wraps)."""
    return _PORTS.take
