"""The equal-distance laws on an ideal ring: Lemma 2, the period-2 chatter, and its fix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ata_companion.core.spacing import (
    PHASE_PINNING_RATE_1_S,
    CountEstimator,
    GapFilter,
    SpeedBand,
    bang_bang_speed,
    phase_steering_speed,
    polish_speed,
)

V_F = 18.0
K_UP = 1.5


def ring_gaps(s: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Gap ahead and behind of every aircraft on a ring (sorted by construction)."""
    order = np.argsort(s)
    ahead = np.empty_like(s)
    ahead[order] = np.mod(np.roll(s[order], -1) - s[order], length)
    behind = np.empty_like(s)
    behind[order] = np.mod(s[order] - np.roll(s[order], 1), length)
    return ahead, behind


def fly(n: int, length: float, seconds: float, dt: float, law, s0: np.ndarray, noise_m: float = 0.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    s = s0.copy()
    for _ in range(int(round(seconds / dt))):
        ahead, behind = ring_gaps(s, length)
        if noise_m:
            ahead = ahead + rng.normal(0, noise_m, n)
            behind = behind + rng.normal(0, noise_m, n)
        v = np.array([law(i, ahead[i], behind[i], v_now) for i, v_now in enumerate(np.zeros(n))])
        s = np.mod(s + v * dt, length)
    return s


def gap_error(s: np.ndarray, length: float) -> float:
    ahead, _ = ring_gaps(s, length)
    return float(np.max(np.abs(ahead - length / len(s))))


def clustered(n: int, length: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.sort(rng.uniform(0.0, 0.3 * length, n))


def bang(i, ahead, behind, _v):
    return bang_bang_speed(ahead, behind, V_F, K_UP)


@pytest.mark.parametrize("n", [16, 32])
def test_bang_bang_settles_within_lemma_2_but_chatters(n: int) -> None:
    dt = 0.05
    length = n * 100.0
    window = length / ((K_UP - 1.0) * V_F)  # Lemma 2
    s = fly(n, length, window, dt, bang, clustered(n, length, n))
    chatter = n * (K_UP - 1.0) * V_F * dt / (2.0 * math.pi)
    error = gap_error(s, length)
    assert error < 3.0 * chatter + 1.0, "bang-bang did not settle within Lemma 2's window"
    assert error > 0.1 * chatter, "no chatter: the test would not show the fix"


def test_polish_removes_the_chatter() -> None:
    n, dt = 32, 0.05
    length = n * 100.0
    window = length / ((K_UP - 1.0) * V_F)
    s = fly(n, length, window, dt, bang, clustered(n, length, 3))
    before = gap_error(s, length)
    s = fly(n, length, 90.0, dt, lambda i, a, b, v: polish_speed(a, b, V_F, K_UP, 2.0), s)
    after = gap_error(s, length)
    assert after < 0.05, f"polish left {after:.3f} m"
    assert after < before / 20.0


def test_a_deadband_makes_the_bang_bang_law_worse() -> None:
    n, dt = 32, 0.05
    length = n * 100.0
    window = length / ((K_UP - 1.0) * V_F)
    start = clustered(n, length, 5)
    plain = gap_error(fly(n, length, window, dt, bang, start), length)
    deadband = 5.0

    def banded(i, ahead, behind, _v):
        return K_UP * V_F if ahead > behind + deadband else V_F

    banded_error = gap_error(fly(n, length, window, dt, banded, start), length)
    assert banded_error > plain


def _noisy_polish(filtered: bool, seconds: float = 150.0) -> tuple[float, np.ndarray]:
    """Polish a ring under 3 m radar noise; rms gap error and each aircraft's n estimate."""
    n, dt, sigma = 32, 0.1, 3.0
    length = n * 85.0
    start = np.sort(np.arange(n) * length / n + np.random.default_rng(1).normal(0, 5.0, n))
    mid = 0.5 * (1 + K_UP) * V_F
    fronts = [GapFilter(+1.0, 1.0, reset_jump_m=30.0) for _ in range(n)]
    behinds = [GapFilter(-1.0, 1.0, reset_jump_m=30.0) for _ in range(n)]
    speeds = np.full(n, mid)
    rng = np.random.default_rng(2)
    s = start.copy()
    sums = np.zeros(n)
    samples = squares = 0
    steps = int(seconds / dt)
    for k in range(steps):
        ahead, behind = ring_gaps(s, length)
        noisy_ahead = ahead + rng.normal(0, sigma, n)
        noisy_behind = behind + rng.normal(0, sigma, n)
        gain = 2.0 * (1.0 - 0.85 * k / steps)
        for i in range(n):
            fa, fb = noisy_ahead[i], noisy_behind[i]
            if filtered:
                fa = fronts[i].update(k * dt, fa, speeds[i], mid)
                fb = behinds[i].update(k * dt, fb, speeds[i], mid)
            speeds[i] = polish_speed(fa, fb, V_F, K_UP, gain)
        s = np.mod(s + speeds * dt, length)
        if k * dt >= seconds - 90.0:
            sums += 0.5 * (noisy_ahead + noisy_behind)
            samples += 1
            squares += float(np.mean((ahead - length / n) ** 2))
    return math.sqrt(squares / samples), length / (sums / samples)


def test_filtering_the_gaps_keeps_noise_out_of_the_spacing() -> None:
    raw_rms, _ = _noisy_polish(filtered=False)
    filtered_rms, n_estimates = _noisy_polish(filtered=True)
    assert filtered_rms < raw_rms
    assert np.all(np.round(n_estimates) == 32), n_estimates


def test_count_estimator_trusts_a_clean_ring_and_abstains_near_half() -> None:
    length = 3000.0
    clean = CountEstimator(length, 0.0, 90.0)
    for k in range(900):
        clean.add(k * 0.1, 100.0, 100.0)
    estimate = clean.estimate(max_gap_m=142.0)
    assert estimate.trusted and estimate.n == 30

    ambiguous = CountEstimator(length, 0.0, 90.0)
    for k in range(900):
        ambiguous.add(k * 0.1, length / 30.5, length / 30.5)
    assert not ambiguous.estimate(max_gap_m=142.0).trusted


def test_count_estimator_abstains_when_a_neighbour_is_out_of_range() -> None:
    estimator = CountEstimator(3000.0, 0.0, 90.0)
    for k in range(900):
        estimator.add(k * 0.1, math.inf, 100.0)
    assert not estimator.estimate(max_gap_m=142.0).trusted


def test_equal_distance_needs_both_neighbours_finite() -> None:
    """inf = inf is not 'equal distance': the estimator never sees such a scan as a sample."""
    estimator = CountEstimator(3000.0, 0.0, 10.0)
    for k in range(100):
        estimator.add(k * 0.1, math.inf, math.inf)
    result = estimator.estimate(max_gap_m=142.0)
    assert not result.trusted and result.n is None


def test_count_estimator_abstains_when_the_gap_nears_radar_range() -> None:
    estimator = CountEstimator(30 * 148.0, 0.0, 90.0)
    for k in range(900):
        estimator.add(k * 0.1, 148.0, 148.0)
    result = estimator.estimate(max_gap_m=0.95 * 150.0)
    assert not result.trusted and "radar range" in result.reason


def test_count_estimator_abstains_where_its_gaps_ahead_and_behind_differ() -> None:
    """Unequal spacing: steady gaps give a sure local n that is not L / n; the difference says so.

    Eight aircraft on 718 m, half the ring at 79 m gaps and half at 100 m (the spacing a wind
    the windows were not planned for left): the aircraft between the two halves sees 100 m
    ahead and 79 m behind, a mean that happens to give 8, but it must not decide on it, since
    its neighbours in either half count 9 and 7 just as surely. Its abstention is what makes
    the check fail. The same aircraft with equal noisy gaps decides.
    """
    rng = np.random.default_rng(3)
    between = CountEstimator(718.0, 0.0, 40.0)
    equal = CountEstimator(718.0, 0.0, 40.0)
    for k in range(400):
        noise = 3.0 * rng.standard_normal(2)
        between.add(k * 0.1, 100.0 + noise[0], 79.0 + noise[1])
        equal.add(k * 0.1, 89.75 + noise[0], 89.75 + noise[1])
    by_between, by_equal = between.estimate(max_gap_m=142.0), equal.estimate(max_gap_m=142.0)
    assert abs(by_between.raw - 8.0) < 0.1 and not by_between.trusted
    assert "spacing not equal" in by_between.reason
    assert by_equal.trusted and by_equal.n == 8


def _noisy_ring_scans(estimator: CountEstimator, gap_m: float, sigma_m: float, span_seen: float, seed: int) -> None:
    """900 scans of a perfectly spaced ring through a radar of range noise ``sigma_m``."""
    rng = np.random.default_rng(seed)
    for k in range(900):
        front, behind, front2, behind2 = gap_m + sigma_m * rng.standard_normal(4) + np.array([0.0, 0.0, gap_m, gap_m])
        if rng.random() >= span_seen:
            front2 = behind2 = math.inf
        estimator.add(k * 0.1, front, behind, front2, behind2)


def test_the_second_neighbours_halve_the_noise_in_n() -> None:
    """Same two range errors over four gaps instead of two: half the standard error of n."""
    length, n = 128 * 64.0, 128
    pair = CountEstimator(length, 0.0, 90.0)
    span = CountEstimator(length, 0.0, 90.0)
    _noisy_ring_scans(pair, 64.0, 3.0, span_seen=0.0, seed=5)
    _noisy_ring_scans(span, 64.0, 3.0, span_seen=1.0, seed=5)
    by_pair, by_span = pair.estimate(max_gap_m=142.0), span.estimate(max_gap_m=142.0)
    assert by_pair.basis == "pair" and by_span.basis == "span"
    assert 0.35 < by_span.standard_error / by_pair.standard_error < 0.65
    assert not by_pair.trusted  # 4 SE alone exceed the half-integer margin at n = 128
    assert by_span.trusted and by_span.n == n


def test_a_span_seen_on_too_few_scans_is_not_mixed_in() -> None:
    estimator = CountEstimator(128 * 64.0, 0.0, 90.0)
    _noisy_ring_scans(estimator, 64.0, 3.0, span_seen=0.5, seed=6)
    assert estimator.estimate(max_gap_m=142.0).basis == "pair"


def _estimator_with(scans: int, front_m: float, behind_m: float, alone: bool) -> CountEstimator:
    estimator = CountEstimator(2700.0, 0.0, 10.0)
    for k in range(scans):
        estimator.add(10.0 * k / scans, front_m, behind_m, alone=alone)
    return estimator


def test_a_neighbour_out_of_range_means_too_long_only_after_the_whole_window() -> None:
    """After an optimistic window a bunch still spreading has a neighbour out of range at each
    end: that is not yet evidence that the curve is too long; being alone is."""
    one_sided = _estimator_with(100, 84.0, math.inf, alone=False)
    assert one_sided.estimate(142.5).curve_too_long
    assert not one_sided.estimate(142.5, alone_means_too_long=True).curve_too_long
    alone = _estimator_with(100, math.inf, math.inf, alone=True)
    assert alone.estimate(142.5, alone_means_too_long=True).curve_too_long
    assert alone.estimate(142.5).curve_too_long
    wide = _estimator_with(100, 146.0, 147.0, alone=False)  # gaps near the radar range: too long either way
    assert wide.estimate(142.5, alone_means_too_long=True).curve_too_long


def test_a_fleet_whose_autopilots_slew_their_speed_allocates_on_its_first_curve() -> None:
    """PX4 fixed wings move their airspeed setpoint at 1 m/s^2: the world flies that slew (from
    the mission), each machine takes the airspeed it flies from it, and n = 8 allocates on the
    first curve (taking its commands for its airspeed, the same seed fails at the iteration cap)."""
    from ata_companion import lockstep
    from ata_companion.commands.common import load_with_overrides, with_document_value

    mission = with_document_value(load_with_overrides(None, "8"), "vehicle", "speed_slew_m_s2", 1.0)
    world = lockstep.make_world(mission, 8, 1)
    assert world.fleet.params.speed_slew_m_s2 == 1.0
    summary = lockstep.simulate(mission, 8, 1).summary
    assert summary["outcome"] == "allocated" and summary["correct"], summary["reason"]
    assert summary["iterations"] == summary["min_iterations"] == 1


def test_the_phase_steering_pulls_to_the_middle_of_the_slot_at_the_pinning_rate() -> None:
    band = SpeedBand(V_F, K_UP * V_F)
    slot_m, h = 84.0, 1e-3
    slope = (phase_steering_speed(slot_m / 2 + h, slot_m, band) - phase_steering_speed(slot_m / 2 - h, slot_m, band)) / (2 * h)
    assert slope == pytest.approx(-PHASE_PINNING_RATE_1_S, rel=1e-6)
    assert phase_steering_speed(slot_m / 4, slot_m, band) > 0.0 > phase_steering_speed(3 * slot_m / 4, slot_m, band)
    # A narrow band (a fixed wing in wind) caps the push, leaving the spacing law room.
    narrow = SpeedBand(19.0, 20.0)
    assert phase_steering_speed(slot_m / 4, slot_m, narrow) == pytest.approx(0.25)


def test_the_phase_steering_damps_the_longest_spacing_wave() -> None:
    """At the end of a polish (gain 0.1 /s) the nearest-neighbour law alone barely touches the
    longest wave of 32 aircraft (4 K sin^2(pi / 32) = 0.004 /s); pinned to the slot lattice it
    decays at the pinning rate."""
    n, slot_m, gain, dt = 32, 84.0, 0.1, 0.1
    band = SpeedBand(V_F, K_UP * V_F)
    mid = band.mid_m_s
    length = n * slot_m
    lattice = (np.arange(n) + 0.5) * slot_m  # slot middles, in the frame moving at the mid speed
    wave = 5.0 * np.sin(2 * np.pi * np.arange(n) / n)

    def longest_wave_m(x: np.ndarray) -> float:
        return float(np.abs(np.fft.rfft(x - lattice)[1]) * 2 / n)

    def fly_frame(steer: bool, seconds: float) -> np.ndarray:
        x = lattice + wave
        for _ in range(int(seconds / dt)):
            ahead, behind = ring_gaps(x, length)
            v = np.array([polish_speed(a, b, V_F, K_UP, gain, band=band) - mid for a, b in zip(ahead, behind)])
            if steer:
                v += np.array([phase_steering_speed(xi % slot_m, slot_m, band) for xi in x])
            x = x + v * dt
        return x

    start = longest_wave_m(lattice + wave)
    alone = longest_wave_m(fly_frame(False, 30.0))
    pinned = longest_wave_m(fly_frame(True, 30.0))
    assert alone > 0.85 * start
    assert pinned < start * math.exp(-0.8 * PHASE_PINNING_RATE_1_S * 30.0)
