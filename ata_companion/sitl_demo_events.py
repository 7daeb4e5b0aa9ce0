"""The agents' event files, followed while they fly and folded into the fleet's record.

Each agent appends JSON lines (``ata_companion.agent``) stamped with its autopilot's GPS time.
``FleetRecord`` turns them into what a lockstep run produces: events in the lockstep's shape
(``lockstep._event``: ``vehicle``, ``t_s`` from t0, ``from``/``to``, ``n``, ``subtask``, ...),
and the core's ``Assigned``/``Failed``/``Decision`` values that ``lockstep.summarise`` counts.
So a ``--sitl`` report and a ``simulate`` report read the same.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from datetime import datetime
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ata_companion.core.types import Assigned, Decision, Failed

__all__ = ["EventFile", "FleetRecord", "agent_log_phase_walls", "to_lockstep_event"]


class EventFile:
    """One agent's event file, read incrementally (only whole lines; the file may not exist yet)."""

    def __init__(self, path: Path, system_id: int) -> None:
        self.path = path
        self.system_id = system_id
        self._offset = 0
        self._partial = b""

    def read_new(self) -> list[dict[str, Any]]:
        try:
            with open(self.path, "rb") as handle:
                handle.seek(self._offset)
                data = handle.read()
        except FileNotFoundError:
            return []
        self._offset += len(data)
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()
        records = []
        for line in lines:
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(record, dict):
                records.append(record)
        return records


def agent_log_phase_walls(path: Path) -> list[float]:
    """Wall stamps (``time.time()`` seconds) of an agent log's "phase a -> b" lines, in order.

    The agent logs every phase change as it emits the event, with logging's default stamp
    (local time, milliseconds), so the n-th stamp belongs to the n-th phase event.
    """
    out = []
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return out
    for line in text.splitlines():
        if "] phase " not in line:
            continue
        try:
            out.append(datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp())
        except ValueError:
            continue
    return out


def to_lockstep_event(vehicle: int, record: dict[str, Any], t0_gps_s: float | None) -> dict[str, Any]:
    """One agent record in the lockstep's event shape (other kinds keep their own fields)."""
    t_gps = record.get("t_s")
    t_s = None if t_gps is None or t0_gps_s is None else round(t_gps - t0_gps_s, 3)
    base: dict[str, Any] = {"vehicle": vehicle, "t_s": t_s}
    kind = record.get("event")
    if kind == "phase":
        return base | {"event": "phase", "iteration": record.get("iteration"), "from": record.get("old"),
                       "to": record.get("new"), "reason": record.get("reason")}
    if kind == "decision":
        raw = record.get("n_estimate_raw")
        return base | {"event": "decision", "iteration": record.get("iteration"), "abstained": record.get("abstained"),
                       "reason": record.get("reason"), "n": record.get("n_estimate"),
                       "n_raw": None if raw is None else round(raw, 4), "index": record.get("index_on_curve"),
                       "subtask": record.get("subtask_id"), "curve_too_long": record.get("curve_too_long", False)}
    if kind == "check":
        next_m = record.get("next_length_m")
        return base | {"event": "check", "iteration": record.get("iteration"), "established": record.get("established"),
                       "counter": record.get("counter"), "reason": record.get("reason"),
                       "recheck": record.get("recheck", False), "next_length_m": None if next_m is None else round(next_m, 3)}
    if kind == "assigned":
        return base | {"event": "assigned", "iteration": record.get("iteration"), "subtask": record.get("subtask"),
                       "rank": record.get("rank"), "members": record.get("members")}
    if kind == "failed":
        return base | {"event": "failed", "iteration": record.get("iteration"), "reason": record.get("reason")}
    extra = {k: v for k, v in record.items() if k not in ("event", "system_id", "t_s")}
    return base | {"event": kind} | extra


@dataclass(slots=True)
class _Aircraft:
    records: list[dict[str, Any]] = field(default_factory=list)
    phase: str = "waiting"
    iteration: int = 0
    final: dict[str, Any] | None = None
    started: bool = False
    waiting_trigger: bool = False
    t0_gps_s: float | None = None


