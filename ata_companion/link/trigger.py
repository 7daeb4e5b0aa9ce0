"""The one broadcast: start time t0 and mission hash, in a TUNNEL frame (docs/wire.md).

An agent acts on a trigger only if it is for its mission (hash), fresh (t0 not already past
by more than ``max_late_s``, nor absurdly far ahead), new (a trigger id never seen, a
signature timestamp never seen), and, when a signing key is configured, correctly MAVLink 2
signed with that key.

The signature is checked here over the raw frame rather than by pymavlink's codec: the
codec's ``allow_unsigned_callback`` is also consulted for frames whose signature is *wrong*,
so a callback that lets unsigned telemetry through would let a forged trigger through too.
The autopilot link therefore parses without a key and only the trigger is verified.
"""

from __future__ import annotations

import asyncio
import hashlib
import hmac
import logging
import secrets
import struct
import time
from dataclasses import dataclass
from pathlib import Path

from ata_companion.errors import ConfigError, LinkError
from ata_companion.link.codec import Codec, GCS_SYSTEM_ID, MAVLinkMessage, mavlink
from ata_companion.link.timebase import EARLIEST_PLAUSIBLE_UNIX_S, LATEST_PLAUSIBLE_UNIX_S
from ata_companion.link.transport import Transport

__all__ = [
    "Trigger",
    "TriggerFilter",
    "Verdict",
    "load_signing_key",
    "parse_trigger",
    "send_trigger",
    "trigger_message",
]

PAYLOAD_TYPE = 33001
MAGIC = b"ATA1"
PAYLOAD_LENGTH_BYTES = 52
_LAYOUT = struct.Struct("<4sQI32sI")
SIGNED_FLAG = mavlink.MAVLINK_IFLAG_SIGNED
SIGNATURE_BLOCK_BYTES = 13
#: MAVLink signing timestamps count 10 us since 2015-01-01 00:00 UTC.
SIGNING_EPOCH_UNIX_S = 1_420_070_400
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER


@dataclass(frozen=True, slots=True)
class Trigger:
    t0_gps_s: float
    trigger_id: int
    mission_hash: bytes

    @property
    def t0_gps_us(self) -> int:
        return round(self.t0_gps_s * 1e6)


@dataclass(frozen=True, slots=True)
class Verdict:
    """The filter's answer: ``trigger`` when accepted, else why not."""

    trigger: Trigger | None
    reason: str

    @property
    def accepted(self) -> bool:
        return self.trigger is not None


def trigger_message(trigger: Trigger) -> MAVLinkMessage:
    payload = _LAYOUT.pack(MAGIC, trigger.t0_gps_us, trigger.trigger_id, trigger.mission_hash, 0)
    return mavlink.MAVLink_tunnel_message(
        0, 0, PAYLOAD_TYPE, len(payload), list(payload) + [0] * (128 - len(payload))
    )


def parse_trigger(message: MAVLinkMessage) -> Trigger | None:
    """The trigger in a TUNNEL message, or None if it is some other tunnel."""
    if message.get_type() != "TUNNEL" or message.payload_type != PAYLOAD_TYPE:
        return None
    if message.payload_length < PAYLOAD_LENGTH_BYTES:
        return None
    raw = bytes(message.payload[:PAYLOAD_LENGTH_BYTES])
    magic, t0_us, trigger_id, mission_hash, _reserved = _LAYOUT.unpack(raw)
    if magic != MAGIC:
        return None
    return Trigger(t0_gps_s=t0_us * 1e-6, trigger_id=trigger_id, mission_hash=mission_hash)


def frame_signature(frame: bytes) -> tuple[int, int] | None:
    """(link_id, timestamp_10us) of a signed MAVLink 2 frame, None if it is unsigned."""
    if len(frame) < 10 + SIGNATURE_BLOCK_BYTES or frame[0] != mavlink.PROTOCOL_MARKER_V2:
        return None
    if not frame[2] & SIGNED_FLAG:
        return None
    link_id = frame[-13]
    timestamp = int.from_bytes(frame[-12:-6], "little")
    return link_id, timestamp


def signature_valid(frame: bytes, secret_key: bytes) -> bool:
    """MAVLink 2: signature = sha256(key + frame without its last 6 bytes)[:6]."""
    if frame_signature(frame) is None:
        return False
    expected = hashlib.sha256(secret_key + frame[:-6]).digest()[:6]
    return hmac.compare_digest(expected, frame[-6:])


