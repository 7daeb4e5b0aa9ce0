"""The agents' event files, followed while they fly and merged into the fleet's record.

Each agent appends records (``ata_companion.records``: the format every shell writes) as
JSON lines. ``FleetRecord`` follows the fleet's state from them and merges them, sorted by
mission time, into the run's ``events.jsonl``, which ``ata_companion.summary`` reads exactly
as it reads a lockstep run's. No translation: a ``--sitl`` report and a ``simulate`` report
are the same records.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from datetime import datetime
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ata_companion.lockstep import loss_watched_until_s

__all__ = ["EventFile", "FleetRecord", "agent_log_phase_walls"]

_DONE = ("on_station", "failed")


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


@dataclass(slots=True)
class _Aircraft:
    records: list[dict[str, Any]] = field(default_factory=list)
    phase: str = "waiting"
    iteration: int = 0
    final: dict[str, Any] | None = None
    started: bool = False
    waiting_trigger: bool = False
    plans_ready: bool = False  # its agent finished preparing its curve plans (or gave up on them)
    t0_gps_s: float | None = None
    silent_since_s: float | None = None  # GPS time of its agent's link_lost, until link_restored
    silent: bool = False
    watch_from_s: float | None = None  # GPS time its station watch begins (its ``assigned`` record)


class FleetRecord:
    """Everything the agents have reported so far, by system id (1..N).

    ``lost_vehicle``: the aircraft a ``lost@PHASE`` fault takes out of the world (its system
    id, from the same world the simulator builds), ``lost_phases`` the phases it is lost in.
    The run then ends as the lockstep harness's does (``lockstep.loss_watched_until_s``): the
    loss has come (its autopilot went silent, and it will never reach station) and the
    survivors have had ``MEMBER_WATCH_S`` to see it, counted from the loss and from when their
    station watches begin; or it reached its end before a loss that can no longer come. Any other
    aircraft that goes silent (a lossy link) is waited for.
    """

    def __init__(self, vehicles: int, lost_vehicle: int | None = None, lost_phases: tuple[str, ...] = ()) -> None:
        self.vehicles = vehicles
        self.lost_vehicle = lost_vehicle
        self.lost_phases = lost_phases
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
        elif kind in ("plans_prepared", "plans_not_prepared"):
            aircraft.plans_ready = True
        elif kind == "trigger":
            aircraft.t0_gps_s = record.get("t0_s")
        elif kind == "link_lost":
            aircraft.silent, aircraft.silent_since_s = True, record.get("time_s")
        elif kind == "link_restored":
            aircraft.silent, aircraft.silent_since_s = False, None
        elif kind == "phase":
            aircraft.phase = str(record.get("new"))
            aircraft.iteration = int(record.get("iteration") or 0)
        elif kind == "check" and record.get("next_length_m") is not None:
            self.next_lengths[int(record.get("iteration") or 0) + 1] = float(record["next_length_m"])
        elif kind in ("assigned", "failed") and aircraft.final is None:
            aircraft.final = record
            aircraft.watch_from_s = record.get("watch_from_s")
            if kind == "failed":
                aircraft.phase = "failed"  # also when the shell failed, which the machine never says

    def exited(self, system_id: int) -> None:
        """Its agent's process ended during the flight (killed, out of memory, a crash): it
        reports nothing more, so the fleet does not wait for it (its last phase is kept as a
        failure: the demo's exit status says so)."""
        aircraft = self._aircraft[system_id]
        if aircraft.phase != "on_station":
            aircraft.phase = "failed"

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

    def all_done(self, now_gps_s: float | None = None) -> bool:
        """Every aircraft on station or failed (the machine's ``done``); with a loss, see the class."""
        survivors = [a for sysid, a in self._aircraft.items() if sysid != self.lost_vehicle]
        if not all(a.phase in _DONE for a in survivors):
            return False
        if self.lost_vehicle is None:
            return True
        lost = self._aircraft[self.lost_vehicle]
        if not lost.silent:
            return lost.phase in _DONE and "on_station" not in self.lost_phases
        if now_gps_s is None:
            return False
        watch_from_s = [a.watch_from_s for a in survivors if a.watch_from_s is not None]
        return now_gps_s >= loss_watched_until_s(lost.silent_since_s, watch_from_s)

    def lags(self, sim_at_wall: Callable[[float], float | None],
             logged_wall_s: dict[int, list[float]]) -> list[tuple[str, float]]:
        """Per phase change: the simulator's clock when the agent logged it, minus its time.

        How far behind the simulator each agent was running when it decided (both in GPS
        seconds: ``sim_at_wall`` maps a wall stamp to the simulator's GPS time): every machine
        switches phase at common GPS instants, so this samples all of them at every switch.
        ``logged_wall_s`` holds each agent's phase log lines' wall stamps (``agent_log_phase_walls``).
        Returns ("old->new", lag_s) pairs.
        """
        out = []
        for sysid, aircraft in self._aircraft.items():
            phases = [r for r in aircraft.records if r.get("event") == "phase" and r.get("time_s") is not None]
            for record, wall_s in zip(phases, logged_wall_s.get(sysid, ())):
                sim_s = sim_at_wall(wall_s)
                if sim_s is not None:
                    out.append((f"{record.get('old')}->{record.get('new')}", sim_s - record["time_s"]))
        return out

    # -- what the report and the summary need ----------------------------------------------

    def events(self) -> list[dict[str, Any]]:
        """Every agent's records, merged in mission time (records before t0 first)."""
        merged = [record for aircraft in self._aircraft.values() for record in aircraft.records]
        return sorted(merged, key=lambda r: (r.get("t_s") is not None, r.get("t_s") or 0.0, r.get("vehicle") or 0))
