"""The common plan: windows, the shrink schedule and the paper's bound, from the mission alone."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ata_companion.core import plan
from ata_companion.mission import load_mission, parse_mission
from tests.missions import MONTEREY, square_mission_document



def test_plan_is_a_pure_function_of_the_mission() -> None:
    spec = load_mission(MONTEREY).spec
    again = load_mission(MONTEREY).spec
    a = plan.plan_iteration(spec, 0, plan.first_length_m(spec), 100.0)
    b = plan.plan_iteration(again, 0, plan.first_length_m(again), 100.0)
    assert a is not None and b is not None
    assert (a.t_spacing_s, a.t_polish_s, a.t_check_s, a.t_count_s, a.t_end_s) == (
        b.t_spacing_s, b.t_polish_s, b.t_check_s, b.t_count_s, b.t_end_s,
    )
    assert (a.curve.vertices_m == b.curve.vertices_m).all()


def _farthest_in_area_m(spec, curve) -> float:
    """The farthest point of the area from ``curve``, on a fine grid (independent of the plan's)."""
    from shapely.geometry import LinearRing, Point, Polygon

    area, ring = Polygon(spec.area_m), LinearRing(curve.vertices_m)
    x0, y0, x1, y1 = area.bounds
    points = [Point(x, y) for x in np.linspace(x0, x1, 241) for y in np.linspace(y0, y1, 241)]
    return max(ring.distance(p) for p in points if area.covers(p))


def test_windows_follow_lemmas_1_and_2() -> None:
    spec = load_mission(MONTEREY).spec
    p = plan.plan_iteration(spec, 0, plan.first_length_m(spec), 0.0)
    v_f = spec.vehicle.cruise_speed_m_s
    # Lemma 1 with the farthest start in the area for the diagonal: never the diagonal's window or more.
    four_pi_r = 4 * math.pi * plan.transit_turn_radius_m(spec)
    assert p.t_spacing_s >= (four_pi_r + _farthest_in_area_m(spec, p.curve)) / v_f
    assert p.t_spacing_s <= plan.lemma_1_window_s(spec) == pytest.approx(1.15 * (four_pi_r + spec.area_diagonal_m) / v_f)
    lemma_2 = p.curve.length_m / ((spec.vehicle.speed_up_factor - 1) * v_f)
    assert p.t_polish_s - p.t_spacing_s == pytest.approx(lemma_2)
    assert p.t_measure_s < p.t_check_s < p.t_count_s < p.t_end_s < p.t_recount_s < p.t_retry_s


def test_counting_starts_when_every_decided_aircraft_can_have_turned_round() -> None:
    """The turn-round window covers the machine's own path from every point of Q_k, not 24 samples."""
    from ata_companion.core import guidance

    spec = load_mission(MONTEREY).spec
    p = plan.plan_iteration(spec, 0, plan.first_length_m(spec), 0.0)
    radius_m = plan.transit_turn_radius_m(spec)
    longest_m = max(
        guidance.entry_path(p.grown, p.curve.point_at(s), radius_m, spec.area_m).length_m
        for s in np.arange(0.0, p.curve.length_m, 25.0)
    )
    assert p.t_count_s - p.t_check_s >= 1.1 * longest_m / spec.vehicle.cruise_speed_m_s
    assert p.t_count_s - p.t_check_s <= plan.reach_grown_s(spec)  # never above the general bound


def test_the_count_lasts_until_every_counter_met_every_holder() -> None:
    """Counters on Q'_k and holders on Q_k fly opposite ways at v_f: one relative lap of Q_k.

    Flown out on the ideal curves (a counter's arc on Q'_k mapped to Q_k by the nearest
    point), from the worst start: a holder just passed.
    """
    spec = load_mission(MONTEREY).spec
    p = plan.plan_iteration(spec, 0, plan.first_length_m(spec), 0.0)
    curve, grown = p.curve, p.grown
    v_f, window_s = spec.vehicle.cruise_speed_m_s, p.t_end_s - p.t_count_s
    worst_s = 0.0
    for start in np.linspace(0.0, grown.length_m, 40, endpoint=False):
        counter0 = grown.point_at(start)
        s_counter0, _ = curve.locate(counter0.x_m, counter0.y_m)
        holder_s, t_s, passed_m, last = s_counter0, 0.0, 0.0, s_counter0
        while passed_m < curve.length_m - spec.sensors.radar_range_m:  # in radar range again
            t_s += 0.5
            c = grown.point_at(start + v_f * t_s)
            s_c, _ = curve.locate(c.x_m, c.y_m)
            passed_m += v_f * 0.5 + (-curve.signed_distance_m(last, s_c))
            last = s_c
        worst_s = max(worst_s, t_s)
    assert worst_s <= window_s
    assert window_s < 0.65 * (grown.length_m + spec.sensors.radar_range_m) / v_f  # not the paper's lap


def test_a_curve_with_no_inner_curve_is_not_rechecked() -> None:
    spec = load_mission(MONTEREY).spec
    first = plan.plan_iteration(spec, 0, plan.first_length_m(spec), 0.0)
    second = plan.plan_iteration(spec, 1, plan.next_length_m(spec, first.length_m), first.t_retry_s)
    assert first.inner is not None and first.t_retry_s > first.t_end_s
    assert second.inner is None and second.t_retry_s == second.t_recount_s == second.t_end_s


def test_the_longest_run_covers_the_same_curve_flown_again_every_time() -> None:
    spec = load_mission(MONTEREY).spec
    ends = []
    for length_m in (plan.first_length_m(spec), plan.largest_curve(spec).length_m):  # the hint's, then the largest
        start = 0.0
        for k in range(spec.ata.max_iterations):
            start = plan.plan_iteration(spec, k, length_m, start).t_retry_s
        ends.append(start)
    assert plan.longest_run_s(spec) == pytest.approx(max(ends))


def test_the_hints_first_curve_gives_way_to_the_largest_after_two_noisy_flights() -> None:
    spec = load_mission(MONTEREY).spec
    first, largest = plan.first_length_m(spec), plan.largest_curve(spec).length_m
    assert first < largest
    assert plan.after_noise_m(spec, first, 1) == first
    assert plan.after_noise_m(spec, first, 2) == largest
    shorter = plan.next_length_m(spec, first)
    assert plan.after_noise_m(spec, shorter, 5) == shorter  # the first was too long for this fleet
    no_hint = dataclasses.replace(spec, ata=dataclasses.replace(spec.ata, fleet_size_hint=None))
    assert plan.after_noise_m(no_hint, largest, 7) == largest  # nothing larger to move to


def test_grow_distance_defaults_to_half_the_radar_range() -> None:
    spec = load_mission(MONTEREY).spec
    assert spec.grow_distance_m == pytest.approx(spec.sensors.radar_range_m / 2)


def test_grown_curve_stays_inside_the_area() -> None:
    from shapely.geometry import Polygon

    spec = load_mission(MONTEREY).spec
    p = plan.plan_iteration(spec, 0, plan.first_length_m(spec), 0.0)
    area = Polygon(spec.area_m)
    assert area.contains(Polygon(p.grown.vertices_m))
    assert p.grown.direction == -p.curve.direction


def _schedule(spec, n: int) -> tuple[int, float]:
    """Curves and time until the first curve short enough for n aircraft (L <= n d_s)."""
    length = plan.first_length_m(spec)
    elapsed = 0.0
    for k in range(10_000):
        p = plan.plan_iteration(spec, k, length, elapsed)
        if p is None:
            break
        if length <= n * spec.sensors.radar_range_m * spec.ata.spacing_limit_fraction:
            return k + 1, p.t_end_s
        elapsed = p.t_retry_s  # a failed check, then its recheck where there is one
        length = plan.next_length_m(spec, length)
    return -1, elapsed


def test_geometric_schedule_needs_a_few_curves_where_the_paper_needs_dozens() -> None:
    """32 fixed-wing aircraft, 4 x 4 km, d_s = 150 m: the paper's L - d_s takes days."""
    document = square_mission_document(side_m=4000.0)
    geometric = parse_mission(document).spec
    paper = dataclasses.replace(geometric, ata=dataclasses.replace(geometric.ata, shrink="paper"))
    curves_geometric, time_geometric = _schedule(geometric, 32)
    curves_paper, time_paper = _schedule(paper, 32)
    assert curves_geometric <= 3
    # 2.8 h: the 15 km first curve polishes for 1.5x Lemma 2's window, and each failed curve
    # is rechecked (one more lap of Q'_k) before the fleet shrinks it.
    assert time_geometric < 3.0 * 3600
    assert curves_paper > 60
    assert time_paper > 24 * 3600


def test_polish_grows_with_the_square_of_the_curve_up_to_its_cap() -> None:
    """The densest fleet's longest spacing wave decays at K (2 pi d_min / L)^2: T_polish ~ L^2."""
    spec = parse_mission(square_mission_document(side_m=2500.0, radar_range_m=100.0)).spec  # 2 d_min > d_s
    ata = spec.ata
    mean_gain = ata.polish_gain_1_s * (1.0 + ata.polish_gain_end) / 2.0

    def wave_s(length_m: float) -> float:
        return ata.polish_decay * (length_m / (2.0 * math.pi * ata.min_spacing_m)) ** 2 / mean_gain

    lengths = [2000.0, 4000.0, 8000.0]
    windows = [plan.polish_window_s(spec, length) for length in lengths]
    for length, window in zip(lengths, windows, strict=True):
        assert plan.slowest_wave_s(spec, length) == pytest.approx(wave_s(length))  # 2 d_min > d_s: no second neighbours
        assert window >= min(wave_s(length), ata.max_polish_fraction * plan.spacing_window_s(spec, length))
        assert window >= ata.polish_fraction * plan.spacing_window_s(spec, length)
        assert plan.measure_window_s(spec, length) >= ata.measure_fraction * window
        assert window - plan.measure_window_s(spec, length) >= 30.0 * ata.gap_filter_s  # settled before measuring
    assert windows[1] > 1.5 * windows[0]  # the L^2 term, not the share of Lemma 2's window, rules here
    assert windows[2] == pytest.approx(ata.max_polish_fraction * plan.spacing_window_s(spec, 8000.0))


def test_the_slowest_wave_is_the_densest_fleet_without_second_neighbours() -> None:
    """Where the densest fleet sees its second neighbours, its law is five times stiffer on long
    waves, and the slowest mode is that of the densest fleet that does not see them."""
    spec = parse_mission(square_mission_document(side_m=2500.0, radar_range_m=150.0)).spec
    dense = dataclasses.replace(spec, ata=dataclasses.replace(spec.ata, min_spacing_m=40.0))
    ata = dense.ata
    length_m = 3000.0
    reach_m = ata.spacing_limit_fraction * 150.0
    n_pairs = 2.0 * length_m / reach_m
    nearest = ata.polish_decay * (n_pairs / (2 * math.pi)) ** 2 / (ata.polish_gain_1_s * (1 + ata.polish_gain_end) / 2)
    assert plan.slowest_wave_s(dense, length_m) == pytest.approx(nearest)
    assert plan.slowest_wave_s(dense, length_m) < ata.polish_decay * (length_m / 40.0 / (2 * math.pi)) ** 2 / (
        ata.polish_gain_1_s * (1 + ata.polish_gain_end) / 2)  # what the densest fleet would need without them


def test_the_measuring_window_follows_the_radar_noise_in_n() -> None:
    """n sigma / d per scan sets the window: the built-in mission keeps its 90 s, copters need far less."""
    monterey = load_mission(MONTEREY).spec
    window_s = plan.measure_window_s(monterey, plan.first_length_m(monterey))
    assert window_s == pytest.approx(plan.MAX_NOISE_MEASURE_S)
    quiet = dataclasses.replace(monterey, sensors=dataclasses.replace(monterey.sensors, radar_sigma_m=1.0))
    assert plan.noise_measure_s(quiet, plan.first_length_m(quiet)) < window_s / 4.0
    assert plan.noise_measure_s(monterey, 1000.0) < window_s / 4.0  # a short curve carries a small fleet
    fixed = dataclasses.replace(monterey, ata=dataclasses.replace(monterey.ata, measure_s=90.0, min_polish_s=150.0))
    assert plan.measure_window_s(fixed, 1000.0) == pytest.approx(90.0)  # a mission's own figures still rule
    assert plan.polish_window_s(fixed, 1000.0) == pytest.approx(150.0)


def test_a_curves_first_flight_is_optimistic() -> None:
    spec = load_mission(MONTEREY).spec
    length_m = plan.first_length_m(spec)
    first = plan.plan_iteration(spec, 0, length_m, 0.0, full=False)
    again = plan.plan_iteration(spec, 1, length_m, first.t_retry_s, from_length_m=length_m, full=True)
    lemma_2 = plan.spacing_window_s(spec, first.curve.length_m)
    assert first.t_polish_s - first.t_spacing_s == pytest.approx(plan.OPTIMISTIC_SPACING_FRACTION * lemma_2)
    assert again.t_polish_s - again.t_spacing_s == pytest.approx(lemma_2)
    # From the curves the fleet just flew, the transit is a turn-round, not a crossing of the area.
    assert again.t_spacing_s - again.t_start_s < 0.6 * (first.t_spacing_s - first.t_start_s)


def test_a_planning_wind_lengthens_the_spacing_windows_by_the_band_a_fixed_wing_holds() -> None:
    mission = load_mission(MONTEREY)
    spec = mission.spec
    windy = dataclasses.replace(spec, ata=dataclasses.replace(spec.ata, planning_wind_m_s=5.0))
    length_m = plan.first_length_m(spec)
    # Built-in airframe, 14-28 m/s airspeed: 18-27 m/s in still air, 19-23 m/s held at every heading in 5 m/s.
    assert plan.planned_band_width_m_s(spec) == pytest.approx(9.0)
    assert plan.planned_band_width_m_s(windy) == pytest.approx(4.0)
    assert plan.spacing_window_s(windy, length_m) == pytest.approx(length_m / 4.0)
    assert plan.spacing_window_s(windy, length_m, full=False) == pytest.approx(plan.OPTIMISTIC_SPACING_FRACTION * length_m / 4.0)
    # A multirotor holds its speeds in a wind: the windows stay the paper's.
    copter = dataclasses.replace(windy, vehicle=dataclasses.replace(spec.vehicle, fixed_wing=False))
    assert plan.spacing_window_s(copter, length_m) == pytest.approx(plan.spacing_window_s(spec, length_m))


def test_an_autopilot_that_slews_its_speed_lowers_the_polish_gain_as_far_as_each_curve_allows() -> None:
    """K <= slew / ((k_up - 1) v_f), PX4's 1 m/s^2 across the built-in 18-27 m/s band being
    1/9 /s, but no lower than lets the curve's slowest wave settle in its longest polish."""
    from ata_companion.commands.common import with_document_value

    instant = load_mission(MONTEREY)
    px4 = with_document_value(instant, "vehicle", "speed_slew_m_s2", 1.0)
    ata = instant.spec.ata
    for length_m in (1080.0, 2700.0, 8187.0):
        assert plan.polish_gain_1_s(instant.spec, length_m) == ata.polish_gain_1_s
        gain_1_s = plan.polish_gain_1_s(px4.spec, length_m)
        assert 1.0 / 9.0 <= gain_1_s <= ata.polish_gain_1_s
        longest_s = ata.max_polish_fraction * plan.spacing_window_s(px4.spec, length_m)
        if gain_1_s > 1.0 / 9.0:  # raised just enough: the slowest wave fills the longest polish
            assert plan.slowest_wave_s(px4.spec, length_m) == pytest.approx(min(longest_s, plan.slowest_wave_s(instant.spec, length_m) * ata.polish_gain_1_s / gain_1_s))
        assert plan.polish_window_s(px4.spec, length_m) >= plan.polish_window_s(instant.spec, length_m)
    # Short curves get the lowest gains, the largest about the mission's whole gain.
    gains = [plan.polish_gain_1_s(px4.spec, length_m) for length_m in (1080.0, 2700.0, 8187.0)]
    assert gains[0] < 0.5 < gains[1] < gains[2] <= ata.polish_gain_1_s
    quick = with_document_value(instant, "vehicle", "speed_slew_m_s2", 50.0)  # faster than the law: the mission's gain
    assert plan.polish_gain_1_s(quick.spec, 1080.0) == ata.polish_gain_1_s


def test_fleet_size_hint_starts_short() -> None:
    document = square_mission_document(side_m=4000.0)
    document["ata"]["fleet_size_hint"] = 20
    spec = parse_mission(document).spec
    assert plan.first_length_m(spec) == pytest.approx(0.9 * 20 * spec.sensors.radar_range_m)


def test_paper_bound_is_the_formula_of_eq_6() -> None:
    spec = load_mission(MONTEREY).spec
    l_0 = plan.largest_curve(spec).length_m
    d_s = spec.sensors.radar_range_m
    v_f = spec.vehicle.cruise_speed_m_s
    w = spec.vehicle.max_yaw_rate_rad_s
    t_t = 4 * math.pi / w + spec.area_diagonal_m / v_f
    t_0 = l_0 / ((spec.vehicle.speed_up_factor - 1) * v_f)
    expected = math.ceil(l_0 / d_s) * (t_t + t_0 + (l_0 + 4 * math.pi * v_f / w + d_s) / v_f)
    assert plan.paper_bound_s(spec) == pytest.approx(expected)


def test_a_launch_area_sizes_the_first_transit_and_the_trajectories_count_too() -> None:
    """Where the fleet takes off bounds Step 2's first window; a re-trigger on station starts
    from the subtask trajectories, so they are part of it."""
    import copy

    import yaml

    document = yaml.safe_load(MONTEREY.read_text())
    spec = load_mission(MONTEREY).spec
    length_m = plan.first_length_m(spec)
    corner = copy.deepcopy(document)
    corner["launch"] = {"enu_m": [[-1250, -950], [-1050, -950], [-1050, -750], [-1250, -750]]}
    near = copy.deepcopy(document)
    near["launch"] = {"enu_m": [[-100, -900], [100, -900], [100, -700], [-100, -700]]}
    whole = plan.transit_window_s(spec, length_m)
    from_corner = plan.transit_window_s(parse_mission(corner, str(MONTEREY)).spec, length_m)
    near_spec = parse_mission(near, str(MONTEREY)).spec
    from_near = plan.transit_window_s(near_spec, length_m)
    assert from_near < from_corner <= whole
    curve = plan.curve_for(near_spec, length_m)
    from shapely.geometry import LinearRing, Point

    farthest_on_station_m = max(LinearRing(curve.vertices_m).distance(Point(p)) for s in spec.subtasks for p in s.trajectory_m)
    v_f = spec.vehicle.cruise_speed_m_s
    assert from_near >= (4 * math.pi * plan.transit_turn_radius_m(spec) + farthest_on_station_m) / v_f
    assert plan.plan_iteration(near_spec, 0, length_m, 0.0).t_spacing_s == pytest.approx(from_near)


_PLAN_CACHES = (plan.curve_for, plan.grown_for, plan.inner_for, plan.farthest_start_m, plan.turn_round_m,
                plan.largest_curve, plan._start_samples_m)


def test_prepared_curves_leave_a_whole_run_nothing_to_build(monkeypatch: pytest.MonkeyPatch) -> None:
    """``machine.prepare_every_curve`` before t0: no control period of the flight builds a curve,
    its plan or its projection index (tens of ms each, in every aircraft at once: through MAVLink
    eight PX4 agents on one machine stalled their setpoints past COM_OF_LOSS_T)."""
    from ata_companion import lockstep
    from ata_companion.commands.common import load_with_overrides
    from ata_companion.core import machine
    from ata_companion.core.curve import ClosedCurve
    from tests.missions import TINY

    mission = load_with_overrides(str(TINY), None)
    for cache in (*_PLAN_CACHES, machine._station_curve):
        cache.cache_clear()
    assert machine.prepare_every_curve(mission.spec) >= 3 * len(plan.reachable_lengths_m(mission.spec))
    misses = [cache.cache_info().misses for cache in _PLAN_CACHES]
    built: list[float] = []
    build_grid = ClosedCurve._build_grid
    monkeypatch.setattr(ClosedCurve, "_build_grid", lambda curve, reach_m: built.append(curve.length_m) or build_grid(curve, reach_m))
    run = lockstep.simulate(mission, 2, 1, noise=False, record_period_s=1e9)
    assert run.summary["outcome"] == "allocated" and run.summary["iterations"] == 3  # two curves too long: shrunk twice
    assert [cache.cache_info().misses for cache in _PLAN_CACHES] == misses
    assert built == []


def test_reachable_lengths_hold_the_schedule_and_the_largest_curves_shrinks() -> None:
    spec = load_mission(MONTEREY).spec
    lengths = plan.reachable_lengths_m(spec)
    assert lengths == sorted(lengths, reverse=True) and lengths[0] == plan.largest_curve(spec).length_m
    assert set(plan.schedule_m(spec)) <= set(lengths)
    assert plan.next_length_m(spec, lengths[0]) in lengths
    assert min(lengths) >= plan.min_length_m(spec)
