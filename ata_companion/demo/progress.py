"""Live progress of a ``--sitl`` run: one refreshing line, with an ETA from the common plan.

Every window of every iteration is a function of the mission and t0 alone (``core.plan``), so
the demo knows in advance when the current curve's check ends and, if it holds, roughly when
the fleet is on station; dividing by the speed-up achieved gives the wall-clock ETA.
"""

from __future__ import annotations

import math
import sys
import time
from typing import IO

from ata_companion.core import plan
from ata_companion.core.config import MissionSpec

__all__ = ["ProgressLine", "Schedule"]

PHASE_ORDER = ("waiting", "transit", "spacing", "polish", "check_grown", "check_hold", "recheck_grown", "recheck_inner",
               "recheck_hold", "to_subtask", "on_station", "failed")
_SHORT = {"check_grown": "check", "check_hold": "hold", "recheck_grown": "recheck", "recheck_inner": "inner",
          "recheck_hold": "rehold", "to_subtask": "to_task", "on_station": "station"}


class Schedule:
    """The fleet's plan, iteration by iteration, in seconds from t0 (curves built on demand).

    Which curve follows a failed check is only known once the agents say so (a recheck may
    fly the same curve again): until then the shorter one is assumed.
    """

    def __init__(self, spec: MissionSpec) -> None:
        self.spec = spec
        self._plans: list[plan.CurvePlan | None] = []
        self._requested: list[float] = []  # each planned iteration's requested length
        self._lengths: dict[int, float] = {}

    def note_length(self, k: int, length_m: float) -> None:
        """The agents reported iteration k's curve: replan from there if it was assumed otherwise."""
        if self._lengths.get(k) == length_m:
            return
        self._lengths[k] = length_m
        del self._plans[k:]

    def iteration(self, k: int) -> plan.CurvePlan | None:
        while len(self._plans) <= k:
            if self._plans and self._plans[-1] is None:
                return None
            index = len(self._plans)
            if not self._plans:
                length_m, start_s, from_m = self._lengths.get(0, plan.first_length_m(self.spec)), 0.0, None
            else:
                previous = self._plans[-1]
                assert previous is not None
                from_m = self._requested[index - 1]
                length_m = self._lengths.get(index, plan.next_length_m(self.spec, from_m))
                start_s = previous.t_retry_s
            # As the machine plans it: a curve's first flight is optimistic, a second one has the whole window.
            self._plans.append(plan.plan_iteration(self.spec, index, length_m, start_s, from_m, full=from_m == length_m))
            del self._requested[index:]
            self._requested.append(length_m)
        return self._plans[k]

    def check_end_s(self, k: int) -> float | None:
        p = self.iteration(k)
        return None if p is None else p.t_end_s

    def on_station_by_s(self, k: int) -> float | None:
        """If iteration k's check holds: its end plus a transit window to the subtask slots."""
        end = self.check_end_s(k)
        return None if end is None else end + plan.transit_window_s(self.spec)

    def time_limit_s(self) -> float:
        """Every allowed iteration, the flight to station and a margin; never past the bound (6)."""
        bound = plan.paper_bound_s(self.spec)
        return min(bound, plan.longest_run_s(self.spec) + 2.0 * plan.transit_window_s(self.spec) + 600.0)


def _clock(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 60}:{seconds % 60:02d}"


class ProgressLine:
    """A refreshing status line on a TTY; elsewhere one line every ``every_wall_s``."""

    def __init__(self, stream: IO[str] | None = None, every_wall_s: float = 10.0) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every_wall_s = every_wall_s
        self._last_wall_s = -math.inf
        self._width = 0

    def show(self, text: str, *, force: bool = False) -> None:
        now = time.monotonic()
        if self.tty:
            if not force and now - self._last_wall_s < 0.2:
                return
            pad = max(self._width - len(text), 0)
            self.stream.write("\r" + text + " " * pad)
            self._width = len(text)
        else:
            if not force and now - self._last_wall_s < self.every_wall_s:
                return
            self.stream.write(text + "\n")
        self._last_wall_s = now
        self.stream.flush()

    def done(self) -> None:
        if self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0

    @staticmethod
    def format(*, t_s: float | None, speedup: float | None, iteration: int, phases: dict[str, int],
               schedule: Schedule) -> str:
        if t_s is None:
            return "waiting for t0"
        counts = " ".join(f"{_SHORT.get(p, p)}:{phases[p]}" for p in PHASE_ORDER if phases.get(p))
        parts = [f"t={t_s:7.0f} s", f"x{speedup:.1f}" if speedup else "x?", f"iteration {iteration}", counts]
        finished = phases.get("on_station", 0) + phases.get("failed", 0) == sum(phases.values())
        target = None if finished else schedule.on_station_by_s(iteration)
        if target is not None and target < t_s:
            parts.append(f"on station due (planned by ~t={target:.0f} s)")
        elif target is not None:
            eta = f"on station by ~t={target:.0f} s if this check holds"
            if speedup:
                eta += f" (ETA {_clock((target - t_s) / speedup)})"
            parts.append(eta)
        return " | ".join(parts)