def load_signing_key(path: str | Path) -> bytes:
    """A 32-byte MAVLink signing key: raw bytes, or 64 hex digits (whitespace ignored).

    Errors never show the key's content, only the file and what is wrong with it.
    """
    where = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(where, f"cannot read the signing key: {exc.strerror}") from None
    if len(data) == 32:
        return data
    text = data.strip()
    try:
        key = bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != 32:
        raise ConfigError(where, f"a signing key is 32 raw bytes or 64 hex digits, this file has {len(data)} bytes")
    return key


class TriggerFilter:
    """Decides which triggers to act on (see the module docstring)."""

    def __init__(
        self,
        mission_hash: bytes,
        *,
        signing_key: bytes | None = None,
        max_late_s: float = 5.0,
        max_lead_s: float = 3600.0,
    ) -> None:
        self._mission_hash = bytes(mission_hash)
        self._key = signing_key
        self._max_late_s = max_late_s
        self._max_lead_s = max_lead_s
        self._seen_ids: set[int] = set()
        self._stream_timestamps: dict[tuple[int, int, int], int] = {}

    def check(self, message: MAVLinkMessage, now_gps_s: float | None) -> Verdict | None:
        """A verdict for a trigger message; None if ``message`` is not a trigger at all."""
        trigger = parse_trigger(message)
        if trigger is None:
            return None
        if self._key is not None:
            frame = bytes(message.get_msgbuf())
            signature = frame_signature(frame)
            if signature is None:
                return Verdict(None, "unsigned, and a signing key is configured")
            if not signature_valid(frame, self._key):
                return Verdict(None, "bad signature")
            stream = (signature[0], message.get_srcSystem(), message.get_srcComponent())
            last = self._stream_timestamps.get(stream)
            if last is not None and signature[1] <= last:
                return Verdict(None, "replayed (signature timestamp not newer)")
            self._stream_timestamps[stream] = signature[1]
        if trigger.mission_hash != self._mission_hash:
            return Verdict(None, f"for another mission ({trigger.mission_hash.hex()[:12]})")
        if trigger.trigger_id in self._seen_ids:
            return Verdict(None, f"replayed (trigger id {trigger.trigger_id} already seen)")
        if now_gps_s is None:
            return Verdict(None, "no GPS time yet, cannot judge its start time")
        if trigger.t0_gps_s < now_gps_s - self._max_late_s:
            return Verdict(None, f"stale (t0 was {now_gps_s - trigger.t0_gps_s:.1f} s ago)")
        if trigger.t0_gps_s > now_gps_s + self._max_lead_s:
            return Verdict(None, f"t0 {trigger.t0_gps_s - now_gps_s:.0f} s ahead, beyond {self._max_lead_s:.0f} s")
        self._seen_ids.add(trigger.trigger_id)
        return Verdict(trigger, "accepted")


def signing_timestamp_now() -> int:
    return int((time.time() - SIGNING_EPOCH_UNIX_S) * 1e5)


REPEAT_SHARE = 0.5
"""The trigger's copies go out over this share of the time to t0: the rest is the receivers'
margin (latency, a sped-up simulator's scheduling)."""


async def _gps_time_after(transport: Transport, codec: Codec, due_gps_s: float, latest_gps_s: float,
                          wall_limit_s: float) -> float:
    """Read the link until an autopilot's SYSTEM_TIME reaches ``due_gps_s`` or ``wall_limit_s``
    of wall time pass; return the latest GPS time heard."""
    loop = asyncio.get_running_loop()
    give_up_at = loop.time() + wall_limit_s
    while latest_gps_s < due_gps_s and (remaining_s := give_up_at - loop.time()) > 0.0:
        try:
            data = await asyncio.wait_for(transport.recv(), remaining_s)
        except TimeoutError:
            break
        for message in codec.decode(data, datagram=transport.datagrams):
            gps_s = _autopilot_gps_time_s(message) if message.get_type() == "SYSTEM_TIME" else None
            if gps_s is not None:
                latest_gps_s = max(latest_gps_s, gps_s)
    return latest_gps_s


