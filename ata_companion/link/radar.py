"""The radar port: scans of relative contacts, in GPS time.

``RadarPort`` is what the agent consumes: an async iterator of ``Contacts``. The MAVLink
implementation reads the radar's own stream (docs/wire.md): one datagram per scan, one
OBSTACLE_DISTANCE_3D per track, all with the scan's ``time_boot_ms`` on the aircraft's boot
clock, so a scan maps to GPS time through the same map as the telemetry. An empty scan is a
single "no obstacle" message (id 65535, NaN offsets): the agent can tell "saw nothing" from
"heard nothing".
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Callable, Iterable
from typing import Protocol

from ata_companion.core.types import Contact, Contacts
from ata_companion.link import translate
from ata_companion.link.codec import Codec, MAVLinkMessage, mavlink
from ata_companion.link.timebase import TimeMap
from ata_companion.link.transport import Transport

__all__ = ["MavlinkRadar", "RadarPort", "ScanAssembler"]

NO_OBSTACLE_ID = 65535


class RadarPort(Protocol):
    """Scans as they come; the iterator ends only when the port is closed."""

    def __aiter__(self) -> AsyncIterator[Contacts]: ...


class ScanAssembler:
    """Groups OBSTACLE_DISTANCE_3D tracks into scans (sans-I/O).

    A scan ends when the timestamp changes, and over datagrams also when the datagram ends
    (one datagram is one scan). A byte stream (TCP, serial) has no such edge: a read may end
    mid-scan, and closing the scan there handed the machine two part scans at one time, each
    missing neighbours; there a scan stays open until the next one's first track. Tracks from
    another system are dropped and counted (``foreign``); a scan holding a track in an
    unsupported frame is dropped whole (``unreadable_scans``): what is left of it would tell
    the machine it saw nobody where it could not read what it saw. A scan before the time map
    is ready is dropped (``unmapped_scans``).
    """

    def __init__(self, time_map: TimeMap, system_id: Callable[[], int | None], log: logging.LoggerAdapter | logging.Logger) -> None:
        self._time = time_map
        self._system_id = system_id
        self._log = log
        self.scans = 0
        self.unmapped_scans = 0
        self.foreign = 0
        self.unreadable_scans = 0
        self._logged_frames: set[int] = set()
        self._boot_ms: int | None = None  # the open scan's stamp, its tracks, and whether one was unreadable
        self._tracks: list[Contact] = []
        self._unreadable = False

    def feed(self, messages: Iterable[MAVLinkMessage], *, datagram: bool = True) -> list[Contacts]:
        """The scans these messages complete: all of them over a datagram, those the next
        scan's first track closes over a stream (``datagram=False``)."""
        scans: list[Contacts] = []
        for message in messages:
            if message.get_type() != "OBSTACLE_DISTANCE_3D":
                continue
            own = self._system_id()
            if own is not None and message.get_srcSystem() != own:
                self.foreign += 1
                continue
            if self._boot_ms is not None and message.time_boot_ms != self._boot_ms:
                self._close(scans)
            self._boot_ms = int(message.time_boot_ms)
            if message.obstacle_id == NO_OBSTACLE_ID:
                continue
            if message.frame != mavlink.MAV_FRAME_LOCAL_NED:
                if message.frame not in self._logged_frames:
                    self._logged_frames.add(message.frame)
                    self._log.warning("radar track in frame %d: its scans are dropped (only MAV_FRAME_LOCAL_NED)",
                                      message.frame)
                self._unreadable = True
                continue
            contact = translate.contact_from_ned(message.x, message.y)
            if contact is not None:
                self._tracks.append(contact)
        if datagram and self._boot_ms is not None:
            self._close(scans)
        return scans

    def _close(self, scans: list[Contacts]) -> None:
        boot_ms, tracks, unreadable = self._boot_ms, self._tracks, self._unreadable
        self._boot_ms, self._tracks, self._unreadable = None, [], False
        assert boot_ms is not None
        if unreadable:
            self.unreadable_scans += 1
            return
        t_s = self._time.to_gps_s(boot_ms)
        if t_s is None:
            self.unmapped_scans += 1
            return
        self.scans += 1
        scans.append(Contacts.of(t_s, tracks))


class MavlinkRadar:
    """The SITL's (or a radar bridge's) OBSTACLE_DISTANCE_3D stream as a ``RadarPort``."""

    def __init__(
        self,
        transport: Transport,
        time_map: TimeMap,
        system_id: Callable[[], int | None],
        log: logging.LoggerAdapter | logging.Logger,
    ) -> None:
        self._transport = transport
        self._codec = Codec()
        self._log = log
        self._callback_failed = False
        self.assembler = ScanAssembler(time_map, system_id, log)

    @property
    def bad_frames(self) -> int:
        return self._codec.bad_frames

    async def __aiter__(self) -> AsyncIterator[Contacts]:
        while True:
            data = await self._transport.recv()
            messages = self._codec.decode(data, datagram=self._transport.datagrams)
            for scan in self.assembler.feed(messages, datagram=self._transport.datagrams):
                yield scan

    async def run(self, on_scan: Callable[[Contacts], None]) -> None:
        """Hand every scan to ``on_scan`` until the transport closes (then ``LinkError``).

        Over UDP the scans are assembled inside the transport's datagram callback: ten scans
        a second through a queue and a task wake cost more than the scans themselves.
        """
        deliver_to = getattr(self._transport, "deliver_to", None)
        if deliver_to is None:
            async for scan in self:
                on_scan(scan)
            return
        deliver_to(lambda data: self._receive_safely(data, on_scan))
        try:
            while True:
                await self._transport.recv()
        finally:
            deliver_to(None)

    def _receive_safely(self, data: bytes, on_scan: Callable[[Contacts], None]) -> None:
        """One datagram's scans; in a transport callback an escaping error would close the socket."""
        try:
            datagrams = self._transport.datagrams
            for scan in self.assembler.feed(self._codec.decode(data, datagram=datagrams), datagram=datagrams):
                on_scan(scan)
        except Exception:
            if not self._callback_failed:
                self._callback_failed = True
                self._log.exception("receiving a radar datagram failed (logged once); carrying on")

    def close(self) -> None:
        self._transport.close()
