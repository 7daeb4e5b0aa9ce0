"""COMMAND_LONG retry until ACK, handler errors contained, unknown messages logged once."""

from __future__ import annotations

import asyncio
import logging

import pytest

from ata_companion.errors import CommandRejected, LinkError
from ata_companion.link.codec import Codec, mavlink
from ata_companion.link.connection import MavConnection
from ata_companion.link.transport import memory_pair

LOG = logging.getLogger("test.connection")


class Responder:
    """An autopilot that answers COMMAND_LONGs from a script of results."""

    def __init__(self, transport, results):
        self.transport = transport
        self.results = list(results)
        self.codec = Codec(1, 1)
        self.seen = []

    async def run(self):
        while True:
            data = await self.transport.recv()
            for message in self.codec.decode(data):
                if message.get_type() != "COMMAND_LONG":
                    continue
                self.seen.append(message)
                result = self.results.pop(0) if self.results else mavlink.MAV_RESULT_ACCEPTED
                if result is not None:
                    self.transport.send(self.codec.encode(
                        mavlink.MAVLink_command_ack_message(message.command, result, 0, 0, 1, 191)))


async def with_responder(results, body, drop=None):
    near, far = memory_pair()
    if drop is not None:
        near.drop = drop
    conn = MavConnection(near, Codec(1, 191), LOG)
    responder = Responder(far, results)
    tasks = [asyncio.create_task(conn.run(lambda m: None)), asyncio.create_task(responder.run())]
    try:
        return await body(conn, responder)
    finally:
        for task in tasks:
            task.cancel()


def test_lost_frames_are_resent_until_acknowledged():
    dropped = []

    def drop_first_two(data):
        if len(dropped) < 2:
            dropped.append(data)
            return True
        return False

    async def body(conn, responder):
        ack = await conn.command_long(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4), ack_timeout_s=0.05)
        return ack, responder.seen

    ack, seen = asyncio.run(with_responder([], body, drop=drop_first_two))
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert [m.confirmation for m in seen] == [2]


def test_a_requested_message_is_asked_for_again_until_it_comes():
    """REQUEST_MESSAGE's answer is the message itself; a lost one is requested again."""
    version = mavlink.MAVLink_autopilot_version_message(0, (1 << 24) | (15 << 16) | (2 << 8) | 255, 0, 0, 0,
                                                        [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)

    async def body(conn, responder):
        far_send = responder.transport.send
        answered = []

        def send(data):  # the ACK always; the message only for the second request
            far_send(data)
            if len(responder.seen) == 2 and not answered:
                answered.append(1)
                far_send(responder.codec.encode(version))

        responder.transport.send = send
        message = await conn.request_message(1, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout_s=0.05)
        return message, responder.seen

    message, seen = asyncio.run(with_responder([], body))
    assert message.get_type() == "AUTOPILOT_VERSION" and message.flight_sw_version == version.flight_sw_version
    assert [(m.command, int(m.param1)) for m in seen] == [(mavlink.MAV_CMD_REQUEST_MESSAGE, 148)] * 2


def test_a_requested_message_never_sent_raises_after_the_attempts():
    async def body(conn, responder):
        with pytest.raises(LinkError, match="not sent after 3 requests"):
            await conn.request_message(1, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout_s=0.02, attempts=3)
        return responder.seen

    assert len(asyncio.run(with_responder([], body))) == 3


def test_not_now_is_retried_for_a_while_then_accepted():
    async def body(conn, responder):
        async def no_wait(_s):
            await asyncio.sleep(0)

        await conn.command_long(1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,), retry_for_s=5.0,
                                retry_wait=no_wait)
        return responder.seen

    seen = asyncio.run(with_responder([mavlink.MAV_RESULT_TEMPORARILY_REJECTED, mavlink.MAV_RESULT_FAILED], body))
    assert len(seen) == 3


@pytest.mark.parametrize("result", [mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_DENIED])
def test_refusal_without_retry_budget_raises(result):
    async def body(conn, responder):
        await conn.command_long(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4))

    with pytest.raises(CommandRejected) as info:
        asyncio.run(with_responder([result], body))
    assert info.value.result == result


def test_never_acknowledged_raises_after_the_attempts():
    async def body(conn, responder):
        await conn.command_long(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4), ack_timeout_s=0.02, attempts=3)

    with pytest.raises(CommandRejected, match="not acknowledged after 3"):
        asyncio.run(with_responder([None, None, None], body))