def _autopilot_gps_time_s(message: MAVLinkMessage, heard: set[int] | None = None) -> float | None:
    """A SYSTEM_TIME's GPS time in seconds, if an autopilot sent it (of ``heard``, if given) and
    it is a GPS time at all: t0 counts from it, and a ground station's clock, an RTC never set
    (1980) or a corrupt field (2^63 us) made a trigger every aircraft drops as stale or too far
    ahead, while this command said "sent" (or, near 2^64, a struct.error traceback)."""
    if message.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1 or message.get_srcSystem() == GCS_SYSTEM_ID:
        return None
    if heard is not None and message.get_srcSystem() not in heard:
        return None
    gps_s = message.time_unix_usec * 1e-6
    return gps_s if EARLIEST_PLAUSIBLE_UNIX_S <= gps_s <= LATEST_PLAUSIBLE_UNIX_S else None


async def send_trigger(
    transport: Transport,
    mission_hash: bytes,
    start_in_s: float,
    *,
    signing_key: bytes | None = None,
    wait_s: float = 15.0,
    repeat: int = 10,
    repeat_interval_s: float = 0.5,
    log: logging.Logger | logging.LoggerAdapter | None = None,
) -> Trigger:
    """Read GPS time from the autopilots heard on ``transport``, then broadcast the trigger.

    Speaks as a ground station (system 255): a heartbeat every second so the far end learns
    our address, and a SYSTEM_TIME request to every autopilot heard, since ArduPilot streams
    nothing until asked. ``start_in_s`` counts in the autopilots' (GPS) time, so it holds under
    SITL speed-up. The same frame is sent ``repeat`` times, spread over the first
    ``REPEAT_SHARE`` of ``start_in_s`` in the autopilots' time (read from their SYSTEM_TIME;
    at most ``repeat_interval_s`` of wall time apart when none arrives), so a lossy radio, or
    a receiver that has only just discovered the ground station, gets ten chances that all
    arrive before t0, at any speed-up; receivers drop the copies as replays of a seen trigger
    id. No copy goes out once the autopilots' time has reached t0: it would be stale.
    """
    log = log or logging.getLogger("ata_companion.trigger")
    codec = Codec(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
    if signing_key is not None:
        codec.sign_outgoing(signing_key, signing_timestamp_now())
    loop = asyncio.get_running_loop()
    deadline = loop.time() + wait_s
    heard: set[int] = set()
    gps_now_s: float | None = None
    next_heartbeat = 0.0
    asked: set[int] = set()

    def ask_for_time(system_id: int) -> None:
        asked.add(system_id)
        for command, params in (
            (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (float(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME), 1e6)),
            (mavlink.MAV_CMD_REQUEST_MESSAGE, (float(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME), 0.0)),
        ):
            transport.send(codec.encode(mavlink.MAVLink_command_long_message(
                system_id, mavlink.MAV_COMP_ID_AUTOPILOT1, command, 0, *params, 0, 0, 0, 0, 0)))

    while gps_now_s is None:
        now = loop.time()
        if now >= deadline:
            raise LinkError(f"no autopilot GPS time (SYSTEM_TIME) heard within {wait_s:.0f} s")
        if now >= next_heartbeat:
            next_heartbeat = now + 1.0
            transport.send(codec.encode(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3)))
            asked.clear()  # ask again every second: a request may be lost
        try:
            data = await asyncio.wait_for(transport.recv(), min(1.0, max(deadline - now, 0.01)))
        except TimeoutError:
            continue
        for message in codec.decode(data, datagram=transport.datagrams):
            kind = message.get_type()
            source = message.get_srcSystem()
            if kind == "HEARTBEAT" and message.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                if source not in heard:
                    log.info("heard autopilot %d", source)
                heard.add(source)
                if source not in asked:
                    ask_for_time(source)
            elif kind == "SYSTEM_TIME" and (gps_s := _autopilot_gps_time_s(message, heard)) is not None:
                gps_now_s = gps_s
    trigger = Trigger(
        t0_gps_s=gps_now_s + start_in_s,
        trigger_id=secrets.randbits(32),
        mission_hash=bytes(mission_hash),
    )
    frame = codec.encode(trigger_message(trigger))
    spacing_gps_s = REPEAT_SHARE * start_in_s / max(1, repeat - 1)
    latest_gps_s = gps_now_s
    for copy in range(max(1, repeat)):
        if copy:
            latest_gps_s = await _gps_time_after(transport, codec, gps_now_s + copy * spacing_gps_s, latest_gps_s,
                                                 repeat_interval_s)
            if latest_gps_s >= trigger.t0_gps_s:
                break
        transport.send(frame)
    log.info("trigger %08x sent: t0 = %.3f (GPS now %.3f + %.1f s)", trigger.trigger_id,
             trigger.t0_gps_s, gps_now_s, start_in_s)
    return trigger
