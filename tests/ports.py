"""Free UDP ports on 127.0.0.1 for tests and benchmarks that start real MAVLink endpoints."""

from __future__ import annotations

import os
import socket

#: Ports each pytest-xdist worker may count out of a fixed range (worker k starts at base + k * this).
WORKER_SPAN = 1000
#: Where :func:`free_udp_base` counts from in a pytest-xdist worker: below Linux's ephemeral ports
#: (32768-60999), where no socket bound to port 0 by another worker can take a port between the check
#: and the test's own bind, and apart from ``tests/gcs``'s ``free_ports`` (21000 on).
COUNTED_FROM = 12000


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
    """A base port with ``count`` consecutive free UDP ports; ``also_tcp``: free for TCP too. In a
    pytest-xdist worker they are counted round this worker's own range from :data:`COUNTED_FROM`
    (other workers' sockets cannot take them); elsewhere (one process) the OS picks the base."""
    if in_worker():
        return _counted.take(count, also_tcp)
    for _ in range(200):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + count <= 65535 and ports_free(base, count) and (
                not also_tcp or ports_free(base, count, socket.SOCK_STREAM)):
            return base
    raise RuntimeError("no free UDP ports")


class PortCursor:
    """Counts bases of consecutive free ports round this worker's range from ``counted_from``
    (:func:`worker_base`), never the same twice until it wraps."""

    def __init__(self, counted_from: int) -> None:
        self.counted_from = counted_from
        self.offset = 0

    def take(self, count: int, also_tcp: bool = False) -> int:
        start = worker_base(self.counted_from)
        if count + 1 > WORKER_SPAN:
            raise RuntimeError(f"{count} ports do not fit a worker's range of {WORKER_SPAN}")
        for _ in range(WORKER_SPAN):
            if self.offset + count > WORKER_SPAN:
                self.offset = 0
            base = start + self.offset
            self.offset += count + 1
            if ports_free(base, count) and (not also_tcp or ports_free(base, count, socket.SOCK_STREAM)):
                return base
        raise RuntimeError(f"no {count} consecutive free ports in {start}-{start + WORKER_SPAN - 1}")


_counted = PortCursor(COUNTED_FROM)


def in_worker() -> bool:
    """True in a pytest-xdist worker process."""
    return bool(os.environ.get("PYTEST_XDIST_WORKER"))


def worker_index() -> int:
    """This pytest-xdist worker's number (``gw3`` -> 3), 0 when the tests run in one process."""
    name = os.environ.get("PYTEST_XDIST_WORKER", "")
    return int(name[2:]) if name.startswith("gw") and name[2:].isdigit() else 0


def worker_base(base: int) -> int:
    """The start of this worker's own range of ports counted up from ``base``: workers that count
    ports from the same fixed number would pick the same free ones before either has bound them."""
    return base + worker_index() * WORKER_SPAN
