"""Transports: how datagrams reach the peer. UDP here; anything with the same two methods
(a serial line, a vendor SDK) can stand in.

A :class:`Transport` moves whole datagrams: ``send(data)`` and ``recv(timeout)``
(``None`` when nothing arrived in ``timeout`` s; ``timeout = 0`` polls). The
runtime and the plant server never touch sockets themselves.
"""

from __future__ import annotations

import errno
import select
import socket
from abc import ABC, abstractmethod
from urllib.parse import urlsplit

from ..errors import ConfigError

MAX_DATAGRAM = 65535


class Transport(ABC):
    """Whole-datagram I/O with one peer."""

    @abstractmethod
    def send(self, data: bytes) -> None:
        """Send one datagram to the peer (silently lost if nobody listens)."""

    @abstractmethod
    def recv(self, timeout: float) -> bytes | None:
        """One datagram, waiting at most ``timeout`` s (0: do not wait); None if none."""

    def answer_last(self) -> None:  # noqa: B027 (optional)
        """Address later sends to whoever sent the last datagram received (a server that
        learns its peer from a hello); transports with one fixed peer ignore this."""

    def close(self) -> None:  # noqa: B027 (optional)
        """Release the transport."""

    def describe(self) -> str:
        return type(self).__name__


def parse_udp(url: str, flag: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` → (host, port); a clear error naming ``flag`` otherwise."""
    parts = urlsplit(url)
    if parts.scheme != "udp" or not parts.hostname:
        raise ConfigError(f"{flag} {url!r}: expected udp://HOST:PORT, e.g. udp://127.0.0.1:9870")
    try:
        port = parts.port
    except ValueError:
        port = None
    if port is None or parts.path not in ("", "/"):
        raise ConfigError(f"{flag} {url!r}: expected udp://HOST:PORT with a port 0-65535")
    return parts.hostname, port


def _resolve(host: str, port: int, flag: str, url: str):
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_UNSPEC, socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise ConfigError(
            f"{flag} {url!r}: the host {host!r} does not resolve ({exc.strerror}); give an "
            "IP address or a resolvable name"
        ) from None
    return infos[0][0], infos[0][4]


class UdpTransport(Transport):
    """A UDP socket. :meth:`listen` (plant) answers whoever sent the last hello;
    :meth:`connect` (controller) talks to one address."""

    def __init__(self, sock: socket.socket, peer=None, label: str = ""):
        self.sock = sock
        self.sock.setblocking(False)
        self.peer = peer
        self.label = label
        self.last_from = None
        self._connected = peer is not None

    @classmethod
    def listen(cls, url: str, flag: str = "--listen") -> UdpTransport:
        host, port = parse_udp(url, flag)
        fam, addr = _resolve(host, port, flag, url)
        sock = socket.socket(fam, socket.SOCK_DGRAM)
        try:
            sock.bind(addr)
        except OSError as exc:
            sock.close()
            why = "the port is in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise ConfigError(
                f"{flag} {url!r}: cannot listen there ({why}); choose another port or stop "
                "the process using it"
            ) from None
        return cls(sock, None, f"udp://{host}:{sock.getsockname()[1]}")

    @classmethod
    def connect(cls, url: str, flag: str = "--plant") -> UdpTransport:
        host, port = parse_udp(url, flag)
        fam, addr = _resolve(host, port, flag, url)
        sock = socket.socket(fam, socket.SOCK_DGRAM)
        try:
            sock.connect(addr)
        except OSError as exc:
            sock.close()
            raise ConfigError(f"{flag} {url!r}: cannot reach it ({exc.strerror})") from None
        return cls(sock, addr, url)

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def send(self, data: bytes) -> None:
        try:
            if self.peer is None:
                return  # nobody has said hello yet
            if self._connected:
                self.sock.send(data)
            else:
                self.sock.sendto(data, self.peer)
        except (BlockingIOError, ConnectionRefusedError, OSError):
            pass  # a datagram lost: the protocol's timeouts deal with it

    def recv(self, timeout: float) -> bytes | None:
        while True:
            try:
                data, frm = self.sock.recvfrom(MAX_DATAGRAM)
                self.last_from = frm
                return data
            except (BlockingIOError, ConnectionRefusedError):
                pass  # nothing yet, or ICMP "port closed" from a peer that died
            if timeout <= 0:
                return None
            if not select.select([self.sock], [], [], timeout)[0]:
                return None
            timeout = 0.0  # readable now: one more try, then give up

    def answer_last(self) -> None:
        if self.last_from is not None and not self._connected:
            self.peer = self.last_from

    def close(self) -> None:
        self.sock.close()

    def describe(self) -> str:
        return self.label
