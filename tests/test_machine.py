"""The state machine, alone and as a fleet in the lockstep harness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ata_companion import lockstep
from ata_companion.core.machine import TRANSITIONS, AtaMachine, ProtocolError
from ata_companion.core.types import Contacts, Decision, OwnState, PhaseChanged, Setpoint
from ata_companion.mission import Mission
from tests.missions import with_ata


def test_no_setpoints_before_t0_and_a_phase_change_at_t0(monterey: Mission) -> None:
    spec = monterey.spec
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


def test_transitions_outside_the_table_are_refused(monterey: Mission) -> None:
    machine = AtaMachine(monterey.spec, t0_s=0.0)
    with pytest.raises(ProtocolError):
        machine._transition("on_station", 0.0, "skipping the algorithm")
    assert TRANSITIONS["on_station"] == frozenset() and TRANSITIONS["failed"] == frozenset()


def test_observations_out_of_order_keep_the_newer_fix(monterey: Mission) -> None:
    machine = AtaMachine(monterey.spec, t0_s=0.0)
    machine.observe(OwnState(10.0, 5.0, 5.0, 0.0, 18.0))
    machine.observe(OwnState(9.0, 500.0, 500.0, 0.0, 18.0))
    assert machine._own.t_s == 10.0
    machine.observe(Contacts(10.0, ()))
    with pytest.raises(TypeError):
        machine.observe("not an observation")  # type: ignore[arg-type]


def test_a_scan_is_two_parallel_tuples_of_offsets() -> None:
    from ata_companion.core.types import Contact

    scan = Contacts.of(3.0, [Contact(1.0, 2.0), Contact(-4.0, 5.5)])
    assert (scan.dx_m, scan.dy_m) == ((1.0, -4.0), (2.0, 5.5))
    assert scan.contacts == (Contact(1.0, 2.0), Contact(-4.0, 5.5))
    with pytest.raises(ValueError):
        Contacts(3.0, (1.0, 2.0), (3.0,))


@pytest.mark.slow
def test_paper_scenario_small_fleet_allocates_on_the_first_curve(monterey: Mission) -> None:
    mission = with_ata(monterey, fleet_size_hint=8)
    run = lockstep.simulate(mission, 8, seed=3)
    summary = run.summary
    assert summary["outcome"] == "allocated", summary
    assert summary["allocation"] == summary["expected"] == {
        "moss_landing_coast": 3, "north_coast": 2, "bay_entrance_west": 2, "monterey_harbor": 1,
    }
    assert summary["iterations"] == 1
    assert summary["t_allocated_s"] <= summary["bound_s"]
    assert summary["t_on_station_s"] > summary["t_allocated_s"]
    phases = {e["new"] for e in run.events if e["event"] == "phase"}
    assert {"transit", "spacing", "polish", "check_grown", "to_subtask", "on_station"} <= phases


@pytest.mark.slow
def test_counts_and_priorities_with_too_few_copters(copters: Mission) -> None:
    run = lockstep.simulate(copters, 6, seed=1)
    summary = run.summary
    assert summary["outcome"] == "allocated", summary
    assert summary["allocation"] == {"perimeter_watch": 4, "gate_inspection": 2, "depot_overwatch": 0}
    assert summary["allocation"] == summary["expected"]


@pytest.mark.slow
def test_a_lone_aircraft_never_decides_and_fails_cleanly(copters: Mission) -> None:
    """n = 1 has no neighbours: the run must end in the common 'cannot allocate', not loop."""
    mission = with_ata(copters, max_iterations=2)
    run = lockstep.simulate(mission, 1, seed=1)
    summary = run.summary
    assert summary["outcome"] == "failed"
    assert "iteration cap" in summary["reason"]
    decisions = [e for e in run.events if e["event"] == "decision"]
    assert decisions and all(d["abstained"] for d in decisions)


@pytest.mark.slow
def test_one_abstention_makes_the_whole_fleet_retry(monkeypatch: pytest.MonkeyPatch, monterey: Mission) -> None:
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
    mission = with_ata(monterey, fleet_size_hint=8)
    run = lockstep.simulate(mission, 8, seed=3)
    checks = [e for e in run.events if e["event"] == "check" and e["iteration"] == 0]
    assert len(checks) == 8
    assert not any(c["established"] for c in checks)
    decided = [c for c in checks if "saw" in c["reason"]]
    assert len(decided) == 7, "every decided aircraft must have counted the abstainer"
    assert run.summary["outcome"] == "allocated" and run.summary["correct"]
    assert run.summary["iterations"] == 2


def _force_abstentions(monkeypatch: pytest.MonkeyPatch, curve_too_long: list[bool]) -> None:
    """The first aircraft to decide on curve 0 abstain, of the given kinds, one each."""
    original = AtaMachine._make_decision
    forced: dict[int, bool] = {}

    def decide(self: AtaMachine, t_s: float) -> Decision:
        decision = original(self, t_s)
        if self.iteration == 0 and (id(self) in forced or len(forced) < len(curve_too_long)):
            kind = forced.setdefault(id(self), curve_too_long[len(forced)])
            return Decision(t_s=t_s, iteration=0, abstained=True, reason="forced for the test", curve_too_long=kind)
        return decision

    monkeypatch.setattr(AtaMachine, "_make_decision", decide)


def _recheck(run: lockstep.Run) -> tuple[list[dict], dict[str, int]]:
    rechecks = [e for e in run.events if e["event"] == "check" and e["recheck"]]
    phases: dict[str, int] = {}
    for e in run.events:
        if e["event"] == "phase" and e["new"].startswith("recheck"):
            phases[e["new"]] = phases.get(e["new"], 0) + 1
    return rechecks, phases


@pytest.mark.slow
def test_an_aircraft_only_unsure_of_n_makes_the_fleet_fly_the_same_curve_again(monkeypatch: pytest.MonkeyPatch, monterey: Mission) -> None:
    """Shrinking a curve that was only noisy crowds the fleet: the recheck keeps its length."""
    from ata_companion.core import plan

    _force_abstentions(monkeypatch, [False])
    mission = monterey
    first_m = plan.first_length_m(mission.spec)
    assert plan.inner_for(mission.spec, first_m) is not None
    run = lockstep.simulate(mission, 24, seed=2)
    rechecks, phases = _recheck(run)
    assert phases == {"recheck_inner": 1, "recheck_grown": 23}
    assert len(rechecks) == 24
    assert all(e["next_length_m"] == pytest.approx(first_m, abs=1e-3) for e in rechecks)
    assert all(e["counter"] == 0 for e in rechecks)
    assert run.summary["outcome"] == "allocated" and run.summary["correct"], run.summary
    assert run.summary["iterations"] == 2


def test_the_hints_curve_found_only_noisy_twice_gives_way_to_the_largest(monterey: Mission) -> None:
    """A fleet denser than the hint's first curve allows never counts itself on it, nor on shorter ones."""
    from ata_companion.core import plan
    from ata_companion.core.machine import RECHECK_INNER
    from ata_companion.core.types import CheckResult

    spec = monterey.spec
    machine = AtaMachine(spec, 0.0)
    machine.observe(OwnState(0.0, 0.0, 0.0, 0.0, 18.0))
    machine.step(0.0)
    lengths, full = [], [machine.plan.full]
    for _ in range(4):  # every recheck found nobody holding Q_k
        machine.phase = RECHECK_INNER
        machine._conclude_recheck(machine.plan.t_retry_s)
        checks = [o for o in machine.step(machine.plan.t_start_s) if isinstance(o, CheckResult)]
        lengths.append(checks[0].next_length_m)
        full.append(machine.plan.full)
    first, largest = plan.first_length_m(spec), plan.largest_curve(spec).length_m
    # The optimistic first flight may only have been too short: two flights with the whole window count.
    assert lengths == [first, first, largest, largest]
    assert full == [False, True, True, False, True]  # each curve's first flight is optimistic, a second one is not
    assert machine.plan.length_m == pytest.approx(largest, rel=1e-3) and machine.iteration == 4


