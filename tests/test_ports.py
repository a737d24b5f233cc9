"""The test suite's port allocator (tests/ports.py): counted ports stay in a worker's own range, below
the OS's ephemeral ports, and skip ports that are taken."""

from __future__ import annotations

import socket

from tests.ports import COUNTED_FROM, WORKER_SPAN, PortCursor, free_udp_base, ports_free


def _ephemeral_low() -> int:
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            return int(f.read().split()[0])
    except OSError:
        return 32768


def test_a_worker_counts_in_its_own_range_below_the_ephemeral_ports(monkeypatch):
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw2")
    cursor = PortCursor(COUNTED_FROM)
    start = COUNTED_FROM + 2 * WORKER_SPAN
    bases = [cursor.take(5, also_tcp=False) for _ in range(10)]
    for b in bases:
        assert start <= b and b + 5 <= start + WORKER_SPAN
        assert b + 5 <= _ephemeral_low()
    spans = sorted((b, b + 5) for b in bases)
    assert all(a_end <= b_start for (_, a_end), (b_start, _) in zip(spans, spans[1:], strict=False))


def test_a_taken_port_is_skipped_and_the_count_wraps(monkeypatch):
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw3")
    cursor = PortCursor(COUNTED_FROM)
    first = cursor.take(3, also_tcp=False)
    nxt = first + 4  # where the next base would be
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", nxt + 1))  # one port of the next span is taken
        got = cursor.take(3, also_tcp=False)
        assert got != nxt and ports_free(got, 3)
    cursor.offset = WORKER_SPAN - 2  # no room for 3 more: back to the start of the range
    assert cursor.take(3, also_tcp=False) == first


def test_outside_a_worker_the_os_picks_the_base(monkeypatch):
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    base = free_udp_base(4)
    assert ports_free(base, 4)
    assert base >= _ephemeral_low()  # the OS's own pick, not the counted range
