"""Byte transports under the codec: UDP, TCP, serial, and an in-memory pair for tests.

A transport moves opaque bytes; framing is the codec's job (it buffers partial frames), so
the same agent runs over a datagram socket, a TCP stream or a UART. The URL forms are the
ones MAVProxy, mavlink-router and MAVSDK users already type.
"""

from __future__ import annotations

import asyncio
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from ata_companion.errors import LinkError

__all__ = [
    "LinkUrl",
    "MemoryTransport",
    "Transport",
    "UdpTransport",
    "memory_pair",
    "open_transport",
    "parse_url",
]

#: Received chunks kept while nobody reads; beyond it new data is dropped (and counted), so a
#: stalled reader costs bounded memory instead of growing without end.
QUEUE_LIMIT = 4096


class Transport(Protocol):
    """What the agent needs from a link: receive chunks, send without blocking, close."""

    @property
    def datagrams(self) -> bool:
        """True when every ``recv()`` returns one whole datagram (UDP, memory)."""
        ...

    async def recv(self) -> bytes:
        """The next chunk; raises ``LinkError`` once the transport is closed."""
        ...

    def send(self, data: bytes) -> None:
        """Queue ``data``; silently dropped when there is nowhere to send it yet (udpin)."""
        ...

    def close(self) -> None: ...


@dataclass(frozen=True, slots=True)
class LinkUrl:
    """A parsed connection URL. ``kind`` is udpin, udpout, tcp, serial or memory."""

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud_rate: int = 0

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"serial:{self.device}:{self.baud_rate}"
        return f"{self.kind}:{self.host}:{self.port}"


_HOST_PORT = re.compile(r"^(?P<host>\[[0-9a-fA-F:]+\]|[^:]*):(?P<port>\d+)$")


def parse_url(url: str) -> LinkUrl:
    """Parse ``udpin:0.0.0.0:14540``, ``udpout:host:port``, ``tcp:host:port``,
    ``serial:/dev/ttyAMA0:921600`` (also the ``scheme://`` spellings and ``udp:`` = udpin).
    """
    text = url.strip()
    scheme, sep, rest = text.partition(":")
    if not sep:
        raise LinkError(f"bad connection URL {url!r}: expected e.g. udpin:0.0.0.0:14540")
    scheme = scheme.lower()
    rest = rest[2:] if rest.startswith("//") else rest
    if scheme == "serial":
        device, _, baud = rest.rpartition(":")
        if not device or not baud.isdigit() or int(baud) <= 0:
            raise LinkError(f"bad serial URL {url!r}: expected serial:/dev/ttyAMA0:921600")
        return LinkUrl("serial", device=device, baud_rate=int(baud))
    kinds = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcp": "tcp", "tcpout": "tcp"}
    if scheme not in kinds:
        raise LinkError(f"bad connection URL {url!r}: scheme must be udpin, udpout, tcp or serial")
    match = _HOST_PORT.match(rest)
    if match is None:
        raise LinkError(f"bad connection URL {url!r}: expected {scheme}:HOST:PORT")
    if not 0 < int(match["port"]) < 65536:
        raise LinkError(f"bad connection URL {url!r}: the port must be 1..65535, not {int(match['port'])}")
    host = match["host"].strip("[]") or ("0.0.0.0" if kinds[scheme] == "udpin" else "")
    if not host:
        raise LinkError(f"bad connection URL {url!r}: {scheme} needs a host")
    return LinkUrl(kinds[scheme], host=host, port=int(match["port"]))


async def open_transport(url: str | LinkUrl) -> Transport:
    """Open the transport a URL names; raises ``LinkError`` with the reason if it cannot."""
    link = parse_url(url) if isinstance(url, str) else url
    try:
        if link.kind == "udpin":
            return await UdpTransport.listen(link.host, link.port)
        if link.kind == "udpout":
            return await UdpTransport.connect(link.host, link.port)
        if link.kind == "tcp":
            reader, writer = await asyncio.open_connection(link.host, link.port)
            return StreamTransport(reader, writer)
        if link.kind == "serial":
            return await _open_serial(link)
    except OSError as exc:
        raise LinkError(f"cannot open {link}: {exc.strerror or exc}") from None
    raise LinkError(f"cannot open {link}: unsupported kind")


async def _open_serial(link: LinkUrl) -> Transport:
    try:
        import serial_asyncio  # type: ignore[import-not-found]
    except ImportError:
        raise LinkError(
            f"cannot open {link}: serial links need pyserial-asyncio (pip install pyserial-asyncio)"
        ) from None
    try:
        reader, writer = await serial_asyncio.open_serial_connection(
            url=link.device, baudrate=link.baud_rate
        )
    except Exception as exc:  # pyserial's SerialException is not an OSError
        raise LinkError(f"cannot open {link}: {exc}") from None
    return StreamTransport(reader, writer)


class _Inbox:
    """A bounded queue of received chunks that turns ``close()`` into ``LinkError``."""

    def __init__(self) -> None:
        self._queue: asyncio.Queue[bytes | None] = asyncio.Queue(QUEUE_LIMIT)
        self.closed = False
        self.overflowed = 0

    def put(self, data: bytes) -> None:
        if self.closed:
            return
        try:
            self._queue.put_nowait(data)
        except asyncio.QueueFull:
            self.overflowed += 1

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            while True:  # make room for the sentinel; nobody will read the rest
                try:
                    self._queue.put_nowait(None)
                    break
                except asyncio.QueueFull:
                    self._queue.get_nowait()

    def pending(self) -> int:
        return self._queue.qsize()

    def get_nowait(self) -> bytes | None:
        try:
            data = self._queue.get_nowait()
        except asyncio.QueueEmpty:
            return None
        if data is None:
            self._queue.put_nowait(None)
        return data

    async def get(self) -> bytes:
        if self.closed and self._queue.empty():
            raise LinkError("transport closed")
        data = await self._queue.get()
        if data is None:
            self._queue.put_nowait(None)  # every later reader sees the close too
            raise LinkError("transport closed")
        return data