def test_lost_acks_are_resent_for_the_whole_retry_window():
    """A lossy link drops more round trips than ``attempts``: within ``retry_for_s`` it goes on."""
    dropped = []

    def drop_first_eight(data):
        if len(dropped) < 8:
            dropped.append(data)
            return True
        return False

    async def body(conn, responder):
        ack = await conn.command_long(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 4), ack_timeout_s=0.02, attempts=3,
                                      retry_for_s=5.0)
        return ack, responder.seen

    ack, seen = asyncio.run(with_responder([], body, drop=drop_first_eight))
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert [m.confirmation for m in seen] == [8]


def _outside_the_dialect(codec: Codec, msg_id: int) -> bytes:
    """A MAVLink 2 frame whose message id (bytes 7-9) no dialect has."""
    frame = bytearray(codec.encode(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3)))
    frame[7:10] = msg_id.to_bytes(3, "little")
    return bytes(frame)


def test_handler_errors_and_unknown_messages_do_not_stop_the_reader(caplog):
    async def go():
        near, far = memory_pair()
        conn = MavConnection(near, Codec(1, 191), LOG)
        handled = []

        def handler(message):
            handled.append(message.get_type())
            raise RuntimeError("boom")

        task = asyncio.create_task(conn.run(handler))
        codec = Codec(1, 1)
        unknown = _outside_the_dialect(codec, 12345)
        for _ in range(2):
            far.send(unknown)
            far.send(codec.encode(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3)))
        while len(handled) < 2:
            await asyncio.sleep(0)
        far.close()
        with pytest.raises(LinkError):
            await task
        return handled

    with caplog.at_level(logging.INFO, logger="test.connection"):
        handled = asyncio.run(asyncio.wait_for(go(), 5))
    assert handled == ["HEARTBEAT", "HEARTBEAT"]
    assert sum("not in the dialect" in r.message for r in caplog.records) == 1
    assert sum("handling HEARTBEAT failed" in r.message for r in caplog.records) == 1


def test_over_udp_messages_are_handled_in_the_datagram_callback_and_survive_errors(caplog):
    from ata_companion.link.transport import UdpTransport

    async def go():
        near = await UdpTransport.listen("127.0.0.1", 0)
        far = await UdpTransport.connect(*near.local_address)
        conn = MavConnection(near, Codec(1, 191), LOG)
        handled = []

        def handler(message):
            handled.append(message.get_type())
            raise RuntimeError("boom")

        task = asyncio.create_task(conn.run(handler))
        codec = Codec(1, 1)
        for data in (b"\xfd garbage", codec.encode(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3))) * 2:
            far.send(data)
        for _ in range(500):
            if len(handled) == 2:
                break
            await asyncio.sleep(0.01)
        assert near.pending() == 0  # nothing went through the queue
        near.close()
        with pytest.raises(LinkError):
            await task
        far.close()
        return handled, conn.codec.bad_frames

    with caplog.at_level(logging.INFO, logger="test.connection"):
        handled, bad_frames = asyncio.run(asyncio.wait_for(go(), 10))
    assert handled == ["HEARTBEAT", "HEARTBEAT"] and bad_frames >= 2
    assert sum("handling HEARTBEAT failed" in r.message for r in caplog.records) == 1


def test_a_command_is_not_resent_once_it_is_no_longer_wanted():
    """The hand-back's mode change with its ACK lost: resent only while the aircraft is still in
    the mode it leaves, never after someone else chose another."""
    still_guided = [True]

    async def body(conn, responder):
        async def pilot_switches():
            await asyncio.sleep(0.05)
            still_guided[0] = False

        switch = asyncio.create_task(pilot_switches())
        ack = await conn.command_long(1, mavlink.MAV_CMD_DO_SET_MODE, (1, 5), ack_timeout_s=0.02, attempts=50,
                                      resend_while=lambda: still_guided[0])
        await switch
        return ack, len(responder.seen)

    ack, sent = asyncio.run(with_responder([None] * 100, body))
    assert ack is None and 1 <= sent <= 4  # resent while wanted (about 0.05 s / 0.02 s), then not at all


def test_many_message_ids_outside_the_dialect_are_counted_and_only_a_few_logged(caplog):
    async def go():
        near, far = memory_pair()
        conn = MavConnection(near, Codec(1, 191), LOG)
        task = asyncio.create_task(conn.run(lambda m: None))
        codec = Codec(1, 1)
        for msg_id in range(20_000, 20_050):
            far.send(_outside_the_dialect(codec, msg_id))
        while conn.unknown_received < 50:
            await asyncio.sleep(0)
        far.close()
        with pytest.raises(LinkError):
            await task
        return conn

    with caplog.at_level(logging.INFO, logger="test.connection"):
        conn = asyncio.run(asyncio.wait_for(go(), 5))
    assert conn.unknown_received == 50
    assert sum("not in the dialect" in r.message for r in caplog.records) == 8
