"""The one record format of ``events.jsonl``: what every shell writes, field for field.

A record is a flat JSON object. Every record has ``event`` (its kind), ``vehicle`` (the
aircraft's MAVLink system id, 1..N), ``t_s`` (seconds since the trigger's start time t0 on the
aircraft's clock; null until it knows t0) and ``time_s`` (the aircraft's clock: GPS time in
Unix seconds on an airframe, the simulated clock in the lockstep harness, where t0 = 0; null
until the clock is known). The other fields depend on the kind (``SCHEMA``; docs/events.md
explains each one).

``machine_record`` is the only place that turns the core's outputs into records, and the
agent, the lockstep harness and the ``--sitl`` demo all write through it, so a report, a
summary or a campaign reads any run the same way.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ata_companion.core.types import Assigned, CheckResult, Decision, Failed, MemberLost, Output, PhaseChanged

__all__ = ["COMMON_FIELDS", "SCHEMA", "machine_record", "record", "schema_errors"]

COMMON_FIELDS: dict[str, tuple[type, ...]] = {
    "event": (str,),
    "vehicle": (int, type(None)),  # None only before an agent has heard its autopilot
    "t_s": (float, int, type(None)),
    "time_s": (float, int, type(None)),
}

_NUM = (float, int)
_OPT_NUM = (float, int, type(None))
_OPT_INT = (int, type(None))
_OPT_STR = (str, type(None))

SCHEMA: dict[str, dict[str, tuple[type, ...]]] = {
    # The machine's outputs (core.types), field names as there.
    "phase": {"iteration": (int,), "old": (str,), "new": (str,), "reason": (str,)},
    "decision": {
        "iteration": (int,), "abstained": (bool,), "reason": (str,), "n_estimate": _OPT_INT,
        "n_estimate_raw": _OPT_NUM, "index_on_curve": _OPT_INT, "subtask_id": _OPT_STR, "curve_too_long": (bool,),
    },
    "check": {
        "iteration": (int,), "established": (bool,), "counter": (int,), "reason": (str,), "recheck": (bool,),
        "next_length_m": _OPT_NUM,
    },
    "assigned": {"iteration": (int,), "subtask_id": _OPT_STR, "rank": (int,), "members": (int,), "watch_from_s": _OPT_NUM},
    "failed": {"iteration": _OPT_INT, "reason": (str,)},
    "member_lost": {"iteration": (int,), "subtask_id": _OPT_STR, "missing": (int,)},
    # The agent's own life on an airframe.
    "started": {"mission": (str,)},
    "identified": {"profile": (str,)},
    "unsupported": {"autopilot": (int,), "mav_type": (int,)},
    "autopilot_rebooted": {},
    "plans_prepared": {"curves": (int,), "wall_s": _NUM},
    "plans_not_prepared": {"reason": (str,)},
    "waiting_trigger": {},
    "trigger": {"trigger_id": (int,), "t0_s": _NUM},
    "trigger_ignored": {"reason": (str,)},
    "armed": {},
    "taking_off": {"altitude_m": _NUM},
    "engaged": {"mode": (str,)},
    "released": {"mode": (str,)},
    "resumed": {"mode": (str,)},
    "link_lost": {},
    "link_restored": {},
    "fix_lost": {"seconds": _NUM},
    "fix_restored": {},
    "handed_back": {"mode": (str,)},
    "hand_back_failed": {"mode": (str,), "reason": (str,)},
    "stopped": {"outcome": (str,), "reason": (str,)},
}
"""Every record kind and its fields beyond ``COMMON_FIELDS``, with the JSON types allowed."""

_KIND: dict[type, str] = {
    PhaseChanged: "phase",
    Decision: "decision",
    CheckResult: "check",
    Assigned: "assigned",
    Failed: "failed",
    MemberLost: "member_lost",
}

T_DECIMALS = 3
"""Times are written to the millisecond: the machines step at 10 Hz, radars scan at 10 Hz."""


def record(event: str, vehicle: int | None, time_s: float | None, t0_s: float | None, /, **fields: Any) -> dict[str, Any]:
    """A record of ``event`` (a ``SCHEMA`` kind), stamped with the aircraft's clock and t0."""
    t_s = None if time_s is None or t0_s is None else round(time_s - t0_s, T_DECIMALS)
    clock_s = None if time_s is None else round(time_s, T_DECIMALS)
    out: dict[str, Any] = {"event": event, "vehicle": vehicle, "t_s": t_s, "time_s": clock_s}
    out.update(fields)
    return _json_safe(out)


def machine_record(output: Output, vehicle: int, t0_s: float) -> dict[str, Any]:
    """The record of one machine output (anything but a ``Setpoint``)."""
    kind = _KIND[type(output)]
    fields = dataclasses.asdict(output)  # type: ignore[call-overload]
    time_s = fields.pop("t_s")
    return record(kind, vehicle, time_s, t0_s, **fields)


def schema_errors(rec: Mapping[str, Any]) -> list[str]:
    """What is wrong with a record against ``SCHEMA`` (empty when it is right)."""
    kind = rec.get("event")
    if kind not in SCHEMA:
        return [f"unknown event {kind!r}"]
    expected = COMMON_FIELDS | SCHEMA[kind]
    errors = [f"{kind}: missing {name}" for name in expected if name not in rec]
    errors += [f"{kind}: unexpected {name}" for name in rec if name not in expected]
    for name, types in expected.items():
        if name in rec and not _is(rec[name], types):
            errors.append(f"{kind}.{name}: {rec[name]!r} is not {'/'.join(t.__name__ for t in types)}")
    return errors


def _is(value: Any, types: tuple[type, ...]) -> bool:
    if isinstance(value, bool):
        return bool in types
    return isinstance(value, types)


def _json_safe(rec: dict[str, Any]) -> dict[str, Any]:
    """NaN and infinities are not JSON; they become null."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in rec.items()}
