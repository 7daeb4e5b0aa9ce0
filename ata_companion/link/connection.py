"""One MAVLink peer over one transport: read, dispatch, send, and commands with retry.

The reader is the only consumer of the transport; COMMAND_ACKs, PARAM_VALUEs and requested
messages are routed to whoever waits for them, and everything goes to one handler. A handler
that raises is logged (once per message type) and the loop goes on: a malformed or surprising
message must never end a flight.
Unknown message ids are logged once each, so a chatty peer does not flood the journal.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable, Sequence

from ata_companion.errors import CommandRejected, LinkError
from ata_companion.link.codec import AUTOPILOT_COMPONENT_ID, Codec, MAVLinkMessage, mavlink, param_name, param_set_message
from ata_companion.link.transport import Transport

__all__ = ["MavConnection"]

UNKNOWN_KINDS_LOGGED = 8
"""Distinct message ids outside the dialect logged (once each); past that only counted: line
noise decodes into many (110 distinct ids in 20,000 random chunks), each a log line and a set
entry for the rest of the flight."""

#: Results that mean "not now": the estimator is not ready, the vehicle is busy. Retry.
RETRYABLE_RESULTS = frozenset({
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    mavlink.MAV_RESULT_FAILED,
    mavlink.MAV_RESULT_DENIED,
})


class MavConnection:
    """A transport, a codec and the bookkeeping around them."""

    def __init__(self, transport: Transport, codec: Codec, log: logging.LoggerAdapter | logging.Logger) -> None:
        self.transport = transport
        self.codec = codec
        self._log = log
        self._ack_waiters: dict[tuple[int, int], asyncio.Future[MAVLinkMessage]] = {}
        self._param_waiters: dict[tuple[int, str], asyncio.Future[MAVLinkMessage]] = {}
        self._message_waiters: dict[tuple[int, int], asyncio.Future[MAVLinkMessage]] = {}
        self._logged_unknown: set[str] = set()
        self.unknown_received = 0  # frames whose message id is not in the dialect
        self._logged_handler_errors: set[str] = set()
        self.received = 0

    def send(self, message: MAVLinkMessage) -> None:
        self.transport.send(self.codec.encode(message))

    async def run(self, handler: Callable[[MAVLinkMessage], None]) -> None:
        """Read until the transport closes (then raise ``LinkError``).

        A transport that can call back per datagram (UDP: ``deliver_to``) is handled inside
        its callback, sparing a queue and a task switch per datagram; this coroutine then
        only waits for the close.
        """
        deliver_to = getattr(self.transport, "deliver_to", None)
        if deliver_to is None:
            while True:
                self._receive(await self.transport.recv(), handler)
        deliver_to(lambda data: self._receive_safely(data, handler))
        try:
            while True:
                await self.transport.recv()
        finally:
            deliver_to(None)

    def _receive(self, data: bytes, handler: Callable[[MAVLinkMessage], None]) -> None:
        for message in self.codec.decode(data, datagram=self.transport.datagrams):
            self.received += 1
            self._dispatch(message, handler)

    def _receive_safely(self, data: bytes, handler: Callable[[MAVLinkMessage], None]) -> None:
        """``_receive`` in a transport callback, where an escaping error would close the socket."""
        try:
            self._receive(data, handler)
        except Exception:
            if "receive" not in self._logged_handler_errors:
                self._logged_handler_errors.add("receive")
                self._log.exception("receiving a datagram failed (logged once); carrying on")

    def _dispatch(self, message: MAVLinkMessage, handler: Callable[[MAVLinkMessage], None]) -> None:
        kind = message.get_type()
        if kind.startswith("UNKNOWN_"):
            self.unknown_received += 1
            if kind not in self._logged_unknown and len(self._logged_unknown) < UNKNOWN_KINDS_LOGGED:
                self._logged_unknown.add(kind)
                self._log.info("ignoring message %s, not in the dialect (logged once)", kind)
                if len(self._logged_unknown) == UNKNOWN_KINDS_LOGGED:
                    self._log.info("further message ids outside the dialect are counted, not logged")
            return
        message_waiter = self._message_waiters.get((message.get_srcSystem(), message.get_msgId()))
        if message_waiter is not None and not message_waiter.done():
            message_waiter.set_result(message)
        if kind == "COMMAND_ACK":
            waiter = self._ack_waiters.get((message.get_srcSystem(), message.command))
            if waiter is not None and not waiter.done():
                if message.result != mavlink.MAV_RESULT_IN_PROGRESS:
                    waiter.set_result(message)
        elif kind == "PARAM_VALUE":
            param_waiter = self._param_waiters.get((message.get_srcSystem(), param_name(message.param_id)))
            if param_waiter is not None and not param_waiter.done():
                param_waiter.set_result(message)
        try:
            handler(message)
        except Exception:
            if kind not in self._logged_handler_errors:
                self._logged_handler_errors.add(kind)
                self._log.exception("handling %s failed (logged once per type); carrying on", kind)

    async def command_long(
        self,
        target_system: int,
        command: int,
        params: Sequence[float] = (),
        *,
        target_component: int = mavlink.MAV_COMP_ID_AUTOPILOT1,
        ack_timeout_s: float = 1.0,
        attempts: int = 5,
        retry_for_s: float = 0.0,
        retry_wait: Callable[[float], Awaitable[None]] | None = None,
        resend_while: Callable[[], bool] | None = None,
    ) -> MAVLinkMessage | None:
        """Send a COMMAND_LONG until it is acknowledged; return the accepting ACK.

        A lost frame or ACK is resent (``confirmation`` counts up) at least ``attempts`` times
        and for as long as ``retry_for_s`` lasts: on a link that loses 30 % each way a round
        trip fails half the time, so five tries alone leave one aircraft in thirty without
        control. A "not now" rejection is retried for ``retry_for_s`` seconds too: GUIDED and
        arming are refused until the autopilot's estimator is ready, which takes a while
        after boot; between tries ``retry_wait(0.5)`` is awaited (the agent waits half a
        second of *autopilot* time, so retries keep pace with a sped-up simulator). Anything
        else raises ``CommandRejected``. ACK timeouts are wall-clock: they guard against a
        lost frame, which is a matter of the network, not of the autopilot's clock.

        ``resend_while`` is asked before every resend: once it says False, the command is not
        sent again and None is returned. A mode change is resent only while the aircraft is
        still in the mode it leaves: with its ACK lost, a resend after the pilot (or a
        failsafe) chose a mode of their own would switch the aircraft back out of it.
        """
        p = list(params) + [0.0] * (7 - len(params))
        key = (target_system, command)
        loop = asyncio.get_running_loop()
        give_up_at = loop.time() + retry_for_s
        confirmation = 0
        lost = 0
        last: MAVLinkMessage | None = None
        while True:
            if confirmation > 0 and resend_while is not None and not resend_while():
                return None
            waiter: asyncio.Future[MAVLinkMessage] = loop.create_future()
            self._ack_waiters[key] = waiter
            self.send(mavlink.MAVLink_command_long_message(
                target_system, target_component, command, confirmation % 256, *p[:7]
            ))
            confirmation += 1
            try:
                ack = await asyncio.wait_for(waiter, ack_timeout_s)
            except TimeoutError:
                lost += 1
                if lost >= attempts and loop.time() >= give_up_at:
                    raise CommandRejected(command, None, f"command {command} not acknowledged after {lost} tries") from None
                continue
            finally:
                if self._ack_waiters.get(key) is waiter:
                    del self._ack_waiters[key]
            last = ack
            if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                return ack
            if ack.result in RETRYABLE_RESULTS and loop.time() < give_up_at:
                await (retry_wait or asyncio.sleep)(0.5)
                continue
            raise CommandRejected(command, int(last.result), f"command {command} rejected with result {last.result}")

    async def param(
        self,
        target_system: int,
        name: str,
        value: float | None = None,
        *,
        timeout_s: float = 1.0,
        attempts: int = 5,
    ) -> float:
        """Read a float parameter (``value`` None) or set it; return the value the autopilot reports.

        PARAM_REQUEST_READ and PARAM_SET are both answered with a PARAM_VALUE holding the value
        now in force (after a set, what the autopilot kept); a lost frame or answer is resent
        up to ``attempts`` times, then ``LinkError``. Timeouts are wall-clock, as for commands.
        Only REAL32 parameters: those read the same bytewise (PX4) and by value (ArduPilot).
        """
        key = (target_system, name)
        loop = asyncio.get_running_loop()
        for _ in range(attempts):
            waiter: asyncio.Future[MAVLinkMessage] = loop.create_future()
            self._param_waiters[key] = waiter
            if value is None:
                self.send(mavlink.MAVLink_param_request_read_message(target_system, AUTOPILOT_COMPONENT_ID, name.encode(), -1))
            else:
                self.send(param_set_message(target_system, name, value))
            try:
                answer = await asyncio.wait_for(waiter, timeout_s)
            except TimeoutError:
                continue
            finally:
                if self._param_waiters.get(key) is waiter:
                    del self._param_waiters[key]
            return float(answer.param_value)
        raise LinkError(f"parameter {name} not answered after {attempts} tries")

    async def request_message(self, target_system: int, msg_id: int, *, timeout_s: float = 1.0,
                              attempts: int = 5) -> MAVLinkMessage:
        """Ask for one message (MAV_CMD_REQUEST_MESSAGE) and return it when it arrives.

        The request is resent when no such message came within ``timeout_s`` (wall clock, as
        for commands), up to ``attempts`` times, then ``LinkError``. Its COMMAND_ACK is not
        waited for: the message itself is the answer.
        """
        key = (target_system, msg_id)
        loop = asyncio.get_running_loop()
        for _ in range(attempts):
            waiter: asyncio.Future[MAVLinkMessage] = loop.create_future()
            self._message_waiters[key] = waiter
            self.send(mavlink.MAVLink_command_long_message(
                target_system, AUTOPILOT_COMPONENT_ID, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, float(msg_id), 0, 0, 0, 0, 0, 0))
            try:
                return await asyncio.wait_for(waiter, timeout_s)
            except TimeoutError:
                continue
            finally:
                if self._message_waiters.get(key) is waiter:
                    del self._message_waiters[key]
        raise LinkError(f"message {msg_id} not sent after {attempts} requests")

    def close(self) -> None:
        for waiter in [*self._ack_waiters.values(), *self._param_waiters.values(), *self._message_waiters.values()]:
            if not waiter.done():
                waiter.set_exception(LinkError("connection closed"))
        self.transport.close()
