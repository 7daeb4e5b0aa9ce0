"""The equal-distance laws of Step 3 and the estimates taken from them.

The pieces, each pure:

- ``bang_bang_speed``: the paper's law (fly k_up * v_f when the gap ahead is larger than the
  gap behind, else v_f). It settles within Lemma 2's bound, but in discrete time it locks
  into a period-2 chatter that freezes a gap error of about n (k_up - 1) v_f dt / (2 pi),
  which is metres at n = 32 and breaks n = L / d_n at n >= 64. A deadband makes it worse.
- ``polish_speed``: after the bang-bang window, a proportional law around the mid speed,
  on filtered gaps, which damps the chatter (the alternating mode decays at 4 K).
- ``phase_steering_speed``: the polish's common-mode push of each aircraft to the middle of
  its slot, which also pins it to the common lattice of slot middles.
- ``held_speed_band``: the ground speeds both laws may use in a wind, those the airframe can
  hold at every heading (a closed curve has them all), or None when there are none.
- ``GapFilter``: an alpha-beta tracker of one gap that knows the aircraft's own speed, so
  it smooths radar noise without the lag that would destabilise the proportional law.
- ``CountEstimator``: n = L / d_n from the raw gaps over the measuring window, with the
  statistics that say when the estimate cannot be trusted (the aircraft then abstains).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ata_companion.core.config import VehicleLimits


@dataclass(frozen=True, slots=True)
class SpeedBand:
    """The ground speeds the spacing laws fly between, and the mid speed they average."""

    low_m_s: float
    high_m_s: float

    @property
    def mid_m_s(self) -> float:
        return 0.5 * (self.low_m_s + self.high_m_s)


def held_speed_band(
    cruise_speed_m_s: float,
    speed_up_factor: float,
    min_air_speed_m_s: float,
    max_air_speed_m_s: float,
    wind_speed_m_s: float,
) -> SpeedBand | None:
    """[v_f, k_up v_f] cut to the ground speeds an airframe holds at every heading in a wind.

    A fixed wing at airspeed a in a wind w makes good a - w upwind and a + w downwind, so a
    ground speed v needs airspeed v + w upwind and v - w downwind (a crosswind needs
    between): on every heading of a closed curve v is held only within
    [a_min + w, a_max - w]. Outside it an aircraft flies at its airspeed limit on part of
    the curve, its ground speed then follows its heading instead of the law, and the mid
    speed the law averages (the band's centre) is no longer the fleet's. None: no common
    ground speed at all (w >= (a_max - a_min) / 2, or v_f not held upwind).
    """
    low = max(cruise_speed_m_s, min_air_speed_m_s + wind_speed_m_s)
    high = min(speed_up_factor * cruise_speed_m_s, max_air_speed_m_s - wind_speed_m_s)
    if not high > low:
        return None
    return SpeedBand(low, high)


def airframe_speed_band(vehicle: VehicleLimits, wind_speed_m_s: float) -> SpeedBand | None:
    """``held_speed_band`` for ``vehicle``: a multirotor's velocity loop holds [v_f, k_up v_f]
    over the ground in any wind it can fly in, a fixed wing only what its airspeeds allow."""
    if not vehicle.fixed_wing:
        return SpeedBand(vehicle.cruise_speed_m_s, vehicle.speed_up_factor * vehicle.cruise_speed_m_s)
    return held_speed_band(vehicle.cruise_speed_m_s, vehicle.speed_up_factor, vehicle.min_speed_m_s,
                           vehicle.max_speed_m_s, wind_speed_m_s)


def compromise_speed(
    cruise_speed_m_s: float, speed_up_factor: float, min_air_speed_m_s: float, max_air_speed_m_s: float
) -> float:
    """The ground speed in [v_f, k_up v_f] that is least out of reach on every heading.

    In a wind too strong for any common ground speed, v falls short upwind by v + w - a_max
    and runs over downwind by a_min + w - v: both are least at the airframe's middle
    airspeed (a_min + a_max) / 2, which is also the mid of every band that both airspeed
    limits cut.
    """
    middle = 0.5 * (min_air_speed_m_s + max_air_speed_m_s)
    return min(speed_up_factor * cruise_speed_m_s, max(cruise_speed_m_s, middle))


def bang_bang_speed(
    gap_front_m: float, gap_behind_m: float, cruise_speed_m_s: float, speed_up_factor: float, band: SpeedBand | None = None
) -> float:
    """The paper's law: speed up exactly when the gap ahead is the larger one (inf counts).

    The two speeds are v_f and k_up v_f, or ``band``'s edges (in a wind, ``held_speed_band``).
    """
    if band is not None:
        return band.high_m_s if gap_front_m > gap_behind_m else band.low_m_s
    if gap_front_m > gap_behind_m:
        return speed_up_factor * cruise_speed_m_s
    return cruise_speed_m_s


def polish_speed(
    gap_front_m: float,
    gap_behind_m: float,
    cruise_speed_m_s: float,
    speed_up_factor: float,
    gain_1_s: float,
    gap_front2_m: float = math.inf,
    gap_behind2_m: float = math.inf,
    band: SpeedBand | None = None,
) -> float:
    """Proportional law around the mid speed, clamped to the bang-bang law's two speeds.

    The mid speed (1 + k_up) v_f / 2 is what the fleet averages under the bang-bang law, so
    the switch from one law to the other does not jolt the spacing. Infinite gaps (a
    neighbour out of radar range) fall back to the bang-bang decision.

    When the second neighbours on both sides are in range their gaps are used too, with the
    same gain: the long-wave spacing error, which a nearest-neighbour law only removes at a
    rate ~ K (2 pi / n)^2, then decays five times faster, and the alternating mode (the
    stability limit, 4 K dt < 2) is blind to even hops, so nothing is lost in stability.

    ``band`` (default [v_f, k_up v_f]) replaces the two speeds, as in a wind
    (``held_speed_band``).
    """
    low = cruise_speed_m_s if band is None else band.low_m_s
    high = speed_up_factor * cruise_speed_m_s if band is None else band.high_m_s
    if not (math.isfinite(gap_front_m) and math.isfinite(gap_behind_m)):
        return bang_bang_speed(gap_front_m, gap_behind_m, cruise_speed_m_s, speed_up_factor, band)
    command = gain_1_s * (gap_front_m - gap_behind_m)
    if math.isfinite(gap_front2_m) and math.isfinite(gap_behind2_m):
        command += gain_1_s * (gap_front2_m - gap_behind2_m)
    mid = 0.5 * (low + high)
    return min(high, max(low, mid + command))


PHASE_PINNING_RATE_1_S = 0.11
"""Slope of the phase steering at the middle of a slot: speed per metre off it, 1/s.

Every aircraft steers to the middle of its own slot, so the steering also pins each one to
the common lattice of slot middles, and that damps every spacing wave at this rate, the
longest too, which the polish's nearest-neighbour law damps only at 4 K sin^2(pi / n)
(0.004 /s at the end of the built-in mission's polish, n = 32). At a slot boundary the same
slope pushes neighbours apart: a fleet whose phase starts there is stretched until it has
left. Measured on the built-in mission (``benchmarks/bench_count_spread.py --pinning-rate R``:
n = 32, ``sensors``, seeds 1-20, the spread of the 32 n estimates at the first decision): a
peak of 0.5 m/s (0.037 /s on its 84 m slots) left a standard deviation of 0.10 and 4 runs
with abstainers (two had started on a boundary and were still leaving it at the decision);
0.075 /s, 0.078 and 1 run; 0.11 /s, 0.065 and none (1 in seeds 21-40); 0.19 /s, 0.065 but
3 runs, its slope passing the GPS noise into the speed."""

PHASE_BAND_FRACTION = 0.5
"""... with its peak speed at most this share of the half-width of the spacing law's band."""


def phase_steering_speed(offset_m: float, slot_m: float, band: SpeedBand) -> float:
    """The speed to add to the polish law for an aircraft ``offset_m`` into its slot at the decision.

    A sine of the offset: zero in the middle of the slot with slope -``PHASE_PINNING_RATE_1_S``
    there (a pull towards it from either side), zero at the boundary with the same slope
    pushing away, peaking between; the peak is capped at ``PHASE_BAND_FRACTION`` of the band's
    half-width, so the spacing law keeps room to act.
    """
    peak_m_s = min(PHASE_PINNING_RATE_1_S * slot_m / (2.0 * math.pi),
                   PHASE_BAND_FRACTION * 0.5 * (band.high_m_s - band.low_m_s))
    return peak_m_s * math.sin(2.0 * math.pi * offset_m / slot_m)


@dataclass(slots=True)
class GapFilter:
    """Alpha-beta tracker of the along-curve gap to one neighbour.

    The gap changes at (neighbour speed - own speed); the own speed is known exactly (it is
    what the aircraft flies), the neighbour's is estimated as the mid speed plus a tracked
    offset. ``sign`` is +1 for the gap ahead (d_f' = v_front - v_own) and -1 for the gap
    behind (d_h' = v_own - v_behind). A measurement far outside the noise is an outlier
    (a missed contact makes the gap jump to the next neighbour's): it is skipped, and only
    when outliers persist for ``restart_after`` scans (a new neighbour) does the tracker
    restart on them.
    """

    sign: float
    time_constant_s: float
    reset_jump_m: float
    restart_after: int = 5
    gap_m: float = math.inf
    offset_m_s: float = 0.0
    last_t_s: float | None = None
    outliers: int = 0

    def update(self, t_s: float, measured_gap_m: float, own_speed_m_s: float, mid_speed_m_s: float) -> float:
        if not math.isfinite(measured_gap_m):
            self.outliers += 1
            if self.outliers >= self.restart_after or not math.isfinite(self.gap_m) or self.last_t_s is None:
                self.gap_m = math.inf
                self.offset_m_s = 0.0
                self.last_t_s = t_s
            return self.gap_m
        if self.last_t_s is None or not math.isfinite(self.gap_m) or self.time_constant_s <= 0.0:
            return self._restart(t_s, measured_gap_m)
        dt_s = max(0.0, t_s - self.last_t_s)
        self.last_t_s = t_s
        rate = self.sign * (mid_speed_m_s + self.offset_m_s - own_speed_m_s)
        predicted = self.gap_m + rate * dt_s
        residual = measured_gap_m - predicted
        if abs(residual) > self.reset_jump_m:
            self.outliers += 1
            if self.outliers >= self.restart_after:
                return self._restart(t_s, measured_gap_m)
            self.gap_m = predicted
            return self.gap_m
        self.outliers = 0
        alpha = 0.0
        if dt_s > 0.0:
            alpha = dt_s / self.time_constant_s
            if not alpha < 1.0:  # min(1.0, alpha), inline: four filters update every scan
                alpha = 1.0
        beta = alpha * alpha / 2.0
        self.gap_m = predicted + alpha * residual
        if dt_s > 0.0:
            self.offset_m_s += self.sign * beta * residual / dt_s
        return self.gap_m

    def _restart(self, t_s: float, measured_gap_m: float) -> float:
        self.outliers = 0
        self.gap_m = measured_gap_m
        self.offset_m_s = 0.0
        self.last_t_s = t_s
        return self.gap_m


@dataclass(frozen=True, slots=True)
class CountEstimate:
    """n = L / d_n over the measuring window, and whether it can be trusted."""

    n: int | None
    raw: float | None
    trusted: bool
    reason: str
    standard_error: float | None = None
    basis: str | None = None  # "pair" (the neighbours) or "span" (the second neighbours)
    curve_too_long: bool = False  # untrusted because a neighbour was out of radar range


@dataclass(slots=True)
class _MeanGap:
    """Samples of one mean-gap measurement over a window: totals per half, and block means."""

    window_start_s: float
    window_mid_s: float
    block_s: float
    sums: list[float] = field(default_factory=lambda: [0.0, 0.0])
    counts: list[int] = field(default_factory=lambda: [0, 0])
    blocks: dict[int, list[float]] = field(default_factory=dict)

    def add(self, t_s: float, mean_gap_m: float) -> None:
        half = 0 if t_s < self.window_mid_s else 1
        self.sums[half] += mean_gap_m
        self.counts[half] += 1
        block = self.blocks.setdefault(int((t_s - self.window_start_s) // self.block_s), [0.0, 0.0])
        block[0] += mean_gap_m
        block[1] += 1.0

    @property
    def total(self) -> int:
        return sum(self.counts)

    def mean_m(self) -> float:
        """The window's mean of the samples."""
        return sum(self.sums) / self.total

    def standard_error_m(self) -> float:
        """The standard error of :meth:`mean_m` from the spread of the block means (nan below two blocks)."""
        block_means = [b[0] / b[1] for b in self.blocks.values()]
        if len(block_means) < 2:
            return math.nan
        block_mean = sum(block_means) / len(block_means)
        variance = sum((m - block_mean) ** 2 for m in block_means) / (len(block_means) - 1)
        return math.sqrt(variance / len(block_means))


SPAN_COVERAGE = 0.9
"""The span measures d_n when it was measured on at least this share of the window's scans."""


@dataclass(slots=True)
class CountEstimator:
    """Accumulates the mean gap d_n over the measuring window (raw, so unbiased).

    Two measurements of d_n are kept: (d_f + d_h) / 2 from the neighbours, and, where the
    second neighbours are in radar range too, a quarter of the span between them. The span
    covers four gaps with the same two range errors, so it halves the radar noise in n, and
    it averages out the alternating spacing error; it is used when it was measured on at
    least ``SPAN_COVERAGE`` of the scans (one measurement for the whole window, never a mix).

    The window is split in halves: an estimate that rounds differently in its two halves is
    not stable, and one whose distance to the nearest integer plus four standard errors
    reaches 0.5 is not sure; both make the aircraft abstain (Step 4 turns that into a retry).
    Nor is one whose gaps ahead and behind differ on the window's mean (``_unequal_m``): the
    spacing is not equal there, so L / n need not be the local gap.
    The standard error comes from batch means over blocks of ``block_s``: radar noise is
    independent scan to scan, but the gaps themselves wander over seconds, and block means
    see both without assuming either.
    """

    curve_length_m: float
    window_start_s: float
    window_end_s: float
    block_s: float = 2.0
    missing: int = 0
    alone: int = 0  # scans of ``missing`` on which neither neighbour was seen
    _pair: _MeanGap = field(init=False)
    _span: _MeanGap = field(init=False)
    _skew: _MeanGap = field(init=False)

    def __post_init__(self) -> None:
        mid_s = 0.5 * (self.window_start_s + self.window_end_s)
        self._pair = _MeanGap(self.window_start_s, mid_s, self.block_s)
        self._span = _MeanGap(self.window_start_s, mid_s, self.block_s)
        self._skew = _MeanGap(self.window_start_s, mid_s, self.block_s)

    def add(self, t_s: float, gap_front_m: float, gap_behind_m: float,
            span_front_m: float = math.inf, span_behind_m: float = math.inf, alone: bool = False) -> None:
        """One scan: the gaps to the neighbours and (inf if unseen) the distances to the second ones.

        ``alone``: the radar saw no neighbour on either side (not merely a gap skipped as an outlier).
        """
        if not self.window_start_s <= t_s < self.window_end_s:
            return
        if not (math.isfinite(gap_front_m) and math.isfinite(gap_behind_m)):
            self.missing += 1
            self.alone += alone
            return
        self._pair.add(t_s, 0.5 * (gap_front_m + gap_behind_m))
        self._skew.add(t_s, gap_front_m - gap_behind_m)
        if math.isfinite(span_front_m) and math.isfinite(span_behind_m):
            self._span.add(t_s, 0.25 * (span_front_m + span_behind_m))

    def estimate(self, max_gap_m: float, alone_means_too_long: bool = False) -> CountEstimate:
        """n and whether it can be trusted; ``curve_too_long`` says why it cannot, where it is the curve.

        A neighbour out of radar range means the curve is too long for the fleet once the
        fleet had Lemma 2's window to spread. After an optimistic window (``alone_means_too_long``)
        it may only mean the fleet has not spread yet: a bunch still spreading has a neighbour
        out of range at each of its ends, but no aircraft of it is alone. Alone (neither
        neighbour seen on most scans) is what a curve too long for the fleet leaves once its
        chains have stretched to the radar range and broken, so only that, or gaps near the
        range, says "too long" then.
        """
        pair = self._pair
        total = pair.total
        alone = self.alone > 0.5 * (total + self.missing)
        too_long = alone or not alone_means_too_long
        if pair.counts[0] == 0 or pair.counts[1] == 0:
            return CountEstimate(None, None, False, "no neighbour pair seen in a half of the window", curve_too_long=too_long)
        if self.missing > total:
            return CountEstimate(None, None, False, f"a neighbour was missing in {self.missing} scans", curve_too_long=too_long)
        pair_mean = pair.mean_m()
        if pair_mean > max_gap_m:
            return CountEstimate(None, self.curve_length_m / pair_mean, False,
                                 f"gap {pair_mean:.1f} m too close to radar range", curve_too_long=True)
        span = self._span
        use = span if span.total >= SPAN_COVERAGE * total and min(span.counts) > 0 else pair
        mean = use.mean_m()
        raw = self.curve_length_m / mean
        if len(use.blocks) < 4:
            return CountEstimate(None, raw, False, f"only {len(use.blocks)} blocks of samples")
        standard_error = raw * use.standard_error_m() / mean
        halves = [self.curve_length_m / (use.sums[h] / use.counts[h]) for h in (0, 1)]
        n = round(raw)
        if n < 2:
            return CountEstimate(None, raw, False, f"n = {raw:.2f} < 2", curve_too_long=True)
        if any(round(h) != n for h in halves):
            return CountEstimate(None, raw, False, f"n unstable over the window ({halves[0]:.2f}, {halves[1]:.2f})")
        distance = abs(raw - n)
        basis = "span" if use is span else "pair"
        if distance > 0.3 or distance + 4.0 * standard_error >= 0.5:
            return CountEstimate(None, raw, False, f"n = {raw:.2f} +- {standard_error:.2f} ({basis}) not clearly an integer",
                                 standard_error, basis)
        unequal_m = self._unequal_m()
        if distance + 4.0 * standard_error + raw * unequal_m / (2.0 * pair_mean) >= 0.5:
            return CountEstimate(None, raw, False, f"gaps ahead and behind differ by {unequal_m:.1f} m beyond their noise: "
                                 f"spacing not equal, n = {raw:.2f} not sure", standard_error, basis)
        return CountEstimate(n, raw, True, f"n = {raw:.3f} +- {standard_error:.3f} ({basis})", standard_error, basis)

    def _unequal_m(self) -> float:
        """How much the window's mean gaps ahead and behind differ beyond twice their standard error.

        The count assumes Step 3 equalised the spacing; where it has not (a short window, a
        wind the windows were not planned for), the gaps round the curve differ, and each
        aircraft's own gaps can be steady, so its n is sure, and wrong: L / n is the fleet's
        mean gap, not this aircraft's. Where the gaps change round the curve, they differ
        ahead and behind somewhere, so those aircraft count the difference against their
        margin (its half is how far the local mean may stand from the fleet's), abstain,
        and the check sends the fleet round again. Only the difference the noise cannot
        explain counts (block means, as for n).
        """
        skew = self._skew
        if len(skew.blocks) < 2:
            return 0.0
        return max(0.0, abs(skew.mean_m()) - 2.0 * skew.standard_error_m())
