"""The byte pipes under a :class:`gcs.links.Link`: the four connection kinds MAVLink users know.

``udpout:HOST:PORT`` we send first, the vehicle answers the address we sent from (clipswarm sitl);
``udpin:HOST:PORT`` we listen there and answer whoever sent last (ArduPilot SITL's ``--serial0
udpclient:127.0.0.1:PORT``, a radio bridge); ``tcp:HOST:PORT`` we connect to a vehicle's TCP server
(ArduPilot SITL's default ``tcp:5760``); ``tcpin:HOST:PORT`` we listen and the vehicle connects to us
(ArduPilot's ``tcpclient:``). Names and meanings as pymavlink's ``mavutil.mavlink_connection``.

UDP delivers datagrams (each parsed on its own, so a truncated frame never eats the next one); TCP a
byte stream (frames may span reads). A TCP link that drops is reconnected (``tcp:``) or accepted
again (``tcpin:``) without blocking.
"""

from __future__ import annotations

import errno
import socket
import time

#: the connection kinds, in the order --help lists them
KINDS = ("udpout", "udpin", "tcp", "tcpin")
#: how long a ``tcp:`` link waits between reconnection attempts, seconds
RECONNECT_S = 1.0


class Transport:
    """One vehicle's socket. ``datagrams`` says whether each read is a unit (UDP) or a stream (TCP)."""

    datagrams = True

    def __init__(self, kind: str, host: str, port: int) -> None:
        self.kind, self.host, self.port = kind, host, port
        self.sock: socket.socket | None = None

    def fileno(self) -> int:
        """The descriptor the selector waits on (-1 while there is none)."""
        s = self.selectable()
        return s.fileno() if s is not None else -1

    def selectable(self) -> socket.socket | None:
        """The socket a selector should wait on now (None while there is none)."""
        return self.sock

    def send(self, buf: bytes) -> bool:
        """Send one frame; False when it could not go (no peer yet, connection down)."""
        raise NotImplementedError

    def can_send(self) -> bool:
        """Whether a frame sent now could reach the vehicle (``udpin:``/``tcpin:``: only once it has
        sent or connected; ``tcp:``: once connected)."""
        return self.sock is not None

    def recv(self) -> list[bytes]:
        """Everything waiting, as chunks (datagrams for UDP); never blocks."""
        raise NotImplementedError

    def close(self) -> None:
        """Close the socket(s)."""
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def describe(self) -> str:
        """The connection string, as given."""
        return f"{self.kind}:{self.host}:{self.port}"


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 18)
    s.setblocking(False)
    return s


class UdpOut(Transport):
    """``udpout:``: a connected UDP socket; we speak first."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__("udpout", host, port)
        self.sock = _udp()
        self.sock.connect((host, port))

    def send(self, buf: bytes) -> bool:
        """One datagram (errors such as 'connection refused' are left to the link timeout)."""
        try:
            self.sock.send(buf)  # type: ignore[union-attr]
            return True
        except OSError:
            return False

    def recv(self) -> list[bytes]:
        """Every waiting datagram."""
        out = []
        while True:
            try:
                out.append(self.sock.recv(65535))  # type: ignore[union-attr]
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # ICMP port unreachable: nobody listens there (yet)
                return out


class UdpIn(Transport):
    """``udpin:``: bound to HOST:PORT; replies go to whoever sent the latest datagram."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__("udpin", host, port)
        self.sock = _udp()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((host, port))
        except OSError:
            self.sock.close()
            raise
        self.peer: tuple[str, int] | None = None

    def can_send(self) -> bool:
        """Once the vehicle has spoken."""
        return self.peer is not None

    def send(self, buf: bytes) -> bool:
        """One datagram to the last sender (nothing before the vehicle has spoken)."""
        if self.peer is None:
            return False
        try:
            self.sock.sendto(buf, self.peer)  # type: ignore[union-attr]
            return True
        except OSError:
            return False

    def recv(self) -> list[bytes]:
        """Every waiting datagram; the sender becomes the peer."""
        out: list[bytes] = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)  # type: ignore[union-attr]
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                return out
            self.peer = addr
            out.append(data)


class _TcpStream(Transport):
    datagrams = False

    def _read(self) -> list[bytes]:
        out = []
        while self.sock is not None:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self._drop()
                break
            if not data:  # the other side closed
                self._drop()
                break
            out.append(data)
        return out

    def _drop(self) -> None:
        if self.sock is not None:
            self.sock.close()
        self.sock = None

    def send(self, buf: bytes) -> bool:
        """The frame on the stream (a frame the kernel cannot take at once is dropped, as on a radio)."""
        if self.sock is None:
            return False
        try:
            sent = self.sock.send(buf)
            return sent == len(buf)
        except (BlockingIOError, InterruptedError):
            return False
        except OSError:
            self._drop()
            return False


class TcpClient(_TcpStream):
    """``tcp:``: we connect to the vehicle's TCP server (non-blocking; again every second while down)."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__("tcp", host, port)
        self._next_try = 0.0
        self._connecting = False
        self._connect()

    def _connect(self) -> None:
        self._next_try = time.monotonic() + RECONNECT_S
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        s.setblocking(False)
        code = s.connect_ex((self.host, self.port))
        if code not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK):
            s.close()
            return
        self.sock, self._connecting = s, code != 0

    def selectable(self) -> socket.socket | None:
        """The socket (reconnecting first when it is time)."""
        if self.sock is None and time.monotonic() >= self._next_try:
            self._connect()
        return self.sock

    def _ready(self) -> bool:
        if self.sock is None:
            if time.monotonic() >= self._next_try:
                self._connect()
            return False
        if self._connecting:
            err = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
            if err:
                self._drop()
                return False
            try:
                self.sock.getpeername()
            except OSError:
                return False  # still connecting
            self._connecting = False
        return True

    def can_send(self) -> bool:
        """Once connected."""
        return self._ready()

    def send(self, buf: bytes) -> bool:
        """On the stream once connected."""
        return self._ready() and super().send(buf)

    def recv(self) -> list[bytes]:
        """What the stream holds."""
        return self._read() if self._ready() else []


class TcpServer(_TcpStream):
    """``tcpin:``: we listen on HOST:PORT; the vehicle connects (a newer connection replaces the older)."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__("tcpin", host, port)
        ls = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            ls.bind((host, port))
            ls.listen(1)
        except OSError:
            ls.close()
            raise
        ls.setblocking(False)
        self.listener: socket.socket | None = ls

    def selectable(self) -> socket.socket | None:
        """The connection, else the listener (so an incoming connection wakes us)."""
        return self.sock if self.sock is not None else self.listener

    def _accept(self) -> None:
        if self.listener is None:
            return
        try:
            conn, _ = self.listener.accept()
        except (BlockingIOError, InterruptedError, OSError):
            return
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._drop()
        self.sock = conn

    def recv(self) -> list[bytes]:
        """Accept a waiting connection, then read."""
        self._accept()
        return self._read()

    def close(self) -> None:
        """Close the connection and the listener."""
        super().close()
        if self.listener is not None:
            self.listener.close()
            self.listener = None


def open_transport(kind: str, host: str, port: int) -> Transport:
    """The transport for one connection string's parts (``kind`` one of :data:`KINDS`)."""
    cls = {"udpout": UdpOut, "udpin": UdpIn, "tcp": TcpClient, "tcpin": TcpServer}.get(kind)
    if cls is None:
        raise ValueError(f"unknown connection kind {kind!r} (one of {', '.join(KINDS)})")
    return cls(host, port)
