"""Codec robustness, URL forms, the memory transport's hooks, and a UDP loopback."""

from __future__ import annotations

import asyncio
import os

import pytest

from ata_companion.errors import LinkError
from ata_companion.link.codec import Codec, mavlink
from ata_companion.link.transport import LinkUrl, UdpTransport, memory_pair, open_transport, parse_url


def heartbeat():
    return mavlink.MAVLink_heartbeat_message(2, 3, 0, 4, 4, 3)


def test_codec_speaks_mavlink2_and_survives_garbage():
    frame = Codec(3, 191).encode(heartbeat())
    assert frame[0] == 0xFD
    rx = Codec()
    messages = rx.decode(b"\x00junk" + frame + frame[:7])
    assert [m.get_type() for m in messages] == ["HEARTBEAT"]
    assert [m.get_type() for m in rx.decode(frame[7:])] == ["HEARTBEAT"]  # a frame split over chunks
    corrupted = bytearray(frame)
    corrupted[12] ^= 0xFF
    assert rx.decode(bytes(corrupted)) == []
    assert rx.bad_frames >= 2
    assert [m.get_srcSystem() for m in rx.decode(frame)] == [3]


def test_codec_sequence_numbers_advance():
    codec = Codec(1)
    seqs = [codec.encode(heartbeat())[4] for _ in range(3)]
    assert seqs == [0, 1, 2]


@pytest.mark.parametrize(("url", "expected"), [
    ("udpin:0.0.0.0:14540", LinkUrl("udpin", "0.0.0.0", 14540)),
    ("udp://:14540", LinkUrl("udpin", "0.0.0.0", 14540)),
    ("udpout:127.0.0.1:14400", LinkUrl("udpout", "127.0.0.1", 14400)),
    ("tcp:localhost:5760", LinkUrl("tcp", "localhost", 5760)),
    ("serial:/dev/ttyAMA0:921600", LinkUrl("serial", device="/dev/ttyAMA0", baud_rate=921600)),
    ("serial:///dev/ttyUSB0:57600", LinkUrl("serial", device="/dev/ttyUSB0", baud_rate=57600)),
])
def test_url_forms(url, expected):
    assert parse_url(url) == expected


@pytest.mark.parametrize("url", ["", "14540", "http:host:1", "udpout::5", "udpin:0.0.0.0:70000",
                                 "tcp:host", "serial:/dev/ttyAMA0", "serial:/dev/ttyAMA0:fast"])
def test_bad_urls_say_what_is_expected(url):
    with pytest.raises(LinkError, match="URL"):
        parse_url(url)


def test_serial_without_pyserial_asyncio_is_a_clear_error():
    try:
        import serial_asyncio  # noqa: F401
    except ImportError:
        with pytest.raises(LinkError, match="pyserial-asyncio"):
            asyncio.run(open_transport("serial:/dev/ttyDOESNOTEXIST:57600"))
    else:
        with pytest.raises(LinkError):
            asyncio.run(open_transport("serial:/dev/ttyDOESNOTEXIST:57600"))


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pseudo-terminal")
def test_serial_url_carries_mavlink_both_ways_over_a_pty():
    """The companion end opens a serial URL; the autopilot end is the pty's master."""
    pytest.importorskip("serial_asyncio")

    async def go():
        master, slave = os.openpty()
        try:
            link = await open_transport(f"serial:{os.ttyname(slave)}:921600")
            autopilot = Codec(1, 1)
            os.write(master, autopilot.encode(heartbeat()))
            received = Codec().decode(await asyncio.wait_for(link.recv(), 5.0))
            assert [(m.get_type(), m.get_srcSystem()) for m in received] == [("HEARTBEAT", 1)]
            link.send(Codec(1, 191).encode(mavlink.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3)))
            loop = asyncio.get_running_loop()
            answer = await asyncio.wait_for(loop.run_in_executor(None, os.read, master, 1024), 5.0)
            assert [(m.get_type(), m.get_srcComponent()) for m in autopilot.decode(answer)] == [("HEARTBEAT", 191)]
            link.close()
        finally:
            os.close(master)
            os.close(slave)

    asyncio.run(go())


def test_memory_transport_drop_and_delay_hooks():
    async def go():
        a, b = memory_pair()
        a.drop = lambda data: data == b"lost"
        a.delay_s = lambda data: 0.05 if data == b"late" else 0.0
        for data in (b"late", b"lost", b"first"):
            a.send(data)
        got = [await asyncio.wait_for(b.recv(), 1.0) for _ in range(2)]
        assert got == [b"first", b"late"]
        assert a.dropped == 1 and a.sent == 3
        a.close()
        with pytest.raises(LinkError):
            await b.recv()

    asyncio.run(go())


def test_udp_loopback_udpin_answers_whoever_it_heard():
    async def go():
        server = await UdpTransport.listen("127.0.0.1", 0)
        host, port = server.local_address
        server.send(b"nobody to send to yet")
        assert server.dropped_sends == 1
        client = await open_transport(f"udpout:{host}:{port}")
        client.send(b"hello")
        assert await asyncio.wait_for(server.recv(), 2.0) == b"hello"
        server.send(b"reply")
        assert await asyncio.wait_for(client.recv(), 2.0) == b"reply"
        client.close()
        server.close()

    asyncio.run(go())


def test_open_transport_reports_a_busy_port():
    async def go():
        first = await UdpTransport.listen("127.0.0.1", 0)
        _, port = first.local_address
        with pytest.raises(LinkError, match="cannot open"):
            await open_transport(f"udpin:127.0.0.1:{port}")
        first.close()

    asyncio.run(go())


def test_udp_deliver_to_hands_over_queued_then_live_datagrams_in_order():
    async def go():
        server = await UdpTransport.listen("127.0.0.1", 0)
        host, port = server.local_address
        client = await open_transport(f"udpout:{host}:{port}")
        client.send(b"queued")
        while server.pending() == 0:
            await asyncio.sleep(0.01)
        got: list[bytes] = []
        server.deliver_to(got.append)
        assert got == [b"queued"]
        client.send(b"live")
        for _ in range(200):
            if len(got) == 2:
                break
            await asyncio.sleep(0.01)
        assert got == [b"queued", b"live"] and server.pending() == 0
        server.deliver_to(None)  # back to the queue
        client.send(b"queued again")
        assert await asyncio.wait_for(server.recv(), 2.0) == b"queued again"
        server.close()
        with pytest.raises(LinkError):
            await server.recv()
        client.close()

    asyncio.run(go())
