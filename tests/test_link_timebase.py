"""Boot milliseconds to GPS time, and pacing on autopilot time."""

from __future__ import annotations

import pytest

from ata_companion.driver import Pacer
from ata_companion.link.timebase import TimeMap

UNIX_S = 1_767_225_600.0


def test_not_ready_while_gps_has_no_time():
    tm = TimeMap()
    tm.on_system_time(0, 5_000)
    assert not tm.ready and tm.to_gps_s(5_000) is None and tm.now_s is None
    tm.on_system_time(round((UNIX_S + 5.0) * 1e6), 5_000)
    assert tm.ready
    assert tm.to_gps_s(7_500) == pytest.approx(UNIX_S + 7.5)


def test_every_message_maps_through_the_same_offset():
    tm = TimeMap()
    tm.on_system_time(round((UNIX_S + 10.0) * 1e6), 10_000)
    tm.on_boot_ms(10_250)
    assert tm.now_s == pytest.approx(UNIX_S + 10.25)
    assert tm.to_gps_s(9_900) == pytest.approx(UNIX_S + 9.9)


def test_jitter_is_smoothed_and_a_real_step_is_taken():
    tm = TimeMap()
    tm.on_system_time(round((UNIX_S + 10.0) * 1e6), 10_000)
    tm.on_system_time(round((UNIX_S + 11.010) * 1e6), 11_000)  # 10 ms of jitter
    assert tm.offset_s - (UNIX_S) == pytest.approx(0.002, abs=1e-4)
    tm.on_system_time(round((UNIX_S + 14.0) * 1e6), 12_000)  # GPS corrected by 2 s
    assert tm.offset_s - UNIX_S == pytest.approx(0.002, abs=1e-4)  # heard once: not yet
    tm.on_system_time(round((UNIX_S + 15.0) * 1e6), 13_000)  # and again
    assert tm.offset_s == pytest.approx(UNIX_S + 2.0) and tm.steps == 1 and tm.outliers == 0


def test_one_glitched_sample_neither_steps_nor_freezes_the_clock():
    """A SYSTEM_TIME 30 s ahead, taken at once, pushed now 30 s on; the clock, which never goes
    back, then stood still for 30 s: no control tick, so no setpoint, and every fix stale."""
    tm = TimeMap()
    tm.on_system_time(round((UNIX_S + 10.0) * 1e6), 10_000)
    tm.on_system_time(round((UNIX_S + 41.0) * 1e6), 11_000)  # one sample 30 s ahead
    tm.on_boot_ms(11_500)
    assert tm.now_s == pytest.approx(UNIX_S + 11.5)
    tm.on_system_time(round((UNIX_S + 12.0) * 1e6), 12_000)
    for boot_ms in range(12_100, 13_000, 100):
        before = tm.now_s
        tm.on_boot_ms(boot_ms)
        assert tm.now_s == pytest.approx(before + 0.1)  # the clock runs on
    assert tm.steps == 0 and tm.outliers == 1


@pytest.mark.parametrize("time_unix_usec", [2**64 - 1, round(4_200_000_000 * 1e6)])
def test_a_gps_time_past_2100_is_no_time(time_unix_usec):
    tm = TimeMap()
    tm.on_system_time(time_unix_usec, 5_000)
    assert not tm.ready
    tm.on_system_time(round((UNIX_S + 5.0) * 1e6), 5_000)
    tm.on_system_time(time_unix_usec, 6_000)
    tm.on_system_time(time_unix_usec, 7_000)  # even twice
    assert tm.to_gps_s(7_000) == pytest.approx(UNIX_S + 7.0)


def test_now_never_goes_backwards():
    tm = TimeMap()
    tm.on_system_time(round((UNIX_S + 10.0) * 1e6), 10_000)
    tm.on_boot_ms(11_000)
    first = tm.now_s
    tm.on_system_time(round((UNIX_S + 10.9) * 1e6), 11_000)  # offset shrinks by 100 ms
    assert tm.now_s >= first


def test_reboot_voids_the_map():
    tm = TimeMap()
    tm.on_system_time(round((UNIX_S + 100.0) * 1e6), 100_000)
    tm.on_boot_ms(99_000)  # a late datagram: no reboot
    assert tm.ready and tm.reboots == 0
    tm.on_boot_ms(1_200)
    assert tm.held and tm.reboots == 0 and tm.ready  # one stamp back: held until the next confirms it
    tm.on_boot_ms(1_300)
    assert not tm.held and tm.reboots == 1 and not tm.ready
    tm.on_system_time(round((UNIX_S + 102.0) * 1e6), 1_500)
    assert tm.to_gps_s(1_500) == pytest.approx(UNIX_S + 102.0)


@pytest.mark.parametrize("telemetry_hz", [10.0, 20.0, 30.0, 50.0])
def test_pacer_keeps_the_rate_whatever_the_telemetry_rate(telemetry_hz):
    pacer = Pacer(0.1)
    ticks = [i / telemetry_hz for i in range(round(60 * telemetry_hz))]
    due = [t for t in ticks if pacer.due(t)]
    assert len(due) == pytest.approx(600, abs=2)
    assert max(b - a for a, b in zip(due, due[1:], strict=False)) <= 0.1 + 1 / telemetry_hz + 1e-9


def test_pacer_restarts_after_a_gap_instead_of_bursting():
    pacer = Pacer(0.1)
    assert pacer.due(0.0)
    assert pacer.due(5.0)
    assert not pacer.due(5.05)
    assert pacer.due(5.1)


def test_one_glitched_boot_stamp_neither_moves_the_clock_nor_reads_as_a_reboot():
    """A message stamped 30 s ahead moved now 30 s on at once; the good messages after it then
    looked 30 s back, a reboot, and the map went void until the next SYSTEM_TIME."""
    tm = TimeMap()
    tm.on_system_time(round((UNIX_S + 10.0) * 1e6), 10_000)
    tm.on_boot_ms(10_100)
    assert not tm.on_boot_ms(40_200) and tm.held
    assert tm.now_s == pytest.approx(UNIX_S + 10.1)
    assert tm.on_boot_ms(10_300) and not tm.held
    assert tm.now_s == pytest.approx(UNIX_S + 10.3) and tm.reboots == 0 and tm.outliers == 1


def test_a_jump_ahead_the_next_message_confirms_is_taken():
    """The link back after 30 s of silence: the first stamp is held, the second confirms it."""
    tm = TimeMap()
    tm.on_system_time(round((UNIX_S + 10.0) * 1e6), 10_000)
    assert not tm.on_boot_ms(40_000)
    assert tm.on_boot_ms(40_100) and tm.now_s == pytest.approx(UNIX_S + 40.1) and tm.outliers == 0
