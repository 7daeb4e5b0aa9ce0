"""How a run is judged from its records alone: an aircraft that never took control."""

from __future__ import annotations

from typing import Any

from ata_companion import lockstep
from ata_companion.core.allocation import allocate
from ata_companion.mission import Mission
from ata_companion.records import record
from ata_companion.summary import summarise


def _judged(mission: Mission, records: list[dict[str, Any]], vehicles: int) -> dict[str, Any]:
    return summarise(mission, records, vehicles=vehicles, seed=1, world={}, t_end_s=600.0, wall_s=0.0, mode="sitl")


def _three_allocated(mission: Mission) -> list[dict[str, Any]]:
    run = lockstep.simulate(mission, 3, 1)
    assert run.summary["outcome"] == "allocated" and run.summary["correct"], run.summary
    return list(run.events)


def test_an_aircraft_that_never_took_control_leaves_the_others_allocation_degraded_not_failed(tiny: Mission) -> None:
    # Its autopilot refused GUIDED for the whole retry window: the agent handed back and wrote
    # `failed` with no iteration. The other three flew without it and allocated L(3).
    refused = record("failed", 4, 0.5, 0.0, iteration=None, reason="could not take control: MAV_CMD_DO_SET_MODE denied")
    summary = _judged(tiny, [*_three_allocated(tiny), refused], vehicles=4)
    assert summary["outcome"] == "degraded", summary
    assert summary["reason"].startswith("never took control: aircraft 4 (could not take control"), summary["reason"]
    assert summary["not_engaged"] == [{"vehicle": 4, "reason": refused["reason"]}]
    assert summary["n_alive"] == 3 and summary["expected"] == allocate(3, tiny.spec.subtasks).as_dict()
    assert summary["allocation"] == summary["expected"]
    assert not summary["correct"] and not summary["silent_wrong"]


def test_an_internal_error_before_the_first_curve_is_still_a_failure(tiny: Mission) -> None:
    crashed = record("failed", 4, 0.5, 0.0, iteration=None, reason="internal error: ZeroDivisionError: float division by zero")
    summary = _judged(tiny, [*_three_allocated(tiny), crashed], vehicles=4)
    assert summary["outcome"] == "failed" and summary["not_engaged"] == [], summary
    assert summary["reason"].startswith("consensus split"), summary["reason"]


def test_an_aircraft_that_engaged_is_judged_with_the_fleet(tiny: Mission) -> None:
    # It took control and then failed outside the machine's iterations: not a non-starter.
    engaged = record("engaged", 4, 0.2, 0.0, mode="GUIDED")
    failed = record("failed", 4, 0.5, 0.0, iteration=None, reason="lost GUIDED")
    summary = _judged(tiny, [*_three_allocated(tiny), engaged, failed], vehicles=4)
    assert summary["outcome"] == "failed" and summary["not_engaged"] == [], summary


def test_an_aircraft_released_before_it_committed_is_named_and_no_allocation_passes(tiny: Mission) -> None:
    """A failsafe (PX4 offboard loss) took the aircraft back: what the fleet concluded after that is not what flew."""
    records = _three_allocated(tiny)
    first_phase = next(r for r in records if r["event"] == "phase" and r["vehicle"] == 2)
    release = record("released", 2, first_phase["time_s"] + 5.0, first_phase["time_s"] - first_phase["t_s"], mode="AUTO_LOITER")
    summary = _judged(tiny, _in_time_order(records, release), vehicles=3)
    assert summary["outcome"] == "degraded" and not summary["correct"], summary
    assert summary["reason"].startswith("released by its autopilot or pilot before it committed: aircraft 2 (AUTO_LOITER at"), summary
    assert summary["released"] == [{"vehicle": 2, "t_s": release["t_s"], "mode": "AUTO_LOITER"}]
    resumed = record("resumed", 2, release["time_s"] + 1.0, first_phase["time_s"] - first_phase["t_s"], mode="GUIDED")
    given_back = _judged(tiny, _in_time_order(records, release, resumed), vehicles=3)
    assert given_back["outcome"] == "allocated" and given_back["released"] == []
    after = _judged(tiny, _in_time_order(records, record("released", 2, 1e10, 0.0, mode="RTL")), vehicles=3)  # after it committed
    assert after["outcome"] == "allocated" and after["released"] == []


def _in_time_order(records: list[dict[str, Any]], *more: dict[str, Any]) -> list[dict[str, Any]]:
    """As the shells write them: in time order (the demo merges its agents' files so)."""
    return sorted([*records, *more], key=lambda r: r.get("time_s") or 0.0)


def test_a_loss_after_a_decision_the_fleet_then_retried_is_not_held_against_its_recount(tiny: Mission) -> None:
    """Aircraft 4 decided on the first curve and was lost in its check; the check failed, the
    fleet flew a second curve and its three allocated L(3) there. Their count no longer held
    aircraft 4, so nothing is short (n = 64, lost@check seed 11 read `degraded` on that)."""
    survivors = _three_allocated(tiny)
    first = next(r for r in survivors if r["event"] == "decision")
    t0_s = first["time_s"] - first["t_s"]
    decided = record("decision", 4, first["time_s"], t0_s, iteration=0, abstained=False, reason="n = 4.0",
                     n_estimate=4, n_estimate_raw=4.0, index_on_curve=3, subtask_id=None, curve_too_long=False)
    lost = [{"vehicle": 4, "t_s": first["t_s"] + 5.0, "time_s": first["time_s"] + 5.0, "phase": "check_grown"}]
    for kept_iteration, outcome in ((1, "allocated"), (0, "degraded")):
        records = [dict(r, iteration=kept_iteration) if r["event"] == "assigned" else r for r in survivors]
        summary = summarise(tiny, [*records, decided], vehicles=4, seed=1, world={}, t_end_s=600.0, wall_s=0.0,
                            mode="sitl", lost=lost)
        assert summary["outcome"] == outcome, summary
        assert summary["expected"] == allocate(3, tiny.spec.subtasks).as_dict() == summary["allocation"]
        assert summary["unseen_losses"] == ([] if outcome == "allocated" else lost), summary
        assert not summary["silent_wrong"]


def test_an_agent_that_fails_after_its_assignment_leaves_the_run_degraded(tiny: Mission) -> None:
    """An internal error or a closed link on station: the agent handed its aircraft back and the
    subtask is one short; the run read `allocated` (and the demo exited 0)."""
    records = _three_allocated(tiny)
    assigned = next(rec for rec in records if rec["event"] == "assigned")
    crashed = record("failed", assigned["vehicle"], assigned["t_s"] + 30.0, 0.0, iteration=None,
                     reason="internal error: ZeroDivisionError: injected")
    summary = _judged(tiny, [*records, crashed], vehicles=3)
    assert summary["outcome"] == "degraded" and not summary["correct"], summary
    assert summary["reason"].startswith(f"stopped flying its subtask after the assignment: aircraft {assigned['vehicle']}")
    assert _judged(tiny, records, vehicles=3)["outcome"] == "allocated"
