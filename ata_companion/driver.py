"""One driver owns one machine, in every shell: the agent on an airframe and the lockstep harness.

It feeds the machine fixes and scans, steps it once per the mission's control period (in the
machine's own time, so pacing holds at any simulator speed-up), keeps the latest setpoint, and
turns every other output into a record (``ata_companion.records``). The shells only move
data: the agent between MAVLink and the driver, the lockstep harness between the world and
the driver. So both fly the same machine at the same rate and write the same records.

An exception from the machine is a bug in the core, never a flight event: it is raised again
as ``CoreFailure`` for the shell to hand the aircraft back to its autopilot, loudly. So is a
setpoint that is not finite or leaves the airframe's envelope: the driver checks every one,
so no shell can send it. And the machine never sees a non-finite number: such fixes and
contacts are dropped here (and counted), whatever the sensor or the link made of them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

from ata_companion.core.config import VehicleLimits
from ata_companion.core.types import Assigned, Contacts, Failed, Output, OwnState, Setpoint
from ata_companion.errors import AtaError
from ata_companion.records import machine_record

__all__ = ["CoreFailure", "Driver", "MachineLike", "Pacer"]

class MachineLike(Protocol):
    phase: str

    def observe(self, item: OwnState | Contacts) -> None: ...
    def step(self, now_s: float) -> list[Output]: ...
    @property
    def done(self) -> bool: ...


ENVELOPE_TOLERANCE = 1e-6
"""Rounding slack on the envelope check (m/s and rad/s)."""


class CoreFailure(AtaError):
    """The machine raised: the aircraft must be handed back to its autopilot."""

    def __init__(self, where: str, error: BaseException) -> None:
        super().__init__(f"internal error in the machine's {where}: {type(error).__name__}: {error}")
        self.error = error


class Driver:
    """One machine, its pace and its records (see the module docstring)."""

    def __init__(
        self,
        machine: MachineLike,
        *,
        vehicle: int,
        t0_s: float,
        control_period_s: float,
        limits: VehicleLimits,
        emit: Callable[[dict[str, Any]], None],
    ) -> None:
        if not control_period_s > 0.0:
            raise ValueError(f"control_period_s must be > 0, got {control_period_s}")
        self.machine = machine
        self.vehicle = vehicle
        self.t0_s = t0_s
        self.control_period_s = control_period_s
        self.limits = limits
        self._emit = emit
        self.rejected = 0  # observations with a non-finite number, never shown to the machine
        self._pacer = Pacer(control_period_s)
        self.setpoint: Setpoint | None = None
        self.final: Assigned | Failed | None = None
        self.steps = 0

    @property
    def done(self) -> bool:
        return self.machine.done

    def feed(self, item: OwnState | Contacts) -> None:
        """A navigation fix or a radar scan, as the aircraft's sensors gave it."""
        clean = self._finite(item)
        if clean is None:
            return
        try:
            self.machine.observe(clean)
        except Exception as exc:
            raise CoreFailure("observe", exc) from exc

    def _finite(self, item: OwnState | Contacts) -> OwnState | Contacts | None:
        """The observation with only finite numbers in it, or None (counted in ``rejected``).

        A sum is finite only if every term is (NaN and infinities propagate), so the usual
        case costs one sum; only a sum that is not finite is looked at term by term.
        """
        if isinstance(item, OwnState):
            total = item.t_s + item.x_m + item.y_m + item.heading_rad + item.speed_m_s
            if item.course_rad is not None:
                total += item.course_rad
            if math.isfinite(total) or self._each_finite(item):
                return item
            self.rejected += 1
            return None
        if math.isfinite(item.t_s + sum(item.dx_m) + sum(item.dy_m)):
            return item
        if not math.isfinite(item.t_s):
            self.rejected += 1
            return None
        finite = [math.isfinite(dx) and math.isfinite(dy) for dx, dy in zip(item.dx_m, item.dy_m)]
        self.rejected += finite.count(False)
        keep = [k for k, ok in enumerate(finite) if ok]
        return Contacts(item.t_s, tuple(item.dx_m[k] for k in keep), tuple(item.dy_m[k] for k in keep))

    @staticmethod
    def _each_finite(own: OwnState) -> bool:
        """Term by term, for a sum that overflowed (huge but finite numbers)."""
        numbers = (own.t_s, own.x_m, own.y_m, own.heading_rad, own.speed_m_s)
        return all(math.isfinite(v) for v in numbers) and (own.course_rad is None or math.isfinite(own.course_rad))

    def tick(self, now_s: float) -> Setpoint | None:
        """Step the machine if a control period has passed; return its new setpoint, if any."""
        if not self._pacer.due(now_s):
            return None
        try:
            outputs = self.machine.step(now_s)
        except Exception as exc:
            raise CoreFailure("step", exc) from exc
        self.steps += 1
        setpoint = None
        for output in outputs:
            if isinstance(output, Setpoint):
                self._check(output)
                setpoint = output
                continue
            if isinstance(output, (Assigned, Failed)):
                self.final = output
            self._emit(machine_record(output, self.vehicle, self.t0_s))
        if setpoint is not None:
            self.setpoint = setpoint
        return setpoint

    def _check(self, setpoint: Setpoint) -> None:
        """A setpoint outside the envelope is a bug in the core: no shell may send it."""
        v = self.limits
        speed, yaw_rate = setpoint.speed_m_s, setpoint.yaw_rate_rad_s
        inside = (
            math.isfinite(speed) and math.isfinite(yaw_rate)
            and max(v.min_speed_m_s, 0.0) - ENVELOPE_TOLERANCE <= speed <= v.max_speed_m_s + ENVELOPE_TOLERANCE
            and abs(yaw_rate) <= v.max_yaw_rate_rad_s + ENVELOPE_TOLERANCE
        )
        if not inside:
            raise CoreFailure("step", ValueError(f"setpoint outside the envelope: {speed} m/s, {yaw_rate} rad/s"))

    def mute(self) -> None:
        """No more records: a new run (a re-trigger) speaks for this aircraft from now on."""
        self._emit = _discard

    def reset_pace(self) -> None:
        """The next tick steps at once (after the link came back, say)."""
        self._pacer.reset()


def _discard(rec: dict[str, Any]) -> None:
    pass


class Pacer:
    """Decides when a periodic action is due, on the aircraft's own clock.

    Ticks are driven by arriving telemetry, so the period holds in simulated time at any
    speed-up. After a gap (link loss) it restarts from the present instead of bursting.
    """

    def __init__(self, period_s: float, tolerance_s: float | None = None) -> None:
        if period_s <= 0.0:
            raise ValueError("period_s must be positive")
        self.period_s = period_s
        # Telemetry stamped a millisecond early must not cost a whole period.
        self._tolerance_s = min(0.2 * period_s, 0.02) if tolerance_s is None else tolerance_s
        self._next_s: float | None = None

    def due(self, now_s: float) -> bool:
        if self._next_s is None or now_s >= self._next_s - self._tolerance_s:
            if self._next_s is None or now_s - self._next_s > self.period_s:
                self._next_s = now_s + self.period_s
            else:
                self._next_s += self.period_s
            return True
        return False

    def reset(self) -> None:
        self._next_s = None
