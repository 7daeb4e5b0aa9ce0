"""``summary.json``: what a run achieved, read from its records alone.

The lockstep harness and the ``--sitl`` demo both summarise their ``events.jsonl`` records
(``ata_companion.records``) here, so the two modes are judged by the very same rules.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ata_companion.core import plan
from ata_companion.core.allocation import allocate
from ata_companion.core.config import MissionSpec
from ata_companion.mission import Mission

__all__ = ["latest_run", "min_iterations", "phase_times", "summarise"]


def summarise(
    mission: Mission,
    records: Iterable[Mapping[str, Any]],
    *,
    vehicles: int,
    seed: int,
    world: Mapping[str, Any],
    t_end_s: float,
    wall_s: float,
    mode: str = "lockstep",
    stopped: str | None = None,
    lost: Sequence[Mapping[str, Any]] = (),
) -> dict[str, Any]:
    """The summary of a run of ``vehicles`` aircraft (system ids 1..N).

    ``lost`` lists the aircraft the world took (``vehicle``, ``t_s``, ``time_s`` on the
    trigger's clock, ``phase``); the run is
    judged on the others, against ``expected`` = L(n_alive, k). ``outcome`` is:

    - "allocated" only when every aircraft still flying committed in the same iteration and
      none of them reported a member of its subtask lost;
    - "degraded" when one did (``short`` says which subtasks), or when an aircraft was lost
      after the fleet had decided, on the flight whose decisions it kept (a retry after the
      loss counted the fleet without it): the allocation is then one the fleet cannot mend
      without a re-trigger. A loss no other aircraft saw (``unseen_losses``: the only member of its
      subtask, say) is still no secret: its ground station lost its link and its last
      STATUSTEXT said what it was assigned;
    - "degraded" too when an aircraft never took control (its agent's ``failed`` record has no
      iteration and it has no ``engaged`` record: the autopilot refused GUIDED, say)
      and all the others allocated L(n_alive, k) without it (``not_engaged`` lists it): the
      fleet did right by the aircraft that flew, but the mission is short of one;
    - "failed" otherwise (some failed, some never decided, a split between iterations), with
      the reason, so a broken consensus can never pass for an allocation.

    An aircraft its autopilot or pilot took back (``released``: the mode left GUIDED/OFFBOARD,
    a failsafe say) before it committed, and never gave back (``resumed``), is listed in
    ``released`` and named first in the reason: its machine flew on in its head only, so what
    the fleet concluded after that is not what flew. An allocation is then "degraded", never
    "allocated"; a failure says the release came first (otherwise it would read as the
    algorithm's own "no equal spacing").

    ``silent_wrong`` is the one result that must never happen: "allocated" with an
    allocation other than ``expected``. ``stopped`` names why a run ended early (a user's
    Ctrl-C); it becomes the reason. ``world`` says what the simulated world did.

    After a re-trigger (a later ``trigger`` record) only each aircraft's newest run counts.
    ``phases`` is ``phase_times`` of those records: when each curve's phases began.
    """
    spec = mission.spec
    records = latest_run(records)
    gone = {int(rec["vehicle"]) for rec in lost}
    started_s = max((rec["t0_s"] for rec in records if rec.get("event") == "trigger"), default=None)
    not_engaged = _not_engaged(records, gone)
    released = _released_before_commit(records, gone)
    flying = vehicles - len(gone) - len(not_engaged)
    assigned: dict[int, Mapping[str, Any]] = {}
    failed: dict[int, Mapping[str, Any]] = {}
    dropped_out: dict[int, Mapping[str, Any]] = {}  # its agent failed after the assignment (an error, a closed link)
    on_station: dict[int, float | None] = {}
    short: dict[str, int] = {}
    abstentions = 0
    for rec in records:
        kind, vehicle = rec.get("event"), rec.get("vehicle")
        if vehicle in gone or vehicle in not_engaged:
            continue
        if kind == "member_lost":
            subtask = str(rec.get("subtask_id"))
            short[subtask] = max(short.get(subtask, 0), int(rec.get("missing") or 1))
        elif kind == "assigned":
            assigned.setdefault(vehicle, rec)
        elif kind == "failed" and vehicle in assigned:
            dropped_out.setdefault(vehicle, rec)
        elif kind == "failed":
            failed.setdefault(vehicle, rec)
        elif kind == "decision" and rec.get("abstained"):
            abstentions += 1
        elif kind == "phase" and rec.get("new") == "on_station":
            on_station[vehicle] = rec.get("t_s")
    expected = allocate(flying, spec.subtasks).as_dict() if flying > 0 else {s.id: 0 for s in spec.subtasks}
    allocation = {subtask_id: 0 for subtask_id in expected}
    unassigned = 0
    for rec in assigned.values():
        if rec.get("subtask_id") is None:
            unassigned += 1
        else:
            allocation[rec["subtask_id"]] += 1
    committed_in = {rec.get("iteration") for rec in assigned.values()}
    iterations = [i for i in committed_in | {rec.get("iteration") for rec in failed.values()} if i is not None]
    # A loss after the aircraft had decided, on the flight whose decisions the fleet kept: an
    # earlier flight's decision was undone by the retry, which counted the fleet without it.
    kept_iteration = min((i for i in committed_in if i is not None), default=0)
    late_losses = [
        rec for rec in lost
        if (started_s is None or rec.get("time_s") is None or rec["time_s"] >= started_s)  # lost in this run
        and _had_decided(records, int(rec["vehicle"]), rec.get("t_s"), kept_iteration)
    ]
    unseen = [dict(rec) for rec in late_losses] if late_losses and not short else []
    if (short or late_losses) and stopped is None:
        outcome, reason = "degraded", _degraded_reason(short, late_losses)
    elif len(assigned) == flying and flying > 0 and len(committed_in) == 1 and not_engaged:
        never = ", ".join(f"aircraft {v} ({rec.get('reason')})" for v, rec in sorted(not_engaged.items()))
        if allocation == expected:
            outcome, reason = "degraded", f"never took control: {never}; the other {flying} allocated without it"
        else:
            outcome, reason = "failed", f"never took control: {never}; the other {flying} did not allocate L({flying}, k)"
    elif len(assigned) == flying and flying > 0 and len(committed_in) == 1:
        outcome, reason = "allocated", None
    else:
        outcome, reason = "failed", _failure_reason(flying, assigned, failed, committed_in, stopped)
    if dropped_out and stopped is None and outcome == "allocated":
        outcome = "degraded"
        reason = "stopped flying its subtask after the assignment: " + ", ".join(
            f"aircraft {v} ({rec.get('reason')})" for v, rec in sorted(dropped_out.items()))
    if released and stopped is None:
        taken = ", ".join(f"aircraft {v} ({rec.get('mode')} at {rec.get('t_s')} s)" for v, rec in sorted(released.items()))
        outcome = "degraded" if outcome == "allocated" else outcome
        reason = f"released by its autopilot or pilot before it committed: {taken}" + (f"; then {reason}" if reason else "")
    allocated = outcome == "allocated"
    station_times = list(on_station.values())
    all_on_station = allocated and len(on_station) == flying and None not in station_times
    return {
        "mission": spec.name,
        "mode": mode,
        "vehicles": vehicles,
        "seed": seed,
        **world,
        "lost": [dict(rec) for rec in lost],
        "n_alive": flying,
        "not_engaged": [{"vehicle": v, "reason": rec.get("reason")} for v, rec in sorted(not_engaged.items())],
        "released": [{"vehicle": v, "t_s": rec.get("t_s"), "mode": rec.get("mode")} for v, rec in sorted(released.items())],
        "outcome": outcome,
        "reason": reason,
        "allocation": allocation,
        "unassigned": unassigned,
        "expected": expected,
        "correct": allocated and allocation == expected,
        "silent_wrong": allocated and allocation != expected,
        "short": short,
        "unseen_losses": unseen,
        "iterations": (max(iterations) + 1) if iterations else 0,
        "min_iterations": min_iterations(spec, vehicles),
        "abstentions": abstentions,
        "t_allocated_s": max(rec["t_s"] for rec in assigned.values()) if allocated else None,
        "t_on_station_s": max(station_times) if all_on_station else None,
        "t_end_s": t_end_s,
        "bound_s": plan.paper_bound_s(spec),
        "wall_s": round(wall_s, 3),
        "phases": phase_times(records),
    }


def phase_times(records: Iterable[Mapping[str, Any]]) -> list[dict[str, float]]:
    """Per iteration (list index = curve k), when the first aircraft entered each phase (t_s).

    The first entry, not each aircraft's, because a phase's duration for the fleet is what a
    campaign compares across runs (``ata-companion campaign``'s phase plot): the time from the
    first aircraft entering a phase to the first entering the next. Every aircraft counts,
    a lost one too (it did fly the phase). Phases in the order they were first entered.
    """
    first: dict[int, dict[str, float]] = {}
    for rec in records:
        if rec.get("event") != "phase" or rec.get("iteration") is None or rec.get("t_s") is None:
            continue
        entered = first.setdefault(int(rec["iteration"]), {})
        phase, t_s = str(rec.get("new")), float(rec["t_s"])
        if phase not in entered or t_s < entered[phase]:
            entered[phase] = t_s
    return [dict(sorted(first.get(k, {}).items(), key=lambda item: item[1])) for k in range(max(first, default=-1) + 1)]


def _had_decided(records: Iterable[Mapping[str, Any]], vehicle: int, t_s: float | None, iteration: int) -> bool:
    """Had ``vehicle`` decided on a subtask (or committed) by ``t_s``, on curve ``iteration`` or later?"""
    for rec in records:
        if rec.get("vehicle") != vehicle or (t_s is not None and (rec.get("t_s") or 0.0) > t_s):
            continue
        if (rec.get("iteration") or 0) < iteration:
            continue
        if rec.get("event") == "assigned" or (rec.get("event") == "decision" and not rec.get("abstained")):
            return True
    return False


def _not_engaged(records: Sequence[Mapping[str, Any]], gone: set[int]) -> dict[int, Mapping[str, Any]]:
    """Aircraft whose agent failed before it ever took control: the fleet flew without them.

    Their ``failed`` record has no iteration (the machine never flew a curve for them) and they
    have no ``engaged`` record in the run; an internal error is never one of these (it stays
    a failure, whatever the phase).
    """
    engaged = {rec.get("vehicle") for rec in records if rec.get("event") == "engaged"}
    never: dict[int, Mapping[str, Any]] = {}
    for rec in records:
        vehicle = rec.get("vehicle")
        if (rec.get("event") == "failed" and rec.get("iteration") is None and vehicle not in engaged
                and vehicle not in gone and not str(rec.get("reason", "")).startswith("internal error")):
            never.setdefault(int(vehicle), rec)
    return never


def _released_before_commit(records: Sequence[Mapping[str, Any]], gone: set[int]) -> dict[int, Mapping[str, Any]]:
    """Aircraft released (``released``) before their ``assigned``/``failed`` record and not ``resumed`` since."""
    open_releases: dict[int, Mapping[str, Any]] = {}
    final: set[int] = set()
    for rec in records:
        kind, vehicle = rec.get("event"), rec.get("vehicle")
        if vehicle is None or vehicle in gone or vehicle in final:
            continue
        if kind == "released":
            open_releases.setdefault(int(vehicle), rec)
        elif kind == "resumed":
            open_releases.pop(int(vehicle), None)
        elif kind in ("assigned", "failed"):
            final.add(int(vehicle))
    return open_releases


def _degraded_reason(short: Mapping[str, int], late_losses: Sequence[Mapping[str, Any]]) -> str:
    if short:
        return "members lost: " + ", ".join(f"{k} short of {v}" for k, v in sorted(short.items()))
    lost = ", ".join(f"aircraft {rec['vehicle']} in {rec.get('phase')}" for rec in late_losses)
    return f"lost after the fleet decided, seen by no other aircraft (only by its ground station): {lost}"


def latest_run(records: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """Each aircraft's records from its last ``trigger`` record on (all of them if none)."""
    records = list(records)
    last_trigger: dict[Any, int] = {}
    for k, rec in enumerate(records):
        if rec.get("event") == "trigger":
            last_trigger[rec.get("vehicle")] = k
    return [rec for k, rec in enumerate(records) if k >= last_trigger.get(rec.get("vehicle"), 0)]


def _failure_reason(
    vehicles: int,
    assigned: Mapping[int, Mapping[str, Any]],
    failed: Mapping[int, Mapping[str, Any]],
    committed_in: set[Any],
    stopped: str | None,
) -> str:
    if stopped is not None:
        return f"{stopped}: {len(assigned)} of {vehicles} committed"
    if failed and len(failed) == vehicles:
        return sorted(str(rec.get("reason")) for rec in failed.values())[0]
    if assigned and failed:
        return f"consensus split: {len(assigned)} committed, {len(failed)} failed"
    if len(committed_in) > 1:
        return f"consensus split: commitments in iterations {sorted(committed_in)}"
    if failed:
        return f"{len(failed)} of {vehicles} failed: {sorted(str(rec.get('reason')) for rec in failed.values())[0]}"
    return f"time limit: {len(assigned)} of {vehicles} committed"


def min_iterations(spec: MissionSpec, vehicles: int) -> int:
    """How many curves the schedule needs at the least: the first one short enough for n."""
    limit = spec.ata.spacing_limit_fraction * spec.sensors.radar_range_m
    lengths = plan.schedule_m(spec)
    return next((k + 1 for k, length in enumerate(lengths) if length / vehicles <= limit), len(lengths) + 1)
