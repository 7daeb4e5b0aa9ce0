"""The state machine, alone and as a fleet in the lockstep harness."""

from __future__ import annotations

import dataclasses

import pytest

from ata_companion import lockstep
from ata_companion.core.machine import TRANSITIONS, AtaMachine, ProtocolError
from ata_companion.core.types import Contacts, Decision, OwnState, PhaseChanged, Setpoint
from ata_companion.mission import Mission, load_mission

MONTEREY = "mission_configs/monterey_bay.yaml"
COPTERS = "mission_configs/copter_square.yaml"


def with_ata(mission: Mission, **changes: object) -> Mission:
    spec = dataclasses.replace(mission.spec, ata=dataclasses.replace(mission.spec.ata, **changes))
    return dataclasses.replace(mission, spec=spec)


def test_no_setpoints_before_t0_and_a_phase_change_at_t0() -> None:
    spec = load_mission(MONTEREY).spec
    machine = AtaMachine(spec, t0_s=100.0)
    machine.observe(OwnState(99.0, 0.0, 0.0, 0.0, 18.0))
    assert machine.step(99.5) == []
    outputs = machine.step(100.0)
    changes = [o for o in outputs if isinstance(o, PhaseChanged)]
    assert [(c.old, c.new) for c in changes] == [("waiting", "transit")]
    setpoints = [o for o in outputs if isinstance(o, Setpoint)]
    assert len(setpoints) == 1
    vehicle = spec.vehicle
    assert vehicle.min_speed_m_s <= setpoints[0].speed_m_s <= vehicle.max_speed_m_s
    assert abs(setpoints[0].yaw_rate_rad_s) <= vehicle.max_yaw_rate_rad_s


def test_transitions_outside_the_table_are_refused() -> None:
    machine = AtaMachine(load_mission(MONTEREY).spec, t0_s=0.0)
    with pytest.raises(ProtocolError):
        machine._transition("on_station", 0.0, "skipping the algorithm")
    assert TRANSITIONS["on_station"] == frozenset() and TRANSITIONS["failed"] == frozenset()


def test_observations_out_of_order_keep_the_newer_fix() -> None:
    machine = AtaMachine(load_mission(MONTEREY).spec, t0_s=0.0)
    machine.observe(OwnState(10.0, 5.0, 5.0, 0.0, 18.0))
    machine.observe(OwnState(9.0, 500.0, 500.0, 0.0, 18.0))
    assert machine._own.t_s == 10.0
    machine.observe(Contacts(10.0, ()))
    with pytest.raises(TypeError):
        machine.observe("not an observation")  # type: ignore[arg-type]


def test_paper_scenario_small_fleet_allocates_on_the_first_curve() -> None:
    mission = with_ata(load_mission(MONTEREY), fleet_size_hint=8)
    run = lockstep.simulate(mission, 8, seed=3)
    summary = run.summary
    assert summary["outcome"] == "allocated", summary
    assert summary["allocation"] == summary["expected"] == {
        "moss_landing_coast": 3, "north_coast": 2, "bay_entrance_west": 2, "monterey_harbor": 1,
    }
    assert summary["iterations"] == 1
    assert summary["t_allocated_s"] <= summary["bound_s"]
    assert summary["t_on_station_s"] > summary["t_allocated_s"]
    phases = {e["to"] for e in run.events if e["event"] == "phase"}
    assert {"transit", "spacing", "polish", "check_grown", "to_subtask", "on_station"} <= phases


def test_counts_and_priorities_with_too_few_copters() -> None:
    run = lockstep.simulate(load_mission(COPTERS), 6, seed=1)
    summary = run.summary
    assert summary["outcome"] == "allocated", summary
    assert summary["allocation"] == {"perimeter_watch": 4, "gate_inspection": 2, "depot_overwatch": 0}
    assert summary["allocation"] == summary["expected"]


def test_a_lone_aircraft_never_decides_and_fails_cleanly() -> None:
    """n = 1 has no neighbours: the run must end in the common 'cannot allocate', not loop."""
    mission = with_ata(load_mission(COPTERS), max_iterations=2)
    run = lockstep.simulate(mission, 1, seed=1)
    summary = run.summary
    assert summary["outcome"] == "failed"
    assert "iteration cap" in summary["reason"]
    decisions = [e for e in run.events if e["event"] == "decision"]
    assert decisions and all(d["abstained"] for d in decisions)


def test_one_abstention_makes_the_whole_fleet_retry(monkeypatch: pytest.MonkeyPatch) -> None:
    """Step 4: the aircraft that stays on Q_k is seen by every decided one on Q'_k."""
    original = AtaMachine._make_decision
    abstainers: list[AtaMachine] = []

    def decide(self: AtaMachine, t_s: float) -> Decision:
        decision = original(self, t_s)
        if self.iteration == 0 and not abstainers:
            abstainers.append(self)
            return Decision(t_s=t_s, iteration=0, abstained=True, reason="forced for the test")
        return decision

    monkeypatch.setattr(AtaMachine, "_make_decision", decide)
    mission = with_ata(load_mission(MONTEREY), fleet_size_hint=8)
    run = lockstep.simulate(mission, 8, seed=3)
    checks = [e for e in run.events if e["event"] == "check" and e["iteration"] == 0]
    assert len(checks) == 8
    assert not any(c["established"] for c in checks)
    decided = [c for c in checks if "saw" in c["reason"]]
    assert len(decided) == 7, "every decided aircraft must have counted the abstainer"
    assert run.summary["outcome"] == "allocated" and run.summary["correct"]
    assert run.summary["iterations"] == 2


@pytest.mark.parametrize("seed", [1, 2])
def test_noisy_runs_never_allocate_wrongly(seed: int) -> None:
    mission = with_ata(load_mission(MONTEREY), fleet_size_hint=8)
    summary = lockstep.simulate(mission, 8, seed, lockstep.Noise.of_mission(mission)).summary
    if summary["outcome"] == "allocated":
        assert summary["allocation"] == summary["expected"]
    else:
        assert summary["reason"]


def test_boundary_margin_covers_the_gps_error() -> None:
    spec = load_mission(MONTEREY).spec
    machine = AtaMachine(spec, 0.0)
    assert machine.boundary_margin_m() >= 2.0 * spec.sensors.gps_sigma_m
