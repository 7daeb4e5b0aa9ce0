"""Autopilot boot milliseconds -> common GPS time, from SYSTEM_TIME.

The fleet agrees on time only through GPS, and the machine runs on that time alone. Every
autopilot message carries ``time_boot_ms`` on the autopilot's clock; SYSTEM_TIME pairs that
clock with GPS (Unix) time, so one offset maps every message, telemetry and radar alike, to
GPS time. Because the offset is measured on the autopilot's clock, a simulator running at any
speed-up maps exactly like a real aircraft: wall time never enters.

``time_unix_usec`` is 0 until the autopilot's GPS has time; the map is not ready until then.
A ``time_boot_ms`` that jumps back by more than ``reboot_tolerance_ms`` means the autopilot
rebooted: the old offset is void until the next SYSTEM_TIME. Such a jump, or one ahead by as
much, is believed when the next message confirms it: one glitched stamp ahead moved the clock
on at once, and the good messages after it then read as a reboot.

One SYSTEM_TIME is never enough to step the clock: a corrupt or glitched sample 30 s ahead,
taken at once, pushed ``now_s`` 30 s on, and since ``now_s`` never goes backwards the next good
sample froze it there for 30 s (no control tick, so no setpoint, and every fix "stale"). A step
is taken when a second sample confirms it; a time past 2100 is no GPS time at all.
"""

from __future__ import annotations

#: GPS time before this (2015-01-01) is an RTC that was never set, not a GPS fix.
EARLIEST_PLAUSIBLE_UNIX_S = 1_420_070_400.0
#: GPS time after this (2100-01-01) is a corrupt field (``time_unix_usec`` near 2^64, say).
LATEST_PLAUSIBLE_UNIX_S = 4_102_444_800.0

NEAR, CONFIRMED, HELD = "near", "confirmed", "held"


class _JumpGate:
    """A quantity that may jump, believed only when the next sample agrees with the jump.

    ``judge(current, sample)``: ``NEAR`` when the sample is within ``tolerance`` of the value
    held now; ``CONFIRMED`` when it jumped but agrees with the jump heard just before it;
    else ``HELD`` (it is remembered, to be confirmed by the next). A held jump the next sample
    does not confirm was a lone outlier (``outliers``). The boot stamps and the GPS offset
    both pass one, each with its own tolerance.
    """

    __slots__ = ("tolerance", "_pending", "outliers")

    def __init__(self, tolerance: float) -> None:
        self.tolerance = tolerance
        self._pending: float | None = None
        self.outliers = 0

    def judge(self, current: float, sample: float) -> str:
        pending, self._pending = self._pending, None
        if abs(sample - current) <= self.tolerance:
            verdict = NEAR
        elif pending is not None and abs(sample - pending) <= self.tolerance:
            return CONFIRMED
        else:
            self._pending, verdict = sample, HELD
        if pending is not None:
            self.outliers += 1
        return verdict

    def forget(self) -> None:
        self._pending = None


class TimeMap:
    """One aircraft's boot-clock to GPS-time map, and its autopilot "now".

    Small SYSTEM_TIME jitter (the two clocks are sampled a few ms apart) is smoothed; a step
    larger than ``step_threshold_s`` is taken when the next sample agrees with it (within the
    same threshold), and a lone outlier is dropped (``outliers`` counts them, ``steps`` the
    steps taken). ``now_s`` never goes backwards, since the machine's windows assume
    monotonic time.
    """

    def __init__(
        self,
        *,
        reboot_tolerance_ms: int = 2_000,
        step_threshold_s: float = 0.5,
        smoothing: float = 0.2,
    ) -> None:
        self._smoothing = smoothing
        self._offset_s: float | None = None
        self._offset_gate = _JumpGate(step_threshold_s)  # a GPS time step, waiting for a second sample
        self._latest_boot_ms: int | None = None
        self._boot_gate = _JumpGate(reboot_tolerance_ms)  # a boot stamp's jump, waiting for the next message
        self.held = False  # the last boot time given was held back as a jump not yet confirmed
        self._last_now_s: float | None = None
        self.reboots = 0
        self.steps = 0

    @property
    def ready(self) -> bool:
        return self._offset_s is not None

    @property
    def offset_s(self) -> float | None:
        return self._offset_s

    @property
    def latest_boot_ms(self) -> int | None:
        return self._latest_boot_ms

    @property
    def outliers(self) -> int:
        """Samples dropped as lone jumps: boot stamps and GPS time steps the next did not confirm."""
        return self._boot_gate.outliers + self._offset_gate.outliers

    def on_boot_ms(self, time_boot_ms: int) -> bool:
        """Note a message's boot time; returns True if it advanced the autopilot clock.

        A jump of more than ``reboot_tolerance_ms`` either way is held (``held``: the message
        should not be used) until the next message confirms it; one that does not confirm it
        drops it (``outliers``)."""
        latest = self._latest_boot_ms
        verdict = NEAR if latest is None else self._boot_gate.judge(latest, time_boot_ms)
        self.held = verdict == HELD
        if verdict == HELD:
            return False
        if verdict == CONFIRMED:
            assert latest is not None
            if time_boot_ms < latest:  # confirmed back: a reboot
                self.reboots += 1
                self._offset_s = None
                self._offset_gate.forget()
                self._last_now_s = None
            self._latest_boot_ms = time_boot_ms
            return True
        if latest is None or time_boot_ms > latest:
            self._latest_boot_ms = time_boot_ms
            return True
        return False

    def on_system_time(self, time_unix_usec: int, time_boot_ms: int) -> None:
        self.on_boot_ms(time_boot_ms)
        if self.held:
            return
        unix_s = time_unix_usec * 1e-6
        if not EARLIEST_PLAUSIBLE_UNIX_S <= unix_s <= LATEST_PLAUSIBLE_UNIX_S:
            return
        measured = unix_s - time_boot_ms * 1e-3
        if self._offset_s is None:
            self._offset_s = measured
            return
        verdict = self._offset_gate.judge(self._offset_s, measured)
        if verdict == NEAR:
            self._offset_s += self._smoothing * (measured - self._offset_s)
        elif verdict == CONFIRMED:
            self._offset_s = measured
            self.steps += 1

    def to_gps_s(self, time_boot_ms: int) -> float | None:
        """GPS time of a message stamped ``time_boot_ms``; None until the map is ready."""
        if self._offset_s is None:
            return None
        return time_boot_ms * 1e-3 + self._offset_s

    @property
    def now_s(self) -> float | None:
        """The autopilot's latest known time in GPS seconds (monotonic), or None."""
        if self._offset_s is None or self._latest_boot_ms is None:
            return None
        now_s = self._latest_boot_ms * 1e-3 + self._offset_s
        if self._last_now_s is not None and now_s < self._last_now_s:
            now_s = self._last_now_s
        self._last_now_s = now_s
        return now_s

