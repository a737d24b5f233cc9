"""Free UDP ports on 127.0.0.1 for tests and benchmarks that start real MAVLink endpoints."""

from __future__ import annotations

import socket


def ports_free(base: int, count: int, kind: int = socket.SOCK_DGRAM) -> bool:
    """True when ``count`` consecutive ports from ``base`` can all be bound on 127.0.0.1 now (UDP, or
    ``kind`` ``socket.SOCK_STREAM`` for TCP)."""
    socks = []
    try:
        for port in range(base, base + count):
            s = socket.socket(socket.AF_INET, kind)
            socks.append(s)
            s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        for s in socks:
            s.close()


def free_udp_base(count: int = 1, also_tcp: bool = False) -> int:
    """A base port with ``count`` consecutive free UDP ports (the base picked by the OS); ``also_tcp``:
    free for TCP too."""
    for _ in range(200):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + count <= 65535 and ports_free(base, count) and (
                not also_tcp or ports_free(base, count, socket.SOCK_STREAM)):
            return base
    raise RuntimeError("no free UDP ports")
