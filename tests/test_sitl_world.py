"""The pure world: exact Dubins motion, clamps, radar statistics, grid == brute force."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl import world
from sitl.world import (
    FALSE_TRACK_ID_BASE,
    AirframeParams,
    FleetDynamics,
    GpsModel,
    Radar,
    WindModel,
    neighbour_pairs,
    points_in_polygon,
    scatter,
)

PLANE = AirframeParams(min_speed_m_s=14.0, max_speed_m_s=28.0, max_yaw_rate_rad_s=0.3)


def test_straight_flight_is_exact() -> None:
    fleet = FleetDynamics([0.0], [0.0], [math.radians(30)], 20.0, PLANE)
    fleet.command(20.0, 0.0)
    for _ in range(10):
        fleet.step(0.5)
    assert fleet.x_m[0] == pytest.approx(100.0 * math.cos(math.radians(30)), abs=1e-9)
    assert fleet.y_m[0] == pytest.approx(100.0 * math.sin(math.radians(30)), abs=1e-9)


def test_arc_is_exact_and_step_size_independent() -> None:
    w = 0.2
    v = 20.0
    radius = v / w
    coarse = FleetDynamics([0.0], [0.0], [0.0], v, PLANE)
    fine = FleetDynamics([0.0], [0.0], [0.0], v, PLANE)
    coarse.command(v, w)
    fine.command(v, w)
    t_half_circle = math.pi / w
    coarse.step(t_half_circle)
    for _ in range(1000):
        fine.step(t_half_circle / 1000)
    # Counter-clockwise from heading east: the centre is at (0, R); half a circle ends at (0, 2R).
    for fleet in (coarse, fine):
        assert fleet.x_m[0] == pytest.approx(0.0, abs=1e-6)
        assert fleet.y_m[0] == pytest.approx(2 * radius, abs=1e-6)
        assert fleet.heading_rad[0] == pytest.approx(math.pi, abs=1e-9)


def test_speed_and_yaw_rate_are_clamped() -> None:
    fleet = FleetDynamics([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 18.0, PLANE)
    fleet.command([0.0, 100.0], [5.0, -5.0])
    assert fleet.commanded_speed_m_s.tolist() == [14.0, 28.0]
    assert fleet.commanded_yaw_rate_rad_s.tolist() == [0.3, -0.3]
    fleet.step(1.0)
    assert fleet.heading_rad[0] == pytest.approx(0.3)
    assert fleet.heading_rad[1] == pytest.approx(2 * math.pi - 0.3)


def test_fixed_wing_cannot_fly_sideways_but_copter_can() -> None:
    plane = FleetDynamics([0.0], [0.0], [0.0], 14.0, PLANE)
    plane.command(14.0, 0.0, lateral_speed_m_s=5.0)
    plane.step(1.0)
    assert plane.y_m[0] == pytest.approx(0.0)
    copter_params = AirframeParams(0.0, 10.0, 1.0, max_lateral_speed_m_s=10.0)
    copter = FleetDynamics([0.0], [0.0], [0.0], 0.0, copter_params)
    copter.command(0.0, 0.0, lateral_speed_m_s=5.0)
    copter.step(2.0)
    assert copter.x_m[0] == pytest.approx(0.0)
    assert copter.y_m[0] == pytest.approx(10.0)  # left of east is north


def test_lag_approaches_command() -> None:
    params = AirframeParams(14.0, 28.0, 0.3, speed_lag_s=1.0, yaw_rate_lag_s=0.5)
    fleet = FleetDynamics([0.0], [0.0], [0.0], 14.0, params)
    fleet.command(28.0, 0.3)
    fleet.step(1.0)
    assert fleet.speed_m_s[0] == pytest.approx(28.0 - 14.0 * math.exp(-1.0))
    assert fleet.yaw_rate_rad_s[0] == pytest.approx(0.3 * (1 - math.exp(-2.0)))


def test_the_speed_setpoint_slews_to_a_new_command_at_the_autopilots_rate() -> None:
    """PX4 fixed wings: the airspeed setpoint moves at 1 m/s^2 (then the lag, none here)."""
    params = AirframeParams(14.0, 28.0, 0.3, speed_slew_m_s2=1.0)
    fleet = FleetDynamics([0.0], [0.0], [0.0], 18.0, params)
    fleet.command(27.0, 0.0)
    for _ in range(40):
        fleet.step(0.1)
    assert fleet.speed_m_s[0] == pytest.approx(22.0)
    for _ in range(60):
        fleet.step(0.1)
    assert fleet.speed_m_s[0] == pytest.approx(27.0)
    fleet.command(18.0, 0.0)
    fleet.step(2.0)
    assert fleet.speed_m_s[0] == pytest.approx(25.0)
    with pytest.raises(ValueError, match="speed_slew_m_s2"):
        AirframeParams(14.0, 28.0, 0.3, speed_slew_m_s2=0.0)


def test_nan_command_keeps_previous() -> None:
    fleet = FleetDynamics([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 18.0, PLANE)
    fleet.command([20.0, 22.0], [0.1, 0.2])
    fleet.command([np.nan, 25.0], [np.nan, 0.0])
    assert fleet.commanded_speed_m_s.tolist() == [20.0, 25.0]
    assert fleet.commanded_yaw_rate_rad_s.tolist() == [0.1, 0.0]


def test_wind_drifts_and_failed_aircraft_freeze() -> None:
    fleet = FleetDynamics([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 20.0, PLANE)
    fleet.fail(1)
    fleet.step(2.0, wind_m_s=(0.0, 3.0))
    assert (fleet.x_m[0], fleet.y_m[0]) == pytest.approx((40.0, 6.0))
    assert (fleet.x_m[1], fleet.y_m[1]) == (0.0, 0.0)
    assert not fleet.alive[1]


def test_wind_model_is_deterministic_and_has_the_right_spread() -> None:
    a = WindModel((1.0, 2.0), gust_sigma_m_s=1.5, gust_time_constant_s=2.0, rng=np.random.default_rng(3))
    b = WindModel((1.0, 2.0), gust_sigma_m_s=1.5, gust_time_constant_s=2.0, rng=np.random.default_rng(3))
    sa = np.array([a.sample(0.5) for _ in range(20000)])
    sb = np.array([b.sample(0.5) for _ in range(20000)])
    assert np.array_equal(sa, sb)
    assert sa.mean(axis=0) == pytest.approx([1.0, 2.0], abs=0.15)
    assert sa.std(axis=0) == pytest.approx([1.5, 1.5], rel=0.1)


def _brute_pairs(x: np.ndarray, y: np.ndarray, alive: np.ndarray, r: float) -> set[tuple[int, int]]:
    out = set()
    for i in range(x.shape[0]):
        for j in range(x.shape[0]):
            if i != j and alive[i] and alive[j] and (x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2 <= r * r:
                out.add((i, j))
    return out


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 300),  # both sides of DENSE_PAIRS_MAX_AIRCRAFT
    extent=st.floats(10.0, 2000.0),
    r=st.floats(1.0, 500.0),
)
def test_grid_equals_brute_force(seed: int, n: int, extent: float, r: float) -> None:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-extent, extent, n)
    y = rng.uniform(-extent, extent, n)
    alive = rng.random(n) > 0.1
    obs, tgt = neighbour_pairs(x, y, alive, r)
    assert set(zip(obs.tolist(), tgt.tolist())) == _brute_pairs(x, y, alive, r)
    assert len(obs) == len(set(zip(obs.tolist(), tgt.tolist())))


def test_dense_and_grid_pairs_are_identical_in_order(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    for n in (2, 7, 32, 128):
        x = rng.uniform(-600.0, 600.0, n)
        y = rng.uniform(-600.0, 600.0, n)
        alive = rng.random(n) > 0.2
        dense = neighbour_pairs(x, y, alive, 150.0)
        monkeypatch.setattr(world, "DENSE_PAIRS_MAX_AIRCRAFT", 0)
        grid = neighbour_pairs(x, y, alive, 150.0)
        monkeypatch.undo()
        for a, b in zip(dense, grid):
            assert a.dtype == b.dtype and a.tolist() == b.tolist()


def test_radar_exact_contacts_without_noise() -> None:
    x = np.array([0.0, 100.0, 0.0, 500.0])
    y = np.array([0.0, 0.0, -149.0, 0.0])
    radar = Radar(150.0)
    contacts = radar.scan(x, y, np.ones(4, dtype=bool))
    assert sorted(map(tuple, contacts[0].tolist())) == [(0.0, -149.0), (100.0, 0.0)]
    assert contacts[1].tolist() == [[-100.0, 0.0]]
    assert contacts[3].shape == (0, 2)
    dead = radar.scan(x, y, np.array([True, False, True, True]))
    assert dead[0].tolist() == [[0.0, -149.0]]
    assert dead[1].shape == (0, 2)


def test_radar_noise_and_miss_statistics() -> None:
    rng = np.random.default_rng(7)
    radar = Radar(200.0, range_sigma_m=3.0, bearing_sigma_rad=0.02, miss_probability=0.25, rng=rng)
    x = np.array([0.0, 100.0])
    y = np.array([0.0, 0.0])
    ranges = []
    bearings = []
    seen = 0
    scans = 20000
    for _ in range(scans):
        c = radar.scan(x, y)[0]
        if c.shape[0]:
            seen += 1
            ranges.append(math.hypot(*c[0]))
            bearings.append(math.atan2(c[0][1], c[0][0]))
    assert seen / scans == pytest.approx(0.75, abs=0.015)
    assert np.mean(ranges) == pytest.approx(100.0, abs=0.1)
    assert np.std(ranges) == pytest.approx(3.0, rel=0.05)
    assert np.std(bearings) == pytest.approx(0.02, rel=0.05)


def test_radar_false_tracks() -> None:
    radar = Radar(150.0, false_tracks_per_scan=0.5, rng=np.random.default_rng(1))
    x = np.array([0.0])
    y = np.array([0.0])
    counts = []
    for _ in range(20000):
        offsets, ids = radar.scan_with_ids(x, y)
        counts.append(offsets[0].shape[0])
        if offsets[0].shape[0]:
            assert np.all(np.hypot(offsets[0][:, 0], offsets[0][:, 1]) <= 150.0)
            assert np.all(ids[0] >= FALSE_TRACK_ID_BASE)
    assert np.mean(counts) == pytest.approx(0.5, abs=0.03)


def test_radar_is_deterministic_for_a_seed() -> None:
    def run(seed: int) -> list[list[list[float]]]:
        radar = Radar(150.0, 3.0, 0.01, 0.1, 0.2, rng=np.random.default_rng(seed))
        rng = np.random.default_rng(99)
        x = rng.uniform(0, 500, 50)
        y = rng.uniform(0, 500, 50)
        return [c.tolist() for c in radar.scan(x, y)]

    assert run(5) == run(5)
    assert run(5) != run(6)


def test_radar_scan_of_1024_is_fast() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(-2500, 2500, 1024)
    y = rng.uniform(-2000, 2000, 1024)
    radar = Radar(150.0, 3.0, 0.01, 0.05, 0.1, rng=rng)
    radar.scan(x, y)
    start = time.perf_counter()
    for _ in range(20):
        radar.scan(x, y)
    per_scan_s = (time.perf_counter() - start) / 20
    assert per_scan_s < 0.02  # typically ~2 ms; generous for a loaded CI machine


def test_gps_model() -> None:
    gps = GpsModel(sigma_m=1.5, dropout_probability=0.1, rng=np.random.default_rng(2))
    x = np.zeros(100000)
    xn, yn, valid = gps.measure(x, x)
    assert np.std(xn) == pytest.approx(1.5, rel=0.02)
    assert np.std(yn) == pytest.approx(1.5, rel=0.02)
    assert 1 - valid.mean() == pytest.approx(0.1, abs=0.005)
    exact = GpsModel()
    assert exact.measure(np.array([1.0]), np.array([2.0]))[:2] == (np.array([1.0]), np.array([2.0]))


def test_scatter_in_polygon_with_separation_and_deterministic() -> None:
    poly = [[-1200, -900], [1000, -900], [1200, -700], [1200, 900], [-1200, 900]]
    x, y, h = scatter(64, poly, np.random.default_rng(4), min_separation_m=60.0)
    assert x.shape == y.shape == h.shape == (64,)
    assert points_in_polygon(x, y, np.asarray(poly, float)).all()
    d = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :]) + np.eye(64) * 1e9
    assert d.min() >= 60.0
    assert np.all((h >= 0) & (h < 2 * math.pi))
    x2, y2, h2 = scatter(64, poly, np.random.default_rng(4), min_separation_m=60.0)
    assert np.array_equal(x, x2) and np.array_equal(y, y2) and np.array_equal(h, h2)


def test_scatter_refuses_impossible_packing() -> None:
    with pytest.raises(ValueError, match="could not place"):
        scatter(50, [[0, 0], [10, 0], [10, 10], [0, 10]], np.random.default_rng(0), min_separation_m=5.0, max_attempts=5000)


def test_params_validation() -> None:
    with pytest.raises(ValueError):
        AirframeParams(20.0, 10.0, 0.3)
    with pytest.raises(ValueError):
        AirframeParams(0.0, 10.0, 0.0)


def test_grounded_aircraft_stay_put_and_relaunch_above_stall() -> None:
    fleet = FleetDynamics([0.0], [0.0], [0.0], 18.0, PLANE)
    fleet.set_grounded(0, True)
    fleet.step(5.0)
    assert (fleet.x_m[0], fleet.speed_m_s[0]) == (0.0, 0.0)
    fleet.set_grounded(0, False)
    fleet.command(18.0, 0.0)
    fleet.step(1.0)
    assert fleet.speed_m_s[0] == 18.0 and fleet.x_m[0] == pytest.approx(18.0)


def test_the_fleet_starts_in_the_missions_launch_area_unless_a_scatter_is_given() -> None:
    from sitl.config import parse_mission
    from tests.missions import square_mission_document

    document = square_mission_document()
    launch = [[-700.0, -700.0], [-500.0, -700.0], [-500.0, -500.0], [-700.0, -500.0]]
    document["launch"] = {"enu_m": launch}
    assert parse_mission(document).simulation.scatter_enu_m == tuple(tuple(p) for p in launch)
    document["simulation"]["scatter"] = {"enu_m": [[0, 0], [100, 0], [100, 100]]}
    assert parse_mission(document).simulation.scatter_enu_m == ((0.0, 0.0), (100.0, 0.0), (100.0, 100.0))
    del document["launch"], document["simulation"]["scatter"]
    assert parse_mission(document).simulation.scatter_enu_m == parse_mission(document).area_enu_m