@pytest.mark.slow
def test_a_neighbour_out_of_range_anywhere_makes_the_whole_fleet_shrink(monkeypatch: pytest.MonkeyPatch, monterey: Mission) -> None:
    """The one holding Q_k is seen by every aircraft off it, decided or only unsure, so all shrink."""
    from ata_companion.core import plan

    _force_abstentions(monkeypatch, [False, True])
    mission = monterey
    shorter_m = plan.next_length_m(mission.spec, plan.first_length_m(mission.spec))
    run = lockstep.simulate(mission, 24, seed=2)
    rechecks, phases = _recheck(run)
    assert phases == {"recheck_inner": 1, "recheck_hold": 1, "recheck_grown": 22}
    assert len(rechecks) == 24
    assert all(e["next_length_m"] == pytest.approx(shorter_m, abs=1e-3) for e in rechecks)
    counted = [e for e in rechecks if e["counter"] > 0]
    assert len(counted) == 23, "every aircraft off Q_k must have counted the one holding it"
    assert run.summary["outcome"] == "allocated" and run.summary["correct"], run.summary
    assert run.summary["iterations"] == 2


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_noisy_runs_allocate_correctly(seed: int, monterey: Mission) -> None:
    """With the mission's sensor noise the fleet still allocates L(n, k), and nothing else.

    Any other outcome fails the test: a wrong allocation, a split, and also a clean "cannot
    allocate", which these fleets (8 aircraft on their first feasible curve) never need.
    """
    mission = with_ata(monterey, fleet_size_hint=8)
    summary = lockstep.simulate(mission, 8, seed, noise=True).summary
    assert summary["noise"]["radar_range_sigma_m"] > 0 and summary["noise"]["gps_sigma_m"] > 0
    assert summary["outcome"] == "allocated", summary
    assert summary["allocation"] == summary["expected"]


