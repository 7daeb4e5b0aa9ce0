"""``--backend mavsdk``: MAVSDK 4 (PX4) carrying the agent's autopilot link (the agent that
rides on it is ``ata_companion.mavsdk_agent``).

MAVSDK owns the connection and its own HEARTBEAT (as a companion computer). ``MavsdkTransport``
looks like any other transport to the agent: incoming messages come from MAVSDK's
MavlinkDirect subscription and are re-encoded as MAVLink 2 frames with their original
sender, so time mapping, the autopilot view and the trigger filter are the very same code;
outgoing frames go out through MavlinkDirect: body-velocity setpoints one by one in the order
sent, each as that very SET_POSITION_TARGET_LOCAL_NED (``send_message``), and COMMAND_LONGs,
the switch to OFFBOARD included, each on its own through ``send_command`` (which waits for the
ACK, handed back: a command in a setpoint queue held every setpoint behind it for as long).

Not through MAVSDK's Offboard plugin: it re-sends the last setpoint at 20 Hz from its own
thread for as long as PX4 is in OFFBOARD, so when the agent stops commanding (its link to the
Python side lost, a stale fix, a frozen clock) PX4 never misses a setpoint and its
COM_OF_LOSS_T failsafe never acts: it flies the last velocity and yaw rate on, out of the
area. Here a setpoint the agent does not send is not sent.

Limits, by construction: MavlinkDirect hands over fields, not frames, so a trigger's MAVLink
signature cannot be checked (``--signing-key`` is refused with this backend); and only
body-velocity setpoints are carried, so a PX4 fixed wing (global path setpoints,
FW_AIRSPD_TRIM) needs the pymavlink backend: with this one its parameter reads go unanswered
and the agent does not engage. When MAVSDK's message subscription ends, ``recv`` raises
``LinkError`` (the agent then exits non-zero).
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from collections.abc import Callable
from typing import Any

from ata_companion.errors import LinkError
from ata_companion.link.codec import Codec, MAVLinkMessage, mavlink

__all__ = ["MavsdkTransport", "mavsdk_url", "message_from_fields"]

LOG = logging.getLogger("ata_companion.mavsdk")
#: What the agent sends a PX4 fixed wing and this backend cannot carry (said once each).
_NOT_CARRIED = frozenset({"SET_POSITION_TARGET_GLOBAL_INT", "PARAM_REQUEST_READ", "PARAM_SET"})


def message_from_fields(name: str, fields: dict[str, Any]) -> MAVLinkMessage | None:
    """A pymavlink message from MavlinkDirect's name and JSON fields (None if unknown)."""
    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message", None)
    if cls is None:
        return None
    values = []
    for field_name, field_type in zip(cls.fieldnames, cls.fieldtypes, strict=False):
        value = fields.get(field_name, 0)
        if field_type == "char" and isinstance(value, str):
            value = value.encode()
        elif field_type in ("float", "double") and value is None:
            value = math.nan
        values.append(value)
    try:
        return cls(*values)
    except Exception:
        return None


