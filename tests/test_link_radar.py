"""Radar tracks (OBSTACLE_DISTANCE_3D, NED) to contacts (ENU) in GPS time."""

from __future__ import annotations

import asyncio
import logging
import math

import pytest

from ata_companion.link.codec import Codec, mavlink
from ata_companion.link.radar import MavlinkRadar, ScanAssembler
from ata_companion.link.timebase import TimeMap
from ata_companion.link.transport import memory_pair

UNIX_S = 1_767_225_600.0
LOG = logging.getLogger("test")


def ready_map():
    tm = TimeMap()
    tm.on_system_time(round((UNIX_S + 10.0) * 1e6), 10_000)
    return tm


def track(boot_ms, north, east, track_id=1, frame=mavlink.MAV_FRAME_LOCAL_NED):
    return mavlink.MAVLink_obstacle_distance_3d_message(boot_ms, 3, frame, track_id, north, east, 0.0, 0.0, 500.0)


def frames(messages, system_id=2):
    codec = Codec(system_id, 196)
    return b"".join(codec.encode(m) for m in messages)


def test_tracks_become_enu_contacts_at_gps_time():
    assembler = ScanAssembler(ready_map(), lambda: 2, LOG)
    (scan,) = assembler.feed(Codec().decode(frames([track(10_500, 30.0, -4.0), track(10_500, -7.5, 12.0, 2)])))
    assert scan.t_s == pytest.approx(UNIX_S + 10.5)
    assert [(c.dx_m, c.dy_m) for c in scan.contacts] == [(-4.0, 30.0), (12.0, -7.5)]


def test_empty_scan_is_a_scan_with_no_contacts():
    assembler = ScanAssembler(ready_map(), lambda: 2, LOG)
    empty = track(10_600, math.nan, math.nan, track_id=65535)
    (scan,) = assembler.feed(Codec().decode(frames([empty])))
    assert scan.contacts == () and scan.t_s == pytest.approx(UNIX_S + 10.6)


def test_other_systems_frames_and_unmapped_scans_are_dropped():
    tm = TimeMap()
    assembler = ScanAssembler(tm, lambda: 2, LOG)
    assert assembler.feed(Codec().decode(frames([track(10_000, 1.0, 1.0)]))) == []
    assert assembler.unmapped_scans == 1
    tm.on_system_time(round((UNIX_S + 10.0) * 1e6), 10_000)
    assert assembler.feed(Codec().decode(frames([track(10_000, 1.0, 1.0)], system_id=9))) == []
    assert assembler.foreign == 1
    body = track(10_000, 1.0, 1.0, frame=mavlink.MAV_FRAME_BODY_FRD)
    assert assembler.feed(Codec().decode(frames([track(10_000, 5.0, 5.0), body]))) == []  # no "saw nobody" from it
    assert assembler.unreadable_scans == 1


def test_a_scan_split_across_stream_reads_is_one_scan():
    """TCP or serial: a read may end mid-scan. Closing the scan there gave the machine two part
    scans at one time, each missing neighbours; the next scan's first track closes it."""
    assembler = ScanAssembler(ready_map(), lambda: 2, LOG)
    data = frames([track(10_100, 1.0, 0.0), track(10_100, 2.0, 0.0), track(10_100, 3.0, 0.0)])
    codec = Codec()
    cut = len(data) // 2
    assert assembler.feed(codec.decode(data[:cut], datagram=False), datagram=False) == []
    assert assembler.feed(codec.decode(data[cut:], datagram=False), datagram=False) == []
    (scan,) = assembler.feed(codec.decode(frames([track(10_200, 1.0, 0.0)]), datagram=False), datagram=False)
    assert len(scan.contacts) == 3 and scan.t_s == pytest.approx(UNIX_S + 10.1)


def test_a_chunk_with_two_timestamps_is_two_scans():
    assembler = ScanAssembler(ready_map(), lambda: 2, LOG)
    scans = assembler.feed(Codec().decode(frames([track(10_100, 1.0, 0.0), track(10_200, 2.0, 0.0)])))
    assert [len(s.contacts) for s in scans] == [1, 1]
    assert scans[1].t_s - scans[0].t_s == pytest.approx(0.1, abs=1e-3)


def test_mavlink_radar_port_iterates_scans_and_shrugs_off_garbage():
    async def go():
        near, far = memory_pair()
        radar = MavlinkRadar(near, ready_map(), lambda: 2, LOG)
        far.send(b"\xfd\x30garbage")
        far.send(frames([track(10_100, 5.0, 6.0)]))
        far.send(frames([track(10_200, math.nan, math.nan, 65535)]))
        scans = []
        async for scan in radar:
            scans.append(scan)
            if len(scans) == 2:
                break
        return scans

    scans = asyncio.run(asyncio.wait_for(go(), 5))
    assert [len(s.contacts) for s in scans] == [1, 0]