def test_boundary_margin_covers_the_gps_error(monterey: Mission) -> None:
    spec = monterey.spec
    machine = AtaMachine(spec, 0.0)
    assert machine.boundary_margin_m() >= 2.0 * spec.sensors.gps_sigma_m


def _checking_machine(monterey: Mission) -> tuple[AtaMachine, object]:
    from ata_companion.core import plan
    from ata_companion.core.machine import CHECK_GROWN

    spec = monterey.spec
    machine = AtaMachine(spec, 0.0)
    machine.plan = plan.plan_iteration(spec, 0, plan.first_length_m(spec), 0.0)
    machine.phase = CHECK_GROWN
    return machine, machine.plan


def _feed(machine: AtaMachine, own_xy: tuple[float, float], track: list[tuple[float, float]], t0_s: float) -> None:
    for k, (x, y) in enumerate(track):
        t = t0_s + 0.1 * k
        machine.observe(OwnState(t, own_xy[0], own_xy[1], 0.0, 18.0))
        machine.observe(Contacts(t, (x - own_xy[0],), (y - own_xy[1],)))


def test_step_4_counts_traffic_moving_along_q_k(monterey: Mission) -> None:
    machine, p = _checking_machine(monterey)
    s0 = 100.0
    own = p.grown.point_at(p.grown.project(*_xy(p.curve.point_at(s0))).s_m)
    track = [_xy(p.curve.point_at(s0 + 1.8 * k)) for k in range(20)]  # 18 m/s along Q_k for 2 s
    _feed(machine, (own.x_m, own.y_m), track[:8], p.t_count_s + 1.0)
    assert machine._check_counter == 0  # not yet followed for a second
    _feed(machine, (own.x_m, own.y_m), track[8:], p.t_count_s + 1.8)
    assert machine._check_counter == 1


def _passing(p, seed: int, holder_speed_m_s: float, miss: float = 0.1, sigma_m: float = 3.0, seconds: float = 12.0):
    """Scans of one contact seen by a counter flying Q'_k at v_f: (t, own x, own y, dx, dy), noisy, with misses.

    The contact flies Q_k at ``holder_speed_m_s`` (negative: against Q_k's direction, 20 m
    inside the band's edge, as a decided aircraft still turning round onto Q'_k).
    """
    rng = np.random.default_rng(seed)
    s_counter = p.grown.project(*_xy(p.curve.point_at(300.0))).s_m
    scans = []
    for k in range(int(seconds / 0.1)):
        t = 0.1 * k
        own = p.grown.point_at(s_counter + 18.0 * t)
        if holder_speed_m_s > 0:
            target = p.curve.point_at(300.0 - 110.0 + holder_speed_m_s * t)
            x, y = target.x_m, target.y_m
        else:
            target = p.grown.point_at(s_counter - 60.0 + 18.0 * t)
            frame = p.curve.project(target.x_m, target.y_m)
            on = p.curve.point_at(frame.s_m)
            toward = math.atan2(target.y_m - on.y_m, target.x_m - on.x_m)
            x, y = on.x_m + 30.0 * math.cos(toward), on.y_m + 30.0 * math.sin(toward)  # 30 m off Q_k, in the band
        if rng.random() < miss:
            scans.append((t, own.x_m, own.y_m, None, None))
            continue
        rng_m, bearing = math.hypot(x - own.x_m, y - own.y_m), math.atan2(y - own.y_m, x - own.x_m)
        rng_m += rng.normal(0.0, sigma_m)
        bearing += rng.normal(0.0, math.radians(0.5))
        scans.append((t, own.x_m, own.y_m, rng_m * math.cos(bearing), rng_m * math.sin(bearing)))
    return scans


