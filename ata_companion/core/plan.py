"""The fleet's common plan: every curve, window and bound, derived from the mission alone.

Nothing here depends on what an aircraft has seen, so every aircraft computes bit-identical
plans; that shared arithmetic is the only coordination the fleet has after the trigger.

Per iteration k (all times common GPS time, from ``t_start_s`` = t_k):

    transit  [t_k, +T_t)       fly to Q_k (Lemma 1's bound from the farthest start, with slack)
    spacing  [.., +T_space)     the paper's bang-bang law for Lemma 2's L_k / ((k_up-1) v_f), or
                                on a curve's first flight for a share of it (``full`` False)
    polish   [.., +T_polish)    the proportional law; its last T_measure estimate n
    check    [.., +T_check)     decided aircraft fly Q'_k the other way and count traffic on
                                Q_k from ``t_count_s``, when every one of them has turned
                                round, until each has met every aircraft holding Q_k;
                                no traffic: the allocation holds, and the plan ends at ``t_end_s``
    recheck  [t_end, t_retry)   only after a failed check, and only if Q_k has an inner curve
                                Q''_k: aircraft unsure of n fly Q''_k the other way, those
                                whose curve looked too long (a neighbour out of range) hold Q_k,
                                and from ``t_recount_s`` everyone off Q_k counts traffic on it.
                                Traffic means the curve is too long: shrink it; none means
                                only noise stood in the way: fly the same curve again
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import LinearRing, Polygon

from ata_companion.core import geometry, guidance
from ata_companion.core.config import MissionSpec
from ata_companion.core.curve import ClosedCurve
from ata_companion.core.spacing import airframe_speed_band

TRANSIT_SLACK = 1.15
"""Lemma 1 bounds the Dubins path; tracking it takes a little longer (and starts off it)."""

AREA_GRID_CELLS = 96
"""The area is sampled on a grid this many cells across its longer side to find the point
farthest from a curve (the distance to a curve changes by at most the distance moved, so
one cell more than the farthest sample bounds every point of the area)."""

RING_SIMPLIFY_M = 1.0
"""Q_k is simplified to within this for the distance search (added back to the distance)."""

CURVE_TRACKING_M = 10.0
"""How far off a curve an aircraft that tracks it may be (the curves' own tolerance)."""

TURN_ROUND_SAMPLES = 24
"""Start points along Q_k at which the turn-round onto Q'_k (or Q''_k) is planned to size its window."""

TURN_ROUND_MARGIN_RADII = 1.0
"""Added to the longest sampled turn-round, in planning radii: a start between the samples,
or off the curve by its tracking error, may need a slightly longer path."""

OPTIMISTIC_SPACING_FRACTION = 1.0 / 3.0
"""A curve's first flight spaces for this share of Lemma 2's window (its second, the whole).

Lemma 2's window is the worst case, a fleet arriving on Q_k in one bunch; a fleet that
starts scattered arrives scattered and is equally spaced by T* (the centralised minimum),
measured on the built-in mission at a median of 0.19 and at most 0.35 of Lemma 2's window.
If the fleet is not spaced by the decision some aircraft are unsure, the check fails, and the
fleet flies the same curve again with the whole window (``CurvePlan.full``)."""

COUNT_CLOSING_FRACTION = 0.9
"""Share of 2 v_f at which a counter on Q'_k and a holder on Q_k are assumed to close.

Both fly v_f over the ground (the fixed wings make good their ground speed in the wind
estimate), the counter one way and the holder the other; gusts and the tracking law take a
few per cent off, never a tenth."""


@dataclass(frozen=True, slots=True)
class CurvePlan:
    """One iteration's curves and windows."""

    iteration: int
    curve: ClosedCurve
    grown: ClosedCurve
    t_start_s: float
    t_spacing_s: float
    t_polish_s: float
    t_measure_s: float
    t_check_s: float
    t_count_s: float
    t_end_s: float
    inner: ClosedCurve | None
    t_recount_s: float
    t_retry_s: float
    polish_gain_1_s: float
    """Where the polish gain starts on this curve (``polish_gain_1_s``), planned once with the windows."""
    full: bool = True
    """Lemma 2's whole spacing window (a curve flown again), or the optimistic share (its first flight)."""

    @property
    def length_m(self) -> float:
        return self.curve.length_m


def transit_turn_radius_m(spec: MissionSpec) -> float:
    """Dubins radius for flying at v_f between curves: Lemma 1's v_f / w_max, with the margin."""
    vehicle = spec.vehicle
    return vehicle.cruise_speed_m_s / vehicle.max_yaw_rate_rad_s * spec.ata.turn_radius_margin


def lemma_1_window_s(spec: MissionSpec) -> float:
    """Lemma 1: 4 pi / w_max + diagonal / v_f, on the planning radius, plus tracking slack.

    A bound on flying between any two configurations in the area's bounding box: the
    transit window before it followed the curve, and still the bound on reaching a subtask.
    """
    v_f = spec.vehicle.cruise_speed_m_s
    lemma_1 = (4.0 * math.pi * transit_turn_radius_m(spec) + spec.area_diagonal_m) / v_f
    return TRANSIT_SLACK * lemma_1


def transit_window_s(spec: MissionSpec, length_m: float | None = None, from_length_m: float | None = None) -> float:
    """Step 2's window onto the curve of ``length_m``: Lemma 1 with the farthest start, not the diagonal.

    Step 2 does not fly between two given configurations but from wherever an aircraft is to
    the nearest point of Q_k (``guidance.entry_path`` takes the best entry way point), so
    Lemma 1's diagonal can be replaced by the distance from the farthest place an aircraft
    can start to Q_k: 4 pi r_w + d_far, with the same tracking slack. At t0 an aircraft can
    be anywhere in the area, or in the mission's launch area if it names one (and on the
    subtask trajectories, after a re-trigger); after a curve (``from_length_m``) every aircraft is on that
    curve, its grown curve Q' or its inner curve Q''. Never longer than Lemma 1 on the
    diagonal, which is what ``length_m`` None gives. Measured on the built-in mission's
    2700 m curve, 32 aircraft: the last arrival 47-61 s after t0 over 20 seeds, against a
    window of 132 s (267 s on the diagonal).
    """
    lemma_1 = lemma_1_window_s(spec)
    if length_m is None:
        return lemma_1
    far_m = farthest_start_m(spec, length_m, from_length_m)
    v_f = spec.vehicle.cruise_speed_m_s
    return min(lemma_1, TRANSIT_SLACK * (4.0 * math.pi * transit_turn_radius_m(spec) + far_m) / v_f)


@lru_cache(maxsize=8)
def _start_samples_m(spec: MissionSpec) -> tuple[np.ndarray, float]:
    """Points covering where an aircraft can be at t0, and the distance within which they cover it.

    The area, or the mission's launch area if it has one (a grid inside it, its boundary
    and corners). With a launch area, the subtask trajectories too: a fleet re-triggered on
    station starts from them.
    """
    points, step_m = _polygon_samples_m(spec.launch_m if spec.launch_m is not None else spec.area_m)
    if spec.launch_m is None:
        return points, step_m
    trajectories = [ClosedCurve.from_polygon(s.trajectory_m, 1) for s in spec.subtasks]
    cover_m = max([step_m] + [0.5 * c.spacing_m for c in trajectories])
    return np.vstack([points, *(c.vertices_m for c in trajectories)]), cover_m


def _polygon_samples_m(vertices_m: tuple[tuple[float, float], ...]) -> tuple[np.ndarray, float]:
    """Points covering a polygon (a grid inside it, its boundary and corners) and the cover distance."""
    area = Polygon(vertices_m)
    x0, y0, x1, y1 = area.bounds
    step_m = max(x1 - x0, y1 - y0) / AREA_GRID_CELLS
    xs, ys = np.meshgrid(np.arange(x0, x1 + step_m, step_m), np.arange(y0, y1 + step_m, step_m))
    grid = np.column_stack([xs.ravel(), ys.ravel()])
    grid = grid[shapely.contains_xy(area, grid[:, 0], grid[:, 1])]
    boundary = area.exterior
    edge = [boundary.interpolate(d).coords[0] for d in np.arange(0.0, boundary.length, step_m)]
    points = np.vstack([grid, np.array(edge), np.array(vertices_m, dtype=float)])
    return points, step_m


@lru_cache(maxsize=256)
def farthest_start_m(spec: MissionSpec, length_m: float, from_length_m: float | None = None) -> float:
    """The farthest an aircraft can be from Q_k when Step 2 starts (an upper bound).

    ``from_length_m`` None: anywhere in the area, or the launch area (t0); else on the previous
    curve, its grown curve or its inner curve, to within ``CURVE_TRACKING_M``.
    """
    curve = curve_for(spec, length_m)
    assert curve is not None
    ring = LinearRing(curve.vertices_m).simplify(RING_SIMPLIFY_M)
    if from_length_m is None:
        points, cover_m = _start_samples_m(spec)
    else:
        previous = [c for c in (curve_for(spec, from_length_m), grown_for(spec, from_length_m), inner_for(spec, from_length_m))
                    if c is not None]
        points = np.vstack([c.vertices_m for c in previous])
        cover_m = 0.5 * max(c.spacing_m for c in previous) + CURVE_TRACKING_M
    return float(np.max(shapely.distance(shapely.points(points), ring))) + cover_m + RING_SIMPLIFY_M


def spacing_window_s(spec: MissionSpec, length_m: float, full: bool = True) -> float:
    """Lemma 2: Delta T_k = L_k / (v_high - v_low); ``full`` False: the optimistic first flight's share.

    In still air the two speeds are v_f and k_up v_f, the paper's (k_up - 1) v_f. A fixed
    wing in a wind holds only the narrower band of ``spacing.held_speed_band`` at every
    heading (built-in airframe, 5 m/s: 19-23 m/s, 4 m/s where still air gives 9), so the
    law closes gaps that much slower; the windows are planned for the mission's
    ``ata.planning_wind_m_s`` (the windows are common, so they cannot follow the wind each
    aircraft measures). Measured on the built-in mission in the ``wind`` profile (5 m/s),
    32 aircraft: planned for still air, 4 of 10 seeds allocated on the optimistic first
    flight (on station at 1,445 s, median); planned for 5 m/s, 10 of 10 (821 s).
    """
    lemma_2 = length_m / planned_band_width_m_s(spec)
    return lemma_2 if full else OPTIMISTIC_SPACING_FRACTION * lemma_2


def planned_band_width_m_s(spec: MissionSpec) -> float:
    """The spacing laws' v_high - v_low in the planning wind: (k_up - 1) v_f in still air and for a multirotor."""
    vehicle = spec.vehicle
    still_m_s = (vehicle.speed_up_factor - 1.0) * vehicle.cruise_speed_m_s
    wind_m_s = spec.ata.planning_wind_m_s
    band = airframe_speed_band(vehicle, wind_m_s) if wind_m_s > 0.0 else None
    if band is None:  # still air; a wind with no band is refused when the mission is loaded
        return still_m_s
    return band.high_m_s - band.low_m_s


MEASURE_SE_SQRT_S = 0.42
"""The n estimate's standard error over a window of T s is this / sqrt(T) times the radar's
noise in n per scan, n sigma_r / d_n: measured on the built-in mission (n = 32, 84 m gaps,
3 m radar, 10 scans per second) as +-0.05 over 90 s. A slower radar needs a longer window
(``ata.measure_s``)."""

MEASURE_TARGET_SE = 1.0 / 16.0
"""The measuring window is long enough for the densest fleet's estimate to reach this
standard error: four of them leave a quarter of the 0.5 to the next integer. For the
built-in mission's first curve (36 aircraft at d_min = 75 m) that is 91 s, the 90 s the
mission had as a fixed minimum; the copter mission's 180 m curve (fleet-size hint 4) 20 s."""

MIN_MEASURE_S = 10.0
"""Never shorter: the estimator needs four 2 s blocks in each half-window's batch means."""

MAX_NOISE_MEASURE_S = 90.0
"""The noise rule never asks more than this, the window the built-in mission's 3 m radar needs
on its first curve: a long curve, whose densest fleet would ask for far more (~ L^2), takes
its long window from ``measure_fraction`` of its long polish instead, as it always did."""

POLISH_SETTLE_FILTERS = 30.0
"""The polish runs this many gap-filter time constants before the measuring window starts:
the filters, the lowered gain and the phase steering settle (30 s with the 1 s filter)."""

SPAN_STIFFNESS = 5.0
"""How much faster the polish damps the longest spacing wave with both second neighbours
in range: the combined law's eigenvalue is (1 + 4) times the nearest-neighbour one."""

SPAN_NOISE_FACTOR = 0.5
"""The span of four gaps carries the same two range errors as the pair's two: half the noise in n."""


def polish_gain_1_s(spec: MissionSpec, length_m: float, full: bool = True) -> float:
    """The polish gain's start on a curve: ``ata.polish_gain_1_s``, lowered to what an autopilot
    that slews its speed setpoint can follow, but never below what the curve's slowest wave needs.

    An autopilot that moves its speed setpoint at ``vehicle.speed_slew_m_s2`` takes
    (k_up - 1) v_f / slew to cross the law's band (9 s for PX4 fixed wings, 1 m/s^2, across the
    built-in 18-27 m/s), and a law faster than that chases its own lag, in wind above all: the
    airspeed that holds a ground speed swings by the wind around every turn, which takes most
    of that slew already. So K <= slew / ((k_up - 1) v_f). But the polish lasts at most
    ``max_polish_fraction`` of Lemma 2's window, and the slowest wave of a dense fleet on a long
    curve needs a stiffer law to settle in it (``slowest_wave_s`` ~ 1 / K): the gain rises to
    that. In lockstep with PX4's slew on the built-in mission (every machine taking the airspeed
    it flies from the slew, ``AtaMachine._air_speed_at``): n = 8 in ``wind`` allocated 19 of 20
    seeds at 1/9 /s and 9 of 20 at 2 /s; 32 aircraft on 2,700 m without wind 8 of 11 at 1/9 /s
    (the rest at the iteration cap, "n unstable over the window") and 8 of 8 on the first curve
    with this rule (0.63-0.70 /s there, 0.25-0.28 /s on n = 8's 1,080 m). In wind they still
    take 6-8 curves at every gain tried: the slew cannot follow the airspeed a turn asks for.
    """
    gain_1_s = spec.ata.polish_gain_1_s
    vehicle = spec.vehicle
    if vehicle.speed_slew_m_s2 is None:
        return gain_1_s
    followed_1_s = vehicle.speed_slew_m_s2 / ((vehicle.speed_up_factor - 1.0) * vehicle.cruise_speed_m_s)
    if followed_1_s >= gain_1_s:
        return gain_1_s
    longest_polish_s = spec.ata.max_polish_fraction * spacing_window_s(spec, length_m)
    if not longest_polish_s > 0.0:
        return gain_1_s
    settling_1_s = followed_1_s * _slowest_wave_at_s(spec, length_m, full, followed_1_s) / longest_polish_s
    return min(gain_1_s, max(followed_1_s, settling_1_s))


def polish_gain_end(spec: MissionSpec, spans: bool, full: bool = True) -> float:
    """Where the polish gain ends, as a share of its start (``polish_gain_1_s``).

    With both second neighbours in range the law is about five times stiffer on long waves,
    so it ends lower, at ``polish_gain_end_span`` (measured with noise: n = 128 on 8.2 km
    needed 0.05 to decide). With the neighbours alone it ends at ``polish_gain_end`` after
    Lemma 2's whole window (n = 96 on 8.2 km, whose second neighbours are out of range,
    needed 0.15), and lower, at ``polish_gain_end_optimistic``, on a curve's optimistic first
    flight: there the fleets are those the curve was planned for, whose longest wave the
    lower gain still damps while it passes a third of the radar noise into the spacing. On
    the built-in mission (n = 32, ``sensors``) one aircraft of the 32 ended more than 0.3 from
    n on 3 of 20 seeds with 0.15, the fleet then flying the curve again; none did with 0.05.
    """
    ata = spec.ata
    if spans:
        return min(ata.polish_gain_end_span, ata.polish_gain_end_optimistic) if not full else ata.polish_gain_end_span
    return ata.polish_gain_end if full else ata.polish_gain_end_optimistic


def polish_window_s(spec: MissionSpec, length_m: float, full: bool = True) -> float:
    """T_polish: a share of the spacing window, and long enough for the slowest spacing mode.

    A nearest-neighbour law damps the longest wave of n aircraft at K (2 pi / n)^2 only, and
    under radar noise the bang-bang phase leaves that wave excited (its sign decisions see
    the local second difference, not the wave). So the polish lasts at least
    ``polish_decay`` e-folds of the slowest mode of any fleet the curve may carry
    (``slowest_wave_s``), but at most ``max_polish_fraction`` of Lemma 2's window, so the
    long first curves of an unknown fleet (mostly too long for it) do not cost hours.
    Measured at n = 128 on 8.2 km with noise: half of Lemma 2's window left every aircraft
    unsure of n; 1.0x of it, 3 of 128; 1.44x, none for one seed, 27 for another (which the
    lower end gain with second neighbours, ``polish_gain_end_span``, brought to none).

    It also holds the measuring window and ``POLISH_SETTLE_FILTERS`` gap-filter constants
    before it (or ``ata.min_polish_s`` if the mission sets one), and ``polish_fraction`` of
    this flight's spacing window (``full`` False: the optimistic share).
    """
    ata = spec.ata
    spacing_s = spacing_window_s(spec, length_m, full)
    longest_wave_s = min(slowest_wave_s(spec, length_m, full), ata.max_polish_fraction * spacing_window_s(spec, length_m))
    floor_s = ata.min_polish_s
    if floor_s is None:
        floor_s = noise_measure_s(spec, length_m) + POLISH_SETTLE_FILTERS * ata.gap_filter_s
    return max(floor_s, ata.polish_fraction * spacing_s, longest_wave_s)


def slowest_wave_s(spec: MissionSpec, length_m: float, full: bool = True) -> float:
    """``polish_decay`` e-folds of the slowest spacing mode of any fleet the curve may carry.

    The mode of n aircraft decays at K (2 pi / n)^2 with the neighbours alone, and
    ``SPAN_STIFFNESS`` times faster where the second neighbours are in radar range too (gaps
    below half the spacing limit), at the mean of the gain schedule flown (``polish_gain_end``). The densest fleet is L_k /
    d_min; the slowest mode is that fleet's, or the densest one whose second neighbours are
    out of range, whichever is slower: ~ L_k^2 either way.
    """
    return _slowest_wave_at_s(spec, length_m, full, polish_gain_1_s(spec, length_m, full))


def _slowest_wave_at_s(spec: MissionSpec, length_m: float, full: bool, gain_1_s: float) -> float:
    """``slowest_wave_s`` for a polish gain starting at ``gain_1_s``."""
    ata = spec.ata
    n_max = length_m / ata.min_spacing_m
    reach_m = ata.spacing_limit_fraction * spec.sensors.radar_range_m
    n_pairs = min(n_max, 2.0 * length_m / reach_m)  # the densest fleet without second neighbours
    slowest_s = 0.0
    ends = (polish_gain_end(spec, False, full), polish_gain_end(spec, True, full))
    for n, stiffness, end in ((n_pairs, 1.0, ends[0]), (n_max, SPAN_STIFFNESS, ends[1])):
        if n > n_pairs or stiffness == 1.0:
            mean_gain_1_s = gain_1_s * (1.0 + end) / 2.0
            if mean_gain_1_s > 0.0:
                slowest_s = max(slowest_s, ata.polish_decay * (n / (2.0 * math.pi)) ** 2 / (stiffness * mean_gain_1_s))
    return slowest_s


def noise_measure_s(spec: MissionSpec, length_m: float) -> float:
    """The window over which the densest fleet's n estimate reaches ``MEASURE_TARGET_SE``."""
    ata = spec.ata
    if ata.measure_s is not None:
        return ata.measure_s
    n_max = length_m / ata.min_spacing_m
    per_scan = n_max * spec.sensors.radar_sigma_m / ata.min_spacing_m
    if 2.0 * ata.min_spacing_m < ata.spacing_limit_fraction * spec.sensors.radar_range_m:
        per_scan *= SPAN_NOISE_FACTOR  # the densest fleet counts on the span
    return min(MAX_NOISE_MEASURE_S, max(MIN_MEASURE_S, (MEASURE_SE_SQRT_S * per_scan / MEASURE_TARGET_SE) ** 2))


def measure_window_s(spec: MissionSpec, length_m: float, full: bool = True) -> float:
    """T_measure: long enough for the radar noise in n, or ``measure_fraction`` of the polish.

    The radar noise in n = L / d_n grows as n^2 / L: a long curve carrying a large fleet
    needs the longer average its longer polish allows (at n = 128 on 8.2 km, 90 s left the
    standard error at 0.14 and every aircraft abstained). ``ata.measure_s``, if the mission
    sets it, replaces the noise's window.
    """
    ata = spec.ata
    return max(noise_measure_s(spec, length_m), ata.measure_fraction * polish_window_s(spec, length_m, full))


def reach_grown_s(spec: MissionSpec, length_m: float | None = None) -> float:
    """Bound on turning round onto Q'_k, rho outside Q_k.

    Without ``length_m``, the general bound ``_turn_round_s``; with it, the turn-round
    planned from points along this Q_k (``turn_round_m``), which is what the aircraft fly,
    never longer than the general bound. On the built-in mission's 2700 m curve the last
    decided aircraft reached Q'_k 20-21 s after the decision over 20 seeds: 30 s here, 63 s
    for the general bound.
    """
    general = _turn_round_s(spec, spec.grow_distance_m)
    if length_m is None:
        return general
    return min(general, _planned_turn_round_s(spec, turn_round_m(spec, length_m, inner=False)))


def reach_inner_s(spec: MissionSpec, length_m: float | None = None) -> float:
    """Bound on turning round onto Q''_k, which lies up to about sqrt(2) rho inside Q_k at corners."""
    general = _turn_round_s(spec, 2.0 * spec.grow_distance_m)
    if length_m is None or inner_for(spec, length_m) is None:
        return general
    return min(general, _planned_turn_round_s(spec, turn_round_m(spec, length_m, inner=True)))


def _planned_turn_round_s(spec: MissionSpec, longest_m: float) -> float:
    margin_m = TURN_ROUND_MARGIN_RADII * transit_turn_radius_m(spec)
    return TRANSIT_SLACK * (longest_m + margin_m) / spec.vehicle.cruise_speed_m_s


@lru_cache(maxsize=256)
def turn_round_m(spec: MissionSpec, length_m: float, *, inner: bool) -> float:
    """The longest turn-round path from Q_k onto Q'_k (or Q''_k), over ``TURN_ROUND_SAMPLES`` starts.

    The paths are the machine's own (``guidance.entry_path`` on the planning radius, inside
    the area), so the window follows the curve: near the area's edge the short way round
    would leave the area, and the aircraft loops inwards instead.
    """
    curve = curve_for(spec, length_m)
    target = inner_for(spec, length_m) if inner else grown_for(spec, length_m)
    assert curve is not None and target is not None
    radius_m = transit_turn_radius_m(spec)
    longest_m = 0.0
    for k in range(TURN_ROUND_SAMPLES):
        pose = curve.point_at(curve.length_m * k / TURN_ROUND_SAMPLES)
        longest_m = max(longest_m, guidance.entry_path(target, pose, radius_m, spec.area_m).length_m)
    return longest_m


def _turn_round_s(spec: MissionSpec, offset_m: float) -> float:
    """A Dubins path of at most 4 pi r + offset onto a parallel curve flown the other way."""
    v_f = spec.vehicle.cruise_speed_m_s
    return TRANSIT_SLACK * (4.0 * math.pi * transit_turn_radius_m(spec) + offset_m) / v_f


def count_window_s(spec: MissionSpec, grown_length_m: float) -> float:
    """Long enough for every counter on Q'_k to have met every aircraft holding Q_k.

    The paper's window is one lap of Q'_k: every point of Q_k is passed once. But what is
    counted is not a point but an aircraft holding Q_k at v_f, the other way round: the two
    close at 2 v_f, less the length Q'_k has over Q_k (a piece of Q'_k of length l projects
    onto at least l - (L' - L) of Q_k). A full relative lap, L_k, takes at most
    L'_k / (2 v_f); a radar range and ``COUNT_CLOSING_FRACTION`` on top. The built-in
    mission's 2700 m curve: 102 s where one lap took 184 s.
    """
    closing_m_s = 2.0 * COUNT_CLOSING_FRACTION * spec.vehicle.cruise_speed_m_s
    return (grown_length_m + spec.sensors.radar_range_m) / closing_m_s


@lru_cache(maxsize=64)
def largest_curve(spec: MissionSpec) -> ClosedCurve:
    """Q with L_max: Step 1's largest admissible curve, already shrunk by rho (so Q' fits)."""
    return geometry.largest_admissible_curve(
        spec.area_m,
        turn_radius_m=spec.turn_radius_m,
        margin_m=spec.ata.curve_margin_m,
        grow_distance_m=spec.grow_distance_m,
        direction=spec.ata.direction,
    )


@lru_cache(maxsize=256)
def curve_for(spec: MissionSpec, length_m: float) -> ClosedCurve | None:
    base = largest_curve(spec)
    if length_m >= base.length_m:
        return base
    return geometry.curve_of_length(base, length_m, spec.turn_radius_m)


@lru_cache(maxsize=256)
def grown_for(spec: MissionSpec, length_m: float) -> ClosedCurve:
    """Q'_k, flown the other way round (Step 4)."""
    curve = curve_for(spec, length_m)
    assert curve is not None
    grown = geometry.grown_curve(curve, spec.grow_distance_m)
    return ClosedCurve.from_polygon(grown.polygon, direction=-spec.ata.direction)


INNER_REACH_FRACTION = 0.8
"""Q''_k must come within this share of d_s of every point of Q_k, so its counters see all."""


@lru_cache(maxsize=256)
def inner_for(spec: MissionSpec, length_m: float) -> ClosedCurve | None:
    """Q''_k, flown the other way round (the recheck); None if Q_k has no admissible one."""
    curve = curve_for(spec, length_m)
    assert curve is not None
    return geometry.inner_curve(
        curve, spec.grow_distance_m, spec.turn_radius_m, INNER_REACH_FRACTION * spec.sensors.radar_range_m
    )


def first_length_m(spec: MissionSpec) -> float:
    """L_0: the largest curve, or min(L_max, 0.9 n_lo d_s) with a fleet-size hint."""
    l_max = largest_curve(spec).length_m
    hint = spec.ata.fleet_size_hint
    if hint is None:
        return l_max
    return min(l_max, 0.9 * hint * spec.sensors.radar_range_m)


def next_length_m(spec: MissionSpec, length_m: float) -> float:
    """L_{k+1} after a failed check.

    ``geometric`` (default): max(L_min, (d_min / d_s) L_k). If L_k was too long for the fleet
    (L_k > n d_s), the next spacing L_{k+1} / n is still above d_min; two or three curves
    reach a feasible one where the paper's L_k - d_s needs dozens. ``paper``: L_k - d_s.
    """
    if spec.ata.shrink == "paper":
        return length_m - spec.sensors.radar_range_m
    return max(min_length_m(spec), spec.ata.min_spacing_m / spec.sensors.radar_range_m * length_m)


HINT_CURVE_NOISE_FLIGHTS = 2
"""Flights of the hint's first curve, with Lemma 2's whole window, that may end "only noise"
before the fleet moves to L_max."""


def after_noise_m(spec: MissionSpec, length_m: float, noise_rechecks: int) -> float:
    """The curve after a recheck that found only noise: the same one, unless it is the hint's.

    ``fleet_size_hint`` bounds the fleet from below only, yet its first curve L_0 =
    0.9 n_lo d_s is planned (the polish, the measuring window) for at most L_0 / d_min
    aircraft, and every later curve is shorter. A fleet far denser than that sees every
    neighbour and still cannot pin n down: the spacing's wander in n grows with n, the
    window does not. Flying L_0 again does not help (n = 100 on the built-in mission's
    2700 m, 27 m gaps: 19, 65, 70 and 17 of the 100 decided on four flights), the largest
    curve does (all 100 on its first flight). So after ``HINT_CURVE_NOISE_FLIGHTS`` such
    flights of L_0 the fleet moves to the largest curve, and shrinks from there if that is
    too long. ``noise_rechecks`` counts the consecutive "only noise" rechecks of this length
    after flights with Lemma 2's whole window (an optimistic first flight may only have been
    too short).
    """
    largest_m = largest_curve(spec).length_m
    if noise_rechecks >= HINT_CURVE_NOISE_FLIGHTS and length_m == first_length_m(spec) < largest_m:
        return largest_m
    return length_m


def schedule_m(spec: MissionSpec) -> list[float]:
    """L_0, L_1, ...: every curve length the fleet may fly, up to the iteration cap."""
    lengths: list[float] = []
    length = first_length_m(spec)
    while len(lengths) < spec.ata.max_iterations and length >= min_length_m(spec):
        lengths.append(length)
        length = next_length_m(spec, length)
    return lengths


def longest_run_s(spec: MissionSpec) -> float:
    """An upper bound on the end of the last allowed iteration, from t0.

    The fleet may fly a curve again instead of shrinking it, so which curves it flies is not
    known in advance, only that each is one of the schedule's or, after the hint's first
    curve (``after_noise_m``), the largest or one shrunk from it: no run lasts longer than
    the iteration cap times the longest of them, rechecked.
    """
    longest_s = 0.0
    for length_m in (*schedule_m(spec), largest_curve(spec).length_m):
        curve_plan = plan_iteration(spec, 0, length_m, 0.0)
        if curve_plan is not None:
            longest_s = max(longest_s, curve_plan.t_retry_s)
    return spec.ata.max_iterations * longest_s


def reachable_lengths_m(spec: MissionSpec) -> list[float]:
    """Every curve length a fleet may fly, longest first: the schedule from L_0, the largest
    curve (``after_noise_m``) and the curves shrunk from it, each chain up to the iteration cap."""
    lengths = set(schedule_m(spec))
    length = largest_curve(spec).length_m
    for _ in range(spec.ata.max_iterations):
        if length < min_length_m(spec):
            break
        lengths.add(length)
        length = next_length_m(spec, length)
    return sorted(lengths, reverse=True)


def min_length_m(spec: MissionSpec) -> float:
    """The shortest curve still admissible: a circle of the planning turn radius, with 2 % slack."""
    return 2.0 * math.pi * spec.turn_radius_m * 1.02


def plan_iteration(
    spec: MissionSpec,
    iteration: int,
    length_m: float,
    t_start_s: float,
    from_length_m: float | None = None,
    full: bool = True,
) -> CurvePlan | None:
    """The plan of iteration k on a curve of length ``length_m``; None if no such curve fits.

    ``from_length_m``: the curve the fleet flew before (None at t0), which sizes the transit.
    ``full``: Lemma 2's whole spacing window; False for a curve's optimistic first flight.
    """
    curve = curve_for(spec, length_m)
    if curve is None:
        return None
    grown = grown_for(spec, length_m)
    t_spacing = t_start_s + transit_window_s(spec, length_m, from_length_m)
    t_polish = t_spacing + spacing_window_s(spec, curve.length_m, full)
    t_check = t_polish + polish_window_s(spec, curve.length_m, full)
    t_count = t_check + reach_grown_s(spec, length_m)
    t_end = t_count + count_window_s(spec, grown.length_m)
    inner = inner_for(spec, length_m)
    if inner is None:
        t_recount = t_retry = t_end
    else:
        t_recount = t_end + reach_inner_s(spec, length_m)
        t_retry = t_recount + count_window_s(spec, grown.length_m)
    return CurvePlan(
        iteration=iteration,
        curve=curve,
        grown=grown,
        t_start_s=t_start_s,
        t_spacing_s=t_spacing,
        t_polish_s=t_polish,
        t_measure_s=t_check - measure_window_s(spec, curve.length_m, full),
        t_check_s=t_check,
        t_count_s=t_count,
        t_end_s=t_end,
        inner=inner,
        t_recount_s=t_recount,
        t_retry_s=t_retry,
        polish_gain_1_s=polish_gain_1_s(spec, curve.length_m, full),
        full=full,
    )


def paper_bound_s(spec: MissionSpec) -> float:
    """The paper's convergence bound (6): ceil(L_0/d_s) (T_t + T_0 + (L_0 + 4 pi r_w + d_s)/v_f)."""
    l_0 = largest_curve(spec).length_m
    d_s = spec.sensors.radar_range_m
    v_f = spec.vehicle.cruise_speed_m_s
    r_w = v_f / spec.vehicle.max_yaw_rate_rad_s
    t_t = 4.0 * math.pi / spec.vehicle.max_yaw_rate_rad_s + spec.area_diagonal_m / v_f
    t_0 = spacing_window_s(spec, l_0)
    return math.ceil(l_0 / d_s) * (t_t + t_0 + (l_0 + 4.0 * math.pi * r_w + d_s) / v_f)