class UdpTransport(asyncio.DatagramProtocol):
    """UDP on asyncio's datagram endpoint.

    ``udpin`` binds and answers whoever it heard last (like mavutil's udpin: it cannot send
    before it has heard a packet); ``udpout`` sends to a fixed address and hears the replies.
    """

    datagrams = True

    def __init__(self, remote: tuple[str, int] | None) -> None:
        self._inbox = _Inbox()
        self._transport: asyncio.DatagramTransport | None = None
        self._remote = remote
        self._fixed_remote = remote is not None
        self._sink: Callable[[bytes], None] | None = None
        self.dropped_sends = 0

    @classmethod
    async def listen(cls, host: str, port: int) -> UdpTransport:
        loop = asyncio.get_running_loop()
        _, protocol = await loop.create_datagram_endpoint(
            lambda: cls(None), local_addr=(host, port), reuse_port=False
        )
        return protocol

    @classmethod
    async def connect(cls, host: str, port: int) -> UdpTransport:
        loop = asyncio.get_running_loop()
        _, protocol = await loop.create_datagram_endpoint(
            lambda: cls((host, port)), remote_addr=(host, port)
        )
        return protocol

    @property
    def local_address(self) -> tuple[str, int]:
        assert self._transport is not None
        return self._transport.get_extra_info("sockname")[:2]

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self._transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        if not self._fixed_remote:
            self._remote = addr[:2]
        if self._sink is not None:
            self._sink(data)
        else:
            self._inbox.put(data)

    def deliver_to(self, sink: Callable[[bytes], None] | None) -> None:
        """Hand each datagram to ``sink`` as it arrives instead of queueing it for ``recv``.

        A queued datagram costs a queue round trip and a wake of the reading task, which at
        tens of datagrams per simulated second is a large part of an agent's CPU. Datagrams
        already queued go to ``sink`` first, in order; ``recv`` then only reports the close.
        ``None`` goes back to queueing.
        """
        self._sink = sink
        if sink is None:
            return
        while (data := self._inbox.get_nowait()) is not None:
            sink(data)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable while the peer is not up yet: keep the link, keep trying.
        pass

    def connection_lost(self, exc: Exception | None) -> None:
        self._inbox.close()

    async def recv(self) -> bytes:
        return await self._inbox.get()

    def recv_nowait(self) -> bytes | None:
        return self._inbox.get_nowait()

    def pending(self) -> int:
        return self._inbox.pending()

    def send(self, data: bytes) -> None:
        if self._transport is None or self._transport.is_closing() or self._remote is None:
            self.dropped_sends += 1
            return
        if self._fixed_remote:
            self._transport.sendto(data)
        else:
            self._transport.sendto(data, self._remote)

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
        self._inbox.close()


class StreamTransport:
    """TCP or serial: a byte stream read in chunks (the codec reassembles frames)."""

    datagrams = False

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._reader = reader
        self._writer = writer

    async def recv(self) -> bytes:
        try:
            data = await self._reader.read(4096)
        except (OSError, asyncio.IncompleteReadError) as exc:
            raise LinkError(f"stream closed: {exc}") from None
        if not data:
            raise LinkError("stream closed by the peer")
        return data

    def send(self, data: bytes) -> None:
        if not self._writer.is_closing():
            self._writer.write(data)

    def close(self) -> None:
        self._writer.close()


class MemoryTransport:
    """One end of an in-process link (in the spirit of trio's FakeNet).

    ``drop(data) -> bool`` and ``delay_s(data) -> float`` are hooks on the sending side, so a
    test can lose or hold back chosen frames. ``sent`` counts everything offered to ``send``.
    """

    datagrams = True

    def __init__(self) -> None:
        self._inbox = _Inbox()
        self.peer: MemoryTransport | None = None
        self.drop: Callable[[bytes], bool] | None = None
        self.delay_s: Callable[[bytes], float] | None = None
        self.sent = 0
        self.dropped = 0

    def pending(self) -> int:
        """Chunks delivered to this end and not yet read."""
        return self._inbox.pending()

    async def recv(self) -> bytes:
        return await self._inbox.get()

    def recv_nowait(self) -> bytes | None:
        """The next chunk if one is waiting (for sans-I/O peers pumped by a test)."""
        return self._inbox.get_nowait()

    def send(self, data: bytes) -> None:
        self.sent += 1
        peer = self.peer
        if peer is None or self._inbox.closed:
            self.dropped += 1
            return
        if self.drop is not None and self.drop(data):
            self.dropped += 1
            return
        delay_s = self.delay_s(data) if self.delay_s is not None else 0.0
        if delay_s > 0.0:
            asyncio.get_running_loop().call_later(delay_s, peer._inbox.put, bytes(data))
        else:
            peer._inbox.put(bytes(data))

    def inject(self, data: bytes) -> None:
        """Deliver ``data`` to this end as if the peer had sent it (malformed input tests)."""
        self._inbox.put(bytes(data))

    def close(self) -> None:
        self._inbox.close()
        if self.peer is not None:
            self.peer._inbox.close()


def memory_pair() -> tuple[MemoryTransport, MemoryTransport]:
    """Two connected ends: what one sends, the other receives."""
    a, b = MemoryTransport(), MemoryTransport()
    a.peer, b.peer = b, a
    return a, b
