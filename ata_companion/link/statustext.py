"""The operator's view of one aircraft: short STATUSTEXT lines through its autopilot.

ArduPilot and PX4 forward a companion's STATUSTEXT to the ground station, so a pilot watching
QGroundControl or MAVProxy sees every aircraft's progress without any link between aircraft.
Every line starts with ``ATA <system id>`` (docs/wire.md has the forms a tool may parse) and
fits MAVLink's 50 characters. Lines are rate-limited (``MIN_INTERVAL_S`` apart): a burst is
queued, and if the queue overflows the oldest of its least severe lines goes first; a warning
or an error only once the queue holds nothing else and twice its size. The agent ``flush``es
the queue as it exits: its last lines (failed, handed back) come in a burst at its end, and
queued behind the rate limit they were never sent.

Sans-I/O: ``say`` queues a line, ``due(now_s)`` hands out the messages to send now.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from ata_companion.link.codec import MAVLinkMessage, mavlink

__all__ = ["MAX_TEXT", "StatusText", "status_lines"]

MAX_TEXT = 50
"""STATUSTEXT.text is 50 bytes; longer lines are cut."""

MIN_INTERVAL_S = 0.5
MAX_QUEUE = 12

INFO = mavlink.MAV_SEVERITY_INFO
NOTICE = mavlink.MAV_SEVERITY_NOTICE
WARNING = mavlink.MAV_SEVERITY_WARNING
ERROR = mavlink.MAV_SEVERITY_ERROR


@dataclass(frozen=True, slots=True)
class _Line:
    severity: int
    text: str


class StatusText:
    """A rate-limited queue of STATUSTEXT lines (see the module docstring)."""

    def __init__(self, min_interval_s: float = MIN_INTERVAL_S, max_queue: int = MAX_QUEUE) -> None:
        self.min_interval_s = min_interval_s
        self.max_queue = max_queue
        self._queue: deque[_Line] = deque()
        self._last_s: float | None = None
        self.dropped = 0

    def say(self, severity: int, text: str) -> None:
        self._queue.append(_Line(severity, text[:MAX_TEXT]))
        while len(self._queue) > self.max_queue and self._drop_one():
            pass

    def due(self, now_s: float) -> list[MAVLinkMessage]:
        """At most one message, once ``min_interval_s`` has passed since the last."""
        if not self._queue or (self._last_s is not None and now_s - self._last_s < self.min_interval_s):
            return []
        self._last_s = now_s
        line = self._queue.popleft()
        return [mavlink.MAVLink_statustext_message(line.severity, line.text.encode("ascii", "replace"))]

    def flush(self) -> list[MAVLinkMessage]:
        """Every queued line at once (the agent's exit: there is no later)."""
        lines, self._queue = list(self._queue), deque()
        return [mavlink.MAVLink_statustext_message(line.severity, line.text.encode("ascii", "replace")) for line in lines]

    def _drop_one(self) -> bool:
        """Drop the oldest of the least severe lines; False if it keeps them all (warnings and
        errors only, up to twice the queue)."""
        least = max(line.severity for line in self._queue)  # higher numbers are less severe
        if least <= WARNING and len(self._queue) <= 2 * self.max_queue:
            return False
        for k, line in enumerate(self._queue):
            if line.severity == least:
                del self._queue[k]
                break
        self.dropped += 1
        return True


def status_lines(system_id: int | None, rec: dict) -> list[tuple[int, str]]:
    """The operator's lines for one record (``ata_companion.records``), if it deserves any."""
    who = f"ATA {system_id if system_id is not None else '?'}"
    kind = rec.get("event")
    if kind == "phase":
        return [(INFO, f"{who} k{rec['iteration']} {rec['new']}")]
    if kind == "decision":
        if rec["abstained"]:
            return [(INFO, f"{who} k{rec['iteration']} abstain: {rec['reason']}")]
        return [(INFO, f"{who} k{rec['iteration']} n={rec['n_estimate']} slot {rec['index_on_curve']} {rec['subtask_id']}")]
    if kind == "assigned":
        return [(NOTICE, f"{who} assigned {rec['subtask_id']} {rec['rank'] + 1}/{rec['members']}")]
    if kind == "failed":
        return [(ERROR, f"{who} FAILED: {rec['reason']}")]
    if kind == "member_lost":
        return [(WARNING, f"{who} member lost: {rec['subtask_id']} short {rec['missing']}")]
    if kind in ("released", "handed_back"):
        return [(WARNING, f"{who} {kind.replace('_', ' ')} ({rec['mode']})")]
    return []