def _feed_scans(machine: AtaMachine, scans, t0_s: float) -> None:
    for t, x, y, dx, dy in scans:
        machine.observe(OwnState(t0_s + t, x, y, 0.0, 18.0))
        machine.observe(Contacts(t0_s + t, () if dx is None else (dx,), () if dy is None else (dy,)))


@pytest.mark.parametrize("seed", range(8))
def test_step_4_counts_a_holder_through_radar_noise_and_misses(monterey: Mission, seed: int) -> None:
    machine, p = _checking_machine(monterey)
    _feed_scans(machine, _passing(p, seed, holder_speed_m_s=18.0), p.t_count_s + 1.0)
    assert machine._check_counter >= 1


@pytest.mark.parametrize("seed", range(4))
def test_step_4_never_counts_false_tracks_strung_together(monterey: Mission, seed: int) -> None:
    """One false track a scan (five times the ``sensors`` profile's rate), anywhere in Q_k's band
    within radar range, for a minute: a coasting gate strings some into tracks, none counts."""
    machine, p = _checking_machine(monterey)
    rng = np.random.default_rng(seed)
    s_counter = p.grown.project(*_xy(p.curve.point_at(300.0))).s_m
    t0_s = p.t_count_s + 1.0
    for k in range(600):
        t = 0.1 * k
        own = p.grown.point_at(s_counter + 18.0 * t)
        s_own = p.curve.project(own.x_m, own.y_m).s_m
        ghost = p.curve.point_at(s_own + rng.uniform(-140.0, 140.0))
        machine.observe(OwnState(t0_s + t, own.x_m, own.y_m, 0.0, 18.0))
        machine.observe(Contacts(t0_s + t, (ghost.x_m - own.x_m,), (ghost.y_m - own.y_m,)))
    assert machine._check_counter == 0


@pytest.mark.parametrize("seed", range(8))
def test_step_4_never_counts_a_noisy_contact_flying_the_other_way_inside_the_band(monterey: Mission, seed: int) -> None:
    """A decided aircraft not yet out of Q_k's band, flying Q'_k's way: radar noise makes single
    scans jump forward along Q_k, never a second's worth of them."""
    machine, p = _checking_machine(monterey)
    _feed_scans(machine, _passing(p, seed, holder_speed_m_s=-18.0, miss=0.1, sigma_m=3.0), p.t_count_s + 1.0)
    assert machine._check_counter == 0


def test_step_4_ignores_q_prime_traffic_and_single_false_tracks(monterey: Mission) -> None:
    machine, p = _checking_machine(monterey)
    s0 = 100.0
    own = p.grown.point_at(p.grown.project(*_xy(p.curve.point_at(s0))).s_m)
    # Another decided aircraft on Q'_k, flying Q'_k's way (against Q_k): never counted.
    start = p.grown.project(own.x_m, own.y_m).s_m + 60.0
    other = [_xy(p.grown.point_at(start + 1.8 * k)) for k in range(20)]
    _feed(machine, (own.x_m, own.y_m), other, p.t_count_s + 1.0)
    # A contact on Q_k moving against Q_k's direction: not an aircraft still on Q_k.
    backwards = [_xy(p.curve.point_at(s0 - 1.8 * k)) for k in range(20)]
    _feed(machine, (own.x_m, own.y_m), backwards, p.t_count_s + 10.0)
    # A false track that shows up once per scan at random places on Q_k.
    scattered = [_xy(p.curve.point_at(s0 + 200.0 * k)) for k in range(12)]
    _feed(machine, (own.x_m, own.y_m), scattered, p.t_count_s + 20.0)
    assert machine._check_counter == 0


def test_step_4_counts_nothing_before_the_common_start(monterey: Mission) -> None:
    machine, p = _checking_machine(monterey)
    s0 = 100.0
    own = p.grown.point_at(p.grown.project(*_xy(p.curve.point_at(s0))).s_m)
    track = [_xy(p.curve.point_at(s0 + 1.8 * k)) for k in range(30)]
    _feed(machine, (own.x_m, own.y_m), track, p.t_count_s - 5.0)
    assert machine._check_counter == 0


def _xy(pose) -> tuple[float, float]:
    return pose.x_m, pose.y_m