class FleetRecord:
    """Everything the agents have reported so far, by system id (1..N)."""

    def __init__(self, vehicles: int) -> None:
        self.vehicles = vehicles
        self._aircraft = {sysid: _Aircraft() for sysid in range(1, vehicles + 1)}
        self.next_lengths: dict[int, float] = {}  # iteration -> its curve length, as the agents chose it

    def add(self, system_id: int, record: dict[str, Any]) -> None:
        aircraft = self._aircraft[system_id]
        aircraft.records.append(record)
        kind = record.get("event")
        if kind == "started":
            aircraft.started = True
        elif kind == "waiting_trigger":
            aircraft.waiting_trigger = True
        elif kind == "trigger":
            aircraft.t0_gps_s = record.get("t0_s")
        elif kind == "phase":
            aircraft.phase = str(record.get("new"))
            aircraft.iteration = int(record.get("iteration") or 0)
        elif kind == "check" and record.get("next_length_m") is not None:
            self.next_lengths[int(record.get("iteration") or 0) + 1] = float(record["next_length_m"])
        elif kind in ("assigned", "failed") and aircraft.final is None:
            aircraft.final = record
            if kind == "failed" and record.get("iteration") is None:
                aircraft.phase = "failed"  # could not take control: the machine never said so

    # -- the fleet's state --------------------------------------------------------------

    def count(self, attribute: str) -> int:
        return sum(1 for a in self._aircraft.values() if getattr(a, attribute))

    def phases(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for aircraft in self._aircraft.values():
            counts[aircraft.phase] = counts.get(aircraft.phase, 0) + 1
        return counts

    def iteration(self) -> int:
        return max((a.iteration for a in self._aircraft.values()), default=0)

    def t0_gps_s(self) -> float | None:
        """The trigger's start time, as the agents accepted it (the same for all)."""
        return next((a.t0_gps_s for a in self._aircraft.values() if a.t0_gps_s is not None), None)

    def all_done(self) -> bool:
        """Every aircraft on station or failed (the machine's ``done``)."""
        return all(a.phase in ("on_station", "failed") for a in self._aircraft.values())

    def t_on_station_gps_s(self) -> float | None:
        """When the last aircraft reached its station, if every one of them did."""
        latest = None
        for aircraft in self._aircraft.values():
            times = [r.get("t_s") for r in aircraft.records if r.get("event") == "phase" and r.get("new") == "on_station"]
            if not times or times[-1] is None:
                return None
            latest = times[-1] if latest is None else max(latest, times[-1])
        return latest

    def lags(self, sim_at_wall: Callable[[float], float | None],
             logged_wall_s: dict[int, list[float]]) -> list[tuple[str, float]]:
        """Per phase change: the simulator's clock when the agent logged it, minus its time.

        How far behind the simulator each agent was running when it decided: every machine
        switches phase at common GPS instants, so this samples all of them at every switch.
        ``logged_wall_s`` holds each agent's phase log lines' wall stamps (``agent_log_phase_walls``).
        Returns ("old->new", lag_s) pairs.
        """
        out = []
        for sysid, aircraft in self._aircraft.items():
            phases = [r for r in aircraft.records if r.get("event") == "phase" and r.get("t_s") is not None]
            for record, wall_s in zip(phases, logged_wall_s.get(sysid, ())):
                sim_s = sim_at_wall(wall_s)
                if sim_s is not None:
                    out.append((f"{record.get('old')}->{record.get('new')}", sim_s - record["t_s"]))
        return out

    # -- what the report and the summary need ----------------------------------------------

    def events(self) -> list[dict[str, Any]]:
        t0 = self.t0_gps_s()
        merged = [
            to_lockstep_event(sysid, record, t0)
            for sysid, aircraft in self._aircraft.items()
            for record in aircraft.records
        ]
        return sorted(merged, key=lambda e: (e["t_s"] is not None, e["t_s"] or 0.0, e["vehicle"]))

    def outcomes(self) -> tuple[dict[int, Assigned], dict[int, Failed], list[Decision]]:
        """The core's values, keyed by vehicle index (sysid - 1), times from t0."""
        t0 = self.t0_gps_s() or 0.0
        assigned: dict[int, Assigned] = {}
        failed: dict[int, Failed] = {}
        decisions: list[Decision] = []
        for sysid, aircraft in self._aircraft.items():
            for record in aircraft.records:
                kind = record.get("event")
                t_s = (record.get("t_s") or t0) - t0
                if kind == "decision":
                    decisions.append(Decision(
                        t_s=t_s, iteration=int(record["iteration"]), abstained=bool(record["abstained"]),
                        reason=str(record.get("reason", "")), n_estimate=record.get("n_estimate"),
                        n_estimate_raw=record.get("n_estimate_raw"), index_on_curve=record.get("index_on_curve"),
                        subtask_id=record.get("subtask_id"),
                    ))
            final = aircraft.final
            if final is None:
                continue
            t_s = (final.get("t_s") or t0) - t0
            iteration = final.get("iteration")
            iteration = aircraft.iteration if iteration is None else int(iteration)
            if final.get("event") == "assigned":
                assigned[sysid - 1] = Assigned(t_s=t_s, iteration=iteration, subtask_id=final.get("subtask"),
                                               rank=int(final.get("rank") or 0), members=int(final.get("members") or 0))
            else:
                failed[sysid - 1] = Failed(t_s=t_s, iteration=iteration, reason=str(final.get("reason", "")))
        return assigned, failed, decisions
