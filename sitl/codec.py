"""MAVLink 2 framing for outgoing messages, a few times cheaper than pymavlink's ``pack``.

The simulator sends thousands of messages per wall second; pymavlink's generic path
(header object, signing checks, two CRC calls) costs more than the physics. This packer
produces the same bytes for unsigned MAVLink 2 (trailing-zero truncation included; a test
compares it with pymavlink) and, unlike ``msg.pack(mav)``, advances the sequence number
the way ``MAVLink.send`` does.

For messages every aircraft sends every cycle, ``payload_dtype`` describes a payload as a
numpy record, so a whole fleet's payloads come from one array (``payloads``) instead of one
``struct.pack`` per aircraft; ``Packer.frame`` then only adds header and CRC.
"""

from __future__ import annotations

import re
import struct
from typing import Callable, NamedTuple

import numpy as np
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
_CRC_EXTRA_BYTES = tuple(bytes((value,)) for value in range(256))
_NUMPY_CODES = {"B": "u1", "b": "i1", "H": "u2", "h": "i2", "I": "u4", "i": "i4", "Q": "u8", "q": "i8", "f": "f4", "d": "f8"}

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


def payload_dtype(cls: type) -> np.dtype:
    """A packed little-endian record laid out exactly as the message's payload, in wire order.

    Only numeric fields (arrays included); char fields have no use in bulk telemetry.
    """
    codes = re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format)
    fields = []
    names = iter(zip(cls.ordered_fieldnames, cls.array_lengths))
    for count, code in codes:
        name, length = next(names)
        if code not in _NUMPY_CODES:
            raise ValueError(f"{cls.__name__}.{name}: field type {code!r} has no numpy record equivalent")
        if (length or 1) != (int(count) if count else 1):
            raise ValueError(f"{cls.__name__}.{name}: format {count}{code} disagrees with array length {length}")
        fields.append((name, "<" + _NUMPY_CODES[code], (length,)) if length else (name, "<" + _NUMPY_CODES[code]))
    dtype = np.dtype(fields)
    if dtype.itemsize != cls.unpacker.size:
        raise ValueError(f"{cls.__name__}: record is {dtype.itemsize} bytes, payload {cls.unpacker.size}")
    return dtype


def payloads(records: np.ndarray) -> list[bytes]:
    """One payload per record: a single copy out of numpy, then cheap slices."""
    data = records.tobytes()
    size = records.dtype.itemsize
    return [data[start : start + size] for start in range(0, len(data), size)]


def field_order_factory(cls: type) -> "Callable[..., RawMessage]":
    """``make(*fields)`` in the constructor's order (as ``cls(...)`` takes them) to a RawMessage.

    For the autopilot's 1 Hz messages: the same arguments as the pymavlink class, without
    building its object. Messages with array or char fields are refused.
    """
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    if any(cls.array_lengths) or "char" in types.values():
        raise ValueError(f"{cls.__name__}: array and char fields need the generic Packer.pack path")
    wire = [cls.fieldnames.index(name) for name in cls.ordered_fieldnames]
    payload_struct = cls.unpacker
    msg_id = cls.id
    crc_extra = cls.crc_extra

    def make(*values) -> RawMessage:
        return RawMessage(msg_id, crc_extra, payload_struct.pack(*[values[k] for k in wire]))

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
            return self.frame(*msg)
        fields, payload_struct, crc_extra, msg_id = _spec(type(msg))
        values = []
        for name, length in fields:
            value = getattr(msg, name)
            if length:
                values.extend(value)
            else:
                values.append(value)
        return self.frame(msg_id, crc_extra, payload_struct.pack(*values))

    def frame(self, msg_id: int, crc_extra: int, payload: bytes) -> bytes:
        """Header, payload truncated of trailing zeros, CRC: one MAVLink 2 frame."""
        payload = payload.rstrip(b"\x00") or b"\x00"
        seq = self.seq
        self.seq = (seq + 1) & 0xFF
        body = _HEADER.pack(
            MAVLINK2_MAGIC, len(payload), 0, 0, seq, self.system_id, self.component_id, msg_id & 0xFFFF, msg_id >> 16
        ) + payload
        return body + _CRC.pack(_crc(body[1:] + _CRC_EXTRA_BYTES[crc_extra]))

    def pack_all(self, messages) -> bytes:
        return b"".join([self.pack(m) for m in messages])