class MavsdkTransport:
    """A ``Transport`` over a MAVSDK ``System`` (see the module docstring)."""

    datagrams = True

    def __init__(self, system: Any) -> None:
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync

        self._direct = MavlinkDirectAsync(system)
        self._inbox: asyncio.Queue[bytes | None] = asyncio.Queue(4096)  # None: the subscription ended
        self._outbox: asyncio.Queue[MAVLinkMessage] = asyncio.Queue(256)
        self._codecs: dict[tuple[int, int], Codec] = {}
        self._rx = Codec()
        self._tasks: set[asyncio.Task[Any]] = set()
        self._refused: set[str] = set()
        self._reader = asyncio.ensure_future(self._read())
        self._reader.add_done_callback(self._reader_done)
        self._sender = asyncio.ensure_future(self._send_in_order())
        self._closed = False
        self._shut = False  # closed by the agent (not by MAVSDK)

    def _reader_done(self, task: asyncio.Task[Any]) -> None:
        if task.cancelled():
            return
        LOG.error("MAVSDK message subscription ended: %s", task.exception() or "no more messages")
        self._closed = True
        self._wake_reader()

    def _wake_reader(self) -> None:
        """Wake a ``recv`` waiting on the inbox, so it sees the end (a full inbox has data first)."""
        try:
            self._inbox.put_nowait(None)
        except asyncio.QueueFull:
            pass

    def listen_for_broadcasts(self, other_system: Any) -> None:
        """Hear TUNNEL broadcasts from another system (the ground station's trigger).

        MAVSDK files every message under the system that sent it, so the trigger from system
        255 is not in the autopilot's subscription.
        """
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync

        self._spawn(self._read(MavlinkDirectAsync(other_system), "TUNNEL"), self._listener_done)

    async def _read(self, direct: Any = None, name: str = "") -> None:
        async for raw in (direct or self._direct).subscribe_message(name):
            try:
                fields = json.loads(raw.fields_json) if raw.fields_json else {}
            except ValueError:
                continue
            message = message_from_fields(raw.message_name, fields)
            if message is not None:
                self._deliver(message, raw.system_id, raw.component_id)

    def _deliver(self, message: MAVLinkMessage, system_id: int, component_id: int) -> None:
        codec = self._codecs.setdefault((system_id, component_id), Codec(system_id, component_id))
        try:
            self._inbox.put_nowait(codec.encode(message))
        except asyncio.QueueFull:
            pass

    async def recv(self) -> bytes:
        data = None if self._closed and self._inbox.empty() else await self._inbox.get()
        if data is None:
            raise LinkError("MAVSDK message subscription ended" if not self._shut else "transport closed")
        return data

    def send(self, data: bytes) -> None:
        for message in self._rx.decode(data, datagram=True):
            if message.get_type() != "SET_POSITION_TARGET_LOCAL_NED":
                self._spawn(self._send(message))  # a command waits for its ACK: never in the setpoints' way
                continue
            try:
                self._outbox.put_nowait(message)
            except asyncio.QueueFull:
                LOG.warning("MAVSDK is not taking setpoints: one dropped")

    async def _send_in_order(self) -> None:
        """Setpoints one at a time: none may overtake the one sent after it."""
        while True:
            await self._send(await self._outbox.get())

    def _spawn(self, coro: Any, done: Callable[[asyncio.Task[Any]], None] | None = None) -> None:
        task = asyncio.ensure_future(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        if done is not None:
            task.add_done_callback(done)

    @staticmethod
    def _listener_done(task: asyncio.Task[Any]) -> None:
        """A broadcast subscription that ends is said, not lost with its exception: no trigger
        from that system reaches the agent any more."""
        if not task.cancelled():
            LOG.error("MAVSDK broadcast subscription ended: %s; triggers from that system are not heard",
                      task.exception() or "no more messages")

    async def _send(self, message: MAVLinkMessage) -> None:
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkMessage

        kind = message.get_type()
        try:
            if kind == "SET_POSITION_TARGET_LOCAL_NED":
                await self._direct.send_message(MavlinkMessage(
                    kind, 0, 0, message.target_system, message.target_component, _fields_json(message)))
            elif kind == "COMMAND_LONG":
                ack = await self._direct.send_command(MavlinkMessage(
                    kind, 0, 0, message.target_system, message.target_component, _fields_json(message)))
                result = json.loads(ack.fields_json).get("result", mavlink.MAV_RESULT_FAILED) if ack.fields_json else None
                if result is not None:
                    self._ack(message, int(result))
            elif kind in _NOT_CARRIED and kind not in self._refused:
                self._refused.add(kind)
                LOG.error("--backend mavsdk does not carry %s (a PX4 fixed wing needs --backend pymavlink)", kind)
            # The companion HEARTBEAT is MAVSDK's own; everything else has no use on PX4 here.
        except Exception as exc:  # MAVSDK raises its own error per plugin
            LOG.warning("MAVSDK refused %s: %s", kind, exc)
            if kind == "COMMAND_LONG":
                self._ack(message, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)

    def _ack(self, command: MAVLinkMessage, result: int) -> None:
        self._deliver(mavlink.MAVLink_command_ack_message(command.command, result, 0, 0, 0, 0),
                      command.target_system, command.target_component or 1)

    def close(self) -> None:
        self._closed = self._shut = True
        self._reader.cancel()
        self._sender.cancel()
        for task in list(self._tasks):
            task.cancel()
        self._wake_reader()


def _fields_json(message: MAVLinkMessage) -> str:
    """A message's fields as MavlinkDirect takes them (JSON, by the XML field names)."""
    return json.dumps({name: getattr(message, name) for name in message.fieldnames})


def mavsdk_url(url: str) -> str:
    """``udpin:0.0.0.0:14540`` -> ``udpin://0.0.0.0:14540`` (MAVSDK 2+ spelling)."""
    from ata_companion.link.transport import parse_url

    link = parse_url(url)
    if link.kind == "serial":
        return f"serial://{link.device}:{link.baud_rate}"
    scheme = {"udpin": "udpin", "udpout": "udpout", "tcp": "tcpout"}[link.kind]
    return f"{scheme}://{link.host}:{link.port}"
