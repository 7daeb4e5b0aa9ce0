"""MAVLink 2 framing for outgoing messages, a few times cheaper than pymavlink's ``pack``.

The simulator sends thousands of messages per wall second; pymavlink's generic path
(header object, signing checks, two CRC calls) costs more than the physics. This packer
produces the same bytes for unsigned MAVLink 2 (trailing-zero truncation included; a test
compares it with pymavlink) and, unlike ``msg.pack(mav)``, advances the sequence number
the way ``MAVLink.send`` does.
"""

from __future__ import annotations

import struct
from typing import Callable, NamedTuple

from pymavlink.generator import mavcrc

try:
    from fastcrc import crc16 as _fastcrc16

    def _crc(data: bytes) -> int:
        return _fastcrc16.mcrf4xx(data, 0xFFFF)

except ImportError:  # pragma: no cover - pymavlink's pure-Python CRC

    def _crc(data: bytes) -> int:
        return mavcrc.x25crc(data).crc


_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
MAVLINK2_MAGIC = 0xFD

_specs: dict[type, tuple[tuple[tuple[str, int], ...], struct.Struct, int, int]] = {}


def _spec(cls: type):
    spec = _specs.get(cls)
    if spec is None:
        # Char arrays are packed from their raw bytes (pymavlink keeps a decoded copy too).
        types = dict(zip(cls.fieldnames, cls.fieldtypes))  # fieldtypes follow fieldnames' order
        fields = tuple(
            (f"_{name}_raw", 0) if types[name] == "char" else (name, length)
            for name, length in zip(cls.ordered_fieldnames, cls.array_lengths)
        )
        spec = (fields, cls.unpacker, cls.crc_extra, cls.id)
        _specs[cls] = spec
    return spec


class RawMessage(NamedTuple):
    """A message already reduced to its payload: the hot telemetry path skips pymavlink objects."""

    msg_id: int
    crc_extra: int
    payload: bytes


def raw_factory(cls: type) -> "Callable[..., RawMessage]":
    """``make(*fields)`` packs fields in the message's *wire* order into a RawMessage."""
    payload_struct = cls.unpacker
    msg_id = cls.id
    crc_extra = cls.crc_extra

    def make(*wire_order_values) -> RawMessage:
        return RawMessage(msg_id, crc_extra, payload_struct.pack(*wire_order_values))

    return make


class Packer:
    """Frames messages from one (system, component) on one link; owns its sequence number."""

    __slots__ = ("system_id", "component_id", "seq")

    def __init__(self, system_id: int, component_id: int) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self.seq = 0

    def pack(self, msg) -> bytes:
        if type(msg) is RawMessage:
            msg_id, crc_extra, payload = msg
        else:
            fields, payload_struct, crc_extra, msg_id = _spec(type(msg))
            values = []
            for name, length in fields:
                value = getattr(msg, name)
                if length:
                    values.extend(value)
                else:
                    values.append(value)
            payload = payload_struct.pack(*values)
        payload = payload.rstrip(b"\x00") or b"\x00"
        header = _HEADER.pack(
            MAVLINK2_MAGIC, len(payload), 0, 0, self.seq, self.system_id, self.component_id,
            msg_id & 0xFFFF, msg_id >> 16,
        )
        self.seq = (self.seq + 1) & 0xFF
        body = header + payload
        return body + _CRC.pack(_crc(body[1:] + bytes((crc_extra,))))

    def pack_all(self, messages) -> bytes:
        return b"".join([self.pack(m) for m in messages])
