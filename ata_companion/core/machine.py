"""The ATA state machine of one aircraft: sans-I/O, driven by ``observe`` and ``step``.

Theory of operation
-------------------
Every aircraft runs this machine with the same mission and the same start time t0 and sees
only its own navigation solution and its radar. Phases (``TRANSITIONS`` is the whole table):

    waiting     before t0: no setpoints (the autopilot keeps flying its own mode)
    transit     Step 2: a Dubins path to the common curve Q_k, then track it at v_f
    spacing     Step 3: the paper's bang-bang law on the radar gaps d_f, d_h, for a third of
                Lemma 2's window on a curve's first flight (optimistic), for all of it when the
                same curve is flown again
    polish      Step 3, fixed: a proportional law on filtered gaps kills the period-2 chatter;
                its last T_measure estimate n = L_k / d_n; at its end the aircraft decides
                or abstains (``Decision``)
    check_grown Step 4, decided: fly the grown curve Q'_k the other way and count aircraft
                still moving along Q_k from the common count start
    check_hold  Step 4, abstained: keep flying Q_k at v_f, which is what tells the others
    recheck_*   after a failed check only: was the curve too long, or was it noise? Aircraft
                whose neighbour was out of range hold Q_k (``recheck_hold``), those only unsure
                of n fly the inner curve Q''_k the other way (``recheck_inner``), the decided
                ones stay on Q'_k (``recheck_grown``); everyone off Q_k counts traffic on it
    to_subtask  the check passed: fly to the subtask trajectory and take the slot of the
                subtask's train (``core.station``: lined up where its members join)
    on_station  in the slot (the null subtask holds on Q'_k)
    failed      the common "cannot allocate" outcome: keep flying the last curve

Rules that make the fleet agree without talking:
- Every window is a function of the mission and t0 only (``plan.py``), so all aircraft switch
  phase at the same GPS time whatever they saw.
- An aircraft decides only when it is sure: both neighbours seen, the gap clearly below the
  radar range, n stable over the window and clearly an integer, and its own arc-length
  position l_c outside a noise margin of every slot boundary. Anything else is an abstention,
  and an abstainer on Q_k is exactly what makes every decided aircraft see "not established"
  in Step 4. So ambiguity turns into a common retry, never into a silent wrong allocation.
- Intervals on the curve are half-open ([C_i d, C_{i+1} d)), so a boundary aircraft belongs
  to exactly one subtask.
- After a failed check every aircraft moves to the same next curve: a shorter one
  (``next_length_m``) if anyone saw a neighbour out of radar range, which the recheck makes
  common knowledge, else the same one again, since shrinking a curve that was only noisy
  crowds the fleet; the hint's first curve, only noisy on two flights with Lemma 2's whole
  window, gives way to the largest
  (``after_noise_m``: the fleet is denser than that curve was planned for). When the next
  curve is inadmissible or the iteration cap is reached, every aircraft fails the same way.
- A curve's first flight is optimistic: its spacing window fits a fleet that arrived
  scattered, not one bunch. After it, a neighbour out of range may only mean the fleet has not
  spread yet, so only an aircraft that saw no neighbour at all (or gaps near the radar range)
  holds Q_k in the recheck and makes the fleet shrink; anything else flies the same curve
  again with Lemma 2's whole window, where the paper's guarantee holds again. A curve flown
  again is always flown with the whole window.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from functools import lru_cache
from typing import TypeVar


from ata_companion.core import guidance, plan, station
from ata_companion.core.allocation import Allocation, allocate
from ata_companion.core.config import MissionSpec
from ata_companion.core.curve import ClosedCurve
from ata_companion.core.dubins import DubinsPath
from ata_companion.core.spacing import (
    CountEstimator,
    GapFilter,
    SpeedBand,
    bang_bang_speed,
    compromise_speed,
    airframe_speed_band,
    phase_steering_speed,
    polish_speed,
)
from ata_companion.core.types import (
    Assigned,
    CheckResult,
    Contacts,
    Decision,
    Failed,
    MemberLost,
    Output,
    OwnState,
    PhaseChanged,
    Pose,
    Setpoint,
)
from ata_companion.core.watch import FormationWatch

_T = TypeVar("_T")

WAITING = "waiting"
TRANSIT = "transit"
SPACING = "spacing"
POLISH = "polish"
CHECK_GROWN = "check_grown"
CHECK_HOLD = "check_hold"
RECHECK_GROWN = "recheck_grown"
RECHECK_INNER = "recheck_inner"
RECHECK_HOLD = "recheck_hold"
TO_SUBTASK = "to_subtask"
ON_STATION = "on_station"
FAILED = "failed"

TRANSITIONS: dict[str, frozenset[str]] = {
    WAITING: frozenset({TRANSIT, FAILED}),
    TRANSIT: frozenset({SPACING, FAILED}),
    SPACING: frozenset({POLISH}),
    POLISH: frozenset({CHECK_GROWN, CHECK_HOLD}),
    CHECK_GROWN: frozenset({TO_SUBTASK, ON_STATION, RECHECK_GROWN, TRANSIT, FAILED}),
    CHECK_HOLD: frozenset({RECHECK_INNER, RECHECK_HOLD, TRANSIT, FAILED}),
    RECHECK_GROWN: frozenset({TRANSIT, FAILED}),
    RECHECK_INNER: frozenset({TRANSIT, FAILED}),
    RECHECK_HOLD: frozenset({TRANSIT, FAILED}),
    TO_SUBTASK: frozenset({ON_STATION}),
    ON_STATION: frozenset(),
    FAILED: frozenset(),
}

STALE_FIX_S = 1.0
"""A navigation solution older than this is not used to decide anything."""

MAX_STALE_FRACTION = 0.25
"""An aircraft abstains if its fix was stale for more than this share of the measuring window.

A GPS receiver that loses lock for a couple of seconds (1 % of seconds, in the ``sensors``
fault profile) would otherwise make most of a fleet abstain on every curve: over a 90 s
window most aircraft see one. The n estimate comes from the radar, which keeps scanning;
l_c is averaged over ten seconds of fixes; so a short outage costs samples, not the decision.
"""

MAX_DECISION_FIX_AGE_S = 5.0
"""The fix l_c is extrapolated from at the decision may be this old (an outage of a few s)."""

WIND_FILTER_S = 20.0
"""Time constant of the mean wind estimate, which sets the spacing laws' speed band."""

GUST_FILTER_S = 2.0
"""Time constant of the wind the airspeed is commanded against: it follows the gusts.

A gust moves the whole air mass, but each aircraft feels it along its own track, so against
the mean wind alone the fleet's ground speeds differ by the gust's projection on each
heading. Round a closed curve that projection is one cosine of the heading: it drives the
formation's longest spacing wave, which the nearest-neighbour law damps only at
4 K sin^2(pi / n). 32 fixed wings on 2,700 m in 5 m/s with 1.5 m/s gusts (5 s) against a
20 s estimate: that wave reached 3.4 m of 84 m and n wandered by 3 % over the measuring
window, where it must hold to 1 %. Commanded against a 2 s estimate, the ground speed is
what the law asked for within the gust's change over about 2 s. With an autopilot whose
airspeed lags the command by tau, the estimate takes that lag for wind and the two make a
damped loop (damping 0.5 sqrt(2 s / tau)): the ground speed still settles on the command.
"""

STATION_TOLERANCE_M = 5.0
"""In the slot when within this of it along and across the subtask trajectory."""

SLOT_GAIN_1_S = 0.2
"""Speed change per metre of slot error (a 5 s time constant on the slot error)."""


STATION_GAP_FRACTION = 0.5
"""On station a subtask's members fly as a train at most this share of d_s apart.

Spread evenly round a long trajectory they would be out of each other's radar (the built-in
mission's largest subtask: 12 members on 2,470 m, 205 m apart with d_s = 150 m), and a member
lost on station would leave a hole nobody sees. Closer, each sees the one it follows, so the
others can report it (``core.watch``); the train still sweeps the whole trajectory each lap.
"""

STATION_SETTLE_S = 20.0
"""After the last member can have reached its slot, before the station watch starts."""

COUNT_TRACK_S = 1.0
"""Step 4 counts a track only once it has been followed this long (ten radar scans)."""

COUNT_ADVANCE_FRACTION = 0.5
"""... and only if it advanced along Q_k at this share of v_f on average over that time."""

COUNT_COAST_S = 0.5
"""A track survives this long without a radar return: a radar misses one scan in ten."""

COUNT_SEEN_FRACTION = 0.6
"""... and must have been seen on this share of the scans since it began: an aircraft is seen on
nine in ten, while false tracks (0.2 a scan in the ``sensors`` profile) that a coasting gate
strings together are seen on three in ten."""


class ProtocolError(Exception):
    """A transition the table does not allow: a bug in the machine, never a flight event."""


@dataclass(slots=True)
class _Route:
    """Where the aircraft is steering: an optional Dubins entry path, then a closed curve."""

    curve: ClosedCurve
    path: DubinsPath | None
    path_progress_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Diagnostics:
    """What the harnesses plot; never needed to fly."""

    gap_front_m: float
    gap_behind_m: float
    s_m: float
    cross_track_m: float


class AtaMachine:
    """One aircraft's ATA algorithm. Feed it observations; ask it for outputs at ``now_s``."""

    def __init__(self, mission: MissionSpec, t0_s: float) -> None:
        self.mission = mission
        self.t0_s = t0_s
        self.phase = WAITING
        self.iteration = 0
        self.plan: plan.CurvePlan | None = None
        self.allocation: Allocation | None = None
        self.subtask_id: str | None = None
        self.rank = 0
        self.members = 0
        self._own: OwnState | None = None
        self._route: _Route | None = None
        self._length_m = plan.first_length_m(mission)
        self._noise_rechecks = 0  # consecutive "only noise" rechecks of this length after a whole window
        self._outputs: list[Output] = []
        self._gap_front_m = math.inf
        self._gap_behind_m = math.inf
        jump_m = 5.0 * mission.sensors.radar_sigma_m + 3.0
        self._filters = tuple(GapFilter(sign, mission.ata.gap_filter_s, reset_jump_m=jump_m) for sign in (1.0, -1.0, 1.0, -1.0))
        self._counter_estimator: CountEstimator | None = None
        self._stale_s = 0.0  # stale-fix time in this curve's measuring window
        self._last_step_s: float | None = None
        self._wind_m_s = (0.0, 0.0)  # mean (east, north), from ground velocity minus air velocity
        self._gust_wind_m_s = (0.0, 0.0)  # the same, following the gusts
        self._window_wind: tuple[float, float, float, float] = (math.nan, 0.0, 0.0, 0.0)  # (t_measure_s, s, e*s, n*s)
        # The airspeed the autopilot flies (``_air_speed_at``): at _air_speed_t_s, and the command since.
        self._air_speed_m_s: float | None = None
        self._air_speed_t_s = 0.0
        self._air_command_m_s = 0.0
        self._position = _AlongTrackSmoother()
        self._check_counter = 0
        # Step 4's tracks on Q_k: (x_m, y_m, s_m, t_s last seen, s_m, t_s and scan first seen, hits, counted)
        self._tracks: list[tuple[float, float, float, float, float, float, int, int, bool]] = []
        self._scans_counted = 0
        self._decision: Decision | None = None  # this curve's, once taken
        self._station_curve: ClosedCurve | None = None
        self._train: station.Train | None = None
        self._station_gap_m = 0.0
        self._station_watch: FormationWatch | None = None
        self.station_watch_from_s = math.inf  # when every member of my subtask can be in its slot
        self._reported_lost = False
        self._station_speed_m_s = mission.vehicle.cruise_speed_m_s
        self._located: tuple[ClosedCurve | None, float, float, tuple[float, float]] = (None, math.nan, math.nan, (0.0, 0.0))
        self._band_m = band_m(mission)
        prepare_curves(mission)

    # -- inputs ---------------------------------------------------------------------------

    def observe(self, item: OwnState | Contacts) -> None:
        if isinstance(item, OwnState):
            self._observe_own(item)
        elif isinstance(item, Contacts):
            self._observe_contacts(item)
        else:
            raise TypeError(f"cannot observe {type(item).__name__}")

    def _observe_own(self, own: OwnState) -> None:
        if self._own is not None and own.t_s < self._own.t_s:
            return  # out of order: keep the newer fix
        previous, self._own = self._own, own
        self._estimate_wind(previous, own)
        if self.plan is not None and self.phase in (SPACING, POLISH):
            s_m, _ = self._locate(self.plan.curve, own.x_m, own.y_m)
            self._position.add(own.t_s, s_m, own.speed_m_s, self.plan.curve.length_m)

    def _estimate_wind(self, previous: OwnState | None, own: OwnState) -> None:
        """The wind a fixed wing flies in: its ground velocity (GPS) minus its air velocity.

        The air velocity is the airspeed the autopilot flies along the nose (``_air_speed_at``);
        a multirotor's velocity loop holds ground velocity itself, so it needs no estimate. Two
        filters of the same samples: the mean wind (``WIND_FILTER_S``) sets the speed band, the
        gusty one (``GUST_FILTER_S``) the airspeed.
        """
        vehicle = self.mission.vehicle
        if not vehicle.fixed_wing or own.course_rad is None or previous is None:
            return
        dt_s = own.t_s - previous.t_s
        air_speed_m_s = self._air_speed_at(own.t_s)
        if air_speed_m_s is None or not 0.0 < dt_s <= STALE_FIX_S:
            return
        sample_e = own.speed_m_s * math.cos(own.course_rad) - air_speed_m_s * math.cos(own.heading_rad)
        sample_n = own.speed_m_s * math.sin(own.course_rad) - air_speed_m_s * math.sin(own.heading_rad)
        gain = -math.expm1(-dt_s / WIND_FILTER_S)
        e, n = self._wind_m_s
        self._wind_m_s = (e + gain * (sample_e - e), n + gain * (sample_n - n))
        gain = -math.expm1(-dt_s / GUST_FILTER_S)
        e, n = self._gust_wind_m_s
        self._gust_wind_m_s = (e + gain * (sample_e - e), n + gain * (sample_n - n))
        current = self.plan
        if self.phase == POLISH and current is not None and current.t_measure_s <= own.t_s < current.t_check_s:
            start_s, seconds, sum_e, sum_n = self._window_wind
            if start_s != current.t_measure_s:
                start_s, seconds, sum_e, sum_n = current.t_measure_s, 0.0, 0.0, 0.0
            self._window_wind = (start_s, seconds + dt_s, sum_e + sample_e * dt_s, sum_n + sample_n * dt_s)

    def _air_speed_at(self, t_s: float) -> float | None:
        """The airspeed the autopilot flies at ``t_s``: the last command, reached at the
        mission's ``vehicle.speed_slew_m_s2`` (at once without one); None before any command.

        Taking the command itself for the airspeed while the autopilot still slews to it reads
        the difference as wind: PX4 fixed wings move at 1 m/s^2, so a 3 m/s change is a 3 m/s
        gust for three seconds, which the gust filter (2 s) passes into the next airspeed
        command and the law chases. 32 aircraft on the built-in 2,700 m curve, every autopilot
        slewing and no wind, then estimated n between 31.0 and 32.3 over a measuring window and
        abstained curve after curve to the iteration cap.
        """
        if self._air_speed_m_s is None:
            return None
        slew_m_s2 = self.mission.vehicle.speed_slew_m_s2
        if slew_m_s2 is None:
            return self._air_command_m_s
        reach_m_s = slew_m_s2 * max(0.0, t_s - self._air_speed_t_s)
        return min(max(self._air_command_m_s, self._air_speed_m_s - reach_m_s), self._air_speed_m_s + reach_m_s)

    def _measured_wind_m_s(self) -> float:
        """The mean wind speed over this curve's measuring window (the 20 s one without it)."""
        start_s, seconds, sum_e, sum_n = self._window_wind
        if start_s != self._planned().t_measure_s or seconds <= 0.0:
            return math.hypot(*self._wind_m_s)
        return math.hypot(sum_e, sum_n) / seconds

    def speed_band(self) -> SpeedBand | None:
        """The ground speeds the spacing laws use: [v_f, k_up v_f], in a wind cut to those the
        airframe holds at every heading (``spacing.held_speed_band``); None: no such speed."""
        return airframe_speed_band(self.mission.vehicle, math.hypot(*self._wind_m_s))

    def _law_band(self) -> SpeedBand:
        """``speed_band``, or in a wind too strong for any (the aircraft will abstain) the one
        ground speed least out of reach (``spacing.compromise_speed``)."""
        band = self.speed_band()
        if band is not None:
            return band
        vehicle = self.mission.vehicle
        speed = compromise_speed(vehicle.cruise_speed_m_s, vehicle.speed_up_factor, vehicle.min_speed_m_s, vehicle.max_speed_m_s)
        return SpeedBand(speed, speed)

    def _air_setpoint(self, setpoint: Setpoint, own: OwnState) -> tuple[float, float]:
        """The airspeed and yaw rate that make good the guidance's ground speed and course rate.

        The spacing law and the count live in ground distances (radar, GPS), so what the
        fleet must equalise is ground speed: a fixed wing at a constant airspeed is slowed
        upwind and hurried downwind, which bunches the formation into a standing wave that no
        measuring window averages away. The airspeed is the one that gives the ground speed
        along the track in the estimated wind, within the airframe's envelope (a wind it
        cannot make good is flown at the limit).

        The guidance steers the track, and the tracking law's yaw rate is a course rate; but
        the nose turns, and in a wind the track turns at a cos(crab) / v_g of the nose's rate
        (a the airspeed): slower downwind, faster upwind. Commanded as it is, that turns
        downwind corners wide and upwind corners tight by metres, and on a corner the
        arc-length speed is v / (1 - kappa x) for a track x inside the curve, so the gaps get a
        pattern locked to the wind (64 aircraft in 5 m/s: 1.4 % short at the downwind corner,
        more than n = L / d_n tolerates). So the rate is scaled by v_g / (a cos(crab)).
        """
        vehicle = self.mission.vehicle
        if not vehicle.fixed_wing:
            return setpoint.speed_m_s, setpoint.yaw_rate_rad_s
        track = own.heading_rad if own.course_rad is None else own.course_rad
        cos_t, sin_t = math.cos(track), math.sin(track)
        e, n = self._gust_wind_m_s
        tail_m_s = e * cos_t + n * sin_t
        cross_m_s = n * cos_t - e * sin_t
        ground = setpoint.speed_m_s
        air = min(vehicle.max_speed_m_s, max(vehicle.min_speed_m_s, math.hypot(ground - tail_m_s, cross_m_s)))
        air_along = math.sqrt(max(air * air - cross_m_s * cross_m_s, 0.01 * air * air))  # a cos(crab)
        made_good = tail_m_s + air_along
        w_max = vehicle.max_yaw_rate_rad_s
        yaw = min(w_max, max(-w_max, setpoint.yaw_rate_rad_s * made_good / air_along))
        return air, yaw

    def _locate(self, curve: ClosedCurve, x_m: float, y_m: float) -> tuple[float, float]:
        """``curve.locate``, remembered for the last point asked.

        A control period locates the own fix on the same curve up to four times (the
        along-track smoother, the gaps, the phase steering, the tracking law): one search.
        """
        last_curve, last_x, last_y, located = self._located
        if curve is last_curve and x_m == last_x and y_m == last_y:
            return located
        located = curve.locate(x_m, y_m)
        self._located = (curve, x_m, y_m, located)
        return located

    def _observe_contacts(self, scan: Contacts) -> None:
        own = self._own
        if own is None or self.plan is None or scan.t_s - own.t_s > STALE_FIX_S:
            return
        if self.phase in (SPACING, POLISH, CHECK_HOLD):
            x0, y0 = _extrapolate(own, scan.t_s)
            self._update_gaps(scan.t_s, x0, y0, self._along_curve(scan, x0, y0), own.speed_m_s)
        elif self.phase == CHECK_GROWN and scan.t_s >= self.plan.t_count_s:
            self._count_traffic(scan.t_s, self._along_curve(scan, *_extrapolate(own, scan.t_s)))
        elif self.phase == ON_STATION and scan.t_s >= self.station_watch_from_s and self._station_curve is not None:
            self._watch(self._station_watch, self._station_curve, scan, *_extrapolate(own, scan.t_s))
        elif self.phase in (RECHECK_GROWN, RECHECK_INNER) and scan.t_s >= self.plan.t_recount_s:
            self._count_traffic(scan.t_s, self._along_curve(scan, *_extrapolate(own, scan.t_s)))

    def _watch(self, watch: FormationWatch | None, curve: ClosedCurve, scan: Contacts, x0: float, y0: float) -> None:
        """Feed a formation watch: my arc length and the others' on the formation's curve.

        Only on station: on Q'_k the arc gaps are not the same from one aircraft to the next
        (a convex corner of Q_k stretches the grown curve by rho times its turn), so no gap
        there says "a member is missing"; the subtask's train, at a known gap, does.
        """
        if watch is None:
            return
        s_own, cross_m = self._locate(curve, x0, y0)
        others = curve.within_band([x0 + dx for dx in scan.dx_m], [y0 + dy for dy in scan.dy_m], self._band_m)
        watch.add(scan.t_s, s_own, [s_m for _, _, s_m in others], on_curve=abs(cross_m) < self._band_m)

    def _along_curve(self, scan: Contacts, x0: float, y0: float) -> list[tuple[float, float, float]]:
        """(x, y, s) of the scan's contacts inside the band around Q_k; the others fly elsewhere."""
        return self._planned().curve.within_band([x0 + dx for dx in scan.dx_m], [y0 + dy for dy in scan.dy_m], self._band_m)

    def _update_gaps(
        self, t_s: float, x0: float, y0: float, on_curve: list[tuple[float, float, float]], own_speed: float
    ) -> None:
        curve = self._planned().curve
        s_own, _ = self._locate(curve, x0, y0)
        measured = _nearest_gaps(s_own, on_curve, curve.length_m, 2.0 * self.mission.sensors.radar_range_m)
        front, behind, span_front, span_behind = measured
        self._gap_front_m, self._gap_behind_m = front, behind
        predicted = [f.gap_m for f in self._filters]
        mid_m_s = self._law_band().mid_m_s
        for gap_filter, gap_m in zip(self._filters, measured, strict=True):
            gap_filter.update(t_s, gap_m, own_speed, mid_m_s)
        if self._counter_estimator is not None:
            # A missed contact makes a gap jump to the next neighbour's: such scans are gaps in
            # the record, not samples (they would bias n low by the miss rate).
            gate_m = self._filters[0].reset_jump_m
            alone = not (math.isfinite(front) or math.isfinite(behind))
            if abs(front - predicted[0]) > gate_m or abs(behind - predicted[1]) > gate_m:
                front = behind = math.inf
            if not (abs(span_front - predicted[2]) <= gate_m and abs(span_behind - predicted[3]) <= gate_m):
                span_front = span_behind = math.inf  # a second neighbour unseen or missed
            self._counter_estimator.add(t_s, front, behind, span_front, span_behind, alone)

    def _count_traffic(self, t_s: float, on_curve: list[tuple[float, float, float]]) -> None:
        """Step 4's counter: aircraft still moving along Q_k in its direction.

        Each contact inside the band around Q_k joins the nearest track it can be (within the
        distance an aircraft can fly since that track was last seen, plus the radar noise); a
        track outlives ``COUNT_COAST_S`` of radar misses. It counts once, when it has been
        followed for ``COUNT_TRACK_S``, seen on ``COUNT_SEEN_FRACTION`` of the scans, and has advanced along Q_k at
        ``COUNT_ADVANCE_FRACTION`` of v_f on average: an aircraft holding Q_k does (at v_f),
        while false tracks, a decided aircraft on Q'_k flying the other way, or one still
        crossing the band on its way to Q'_k never do, however the radar noise makes single
        scans jump (a scan-to-scan test alone let a 3 m range noise turn a contact flying the
        other way into "traffic" on a few scans in a hundred).
        """
        curve = self._planned().curve
        sigma_m = self.mission.sensors.radar_sigma_m
        max_speed_m_s = self.mission.vehicle.max_speed_m_s
        self._scans_counted += 1
        scan = self._scans_counted
        live = [track for track in self._tracks if t_s - track[3] <= COUNT_COAST_S and t_s > track[3]]
        taken: set[int] = set()
        tracks: list[tuple[float, float, float, float, float, float, int, int, bool]] = []
        for x, y, s_m in on_curve:
            best, best_m = -1, math.inf
            for index, (px, py, _, pt, _, _, _, _, _) in enumerate(live):
                gate_m = max_speed_m_s * max(t_s - pt, 0.1) * 2.0 + 4.0 * sigma_m
                distance_m = math.hypot(x - px, y - py)
                if distance_m <= gate_m and distance_m < best_m and index not in taken:
                    best, best_m = index, distance_m
            if best < 0:
                tracks.append((x, y, s_m, t_s, s_m, t_s, scan, 1, False))
                continue
            taken.add(best)
            _, _, _, _, s0_m, t0_s, first_scan, hits, counted = live[best]
            hits += 1
            age_s = t_s - t0_s
            if not counted and age_s >= COUNT_TRACK_S and hits >= COUNT_SEEN_FRACTION * (scan - first_scan + 1):
                advance_m = curve.signed_distance_m(s0_m, s_m)
                if advance_m >= COUNT_ADVANCE_FRACTION * self.mission.vehicle.cruise_speed_m_s * age_s:
                    self._check_counter += 1
                    counted = True
            tracks.append((x, y, s_m, t_s, s0_m, t0_s, first_scan, hits, counted))
        tracks.extend(track for index, track in enumerate(live) if index not in taken)  # coasting through a miss
        self._tracks = tracks

    # -- the clock ------------------------------------------------------------------------

    def step(self, now_s: float) -> list[Output]:
        """Advance the phases to ``now_s`` and return what happened plus the setpoint."""
        self._advance(now_s)
        self._last_step_s = now_s
        setpoint = self._setpoint(now_s)
        if setpoint is not None:
            flown_m_s = self._air_speed_at(now_s)
            self._air_speed_m_s = setpoint.speed_m_s if flown_m_s is None else flown_m_s
            self._air_speed_t_s = now_s
            self._air_command_m_s = setpoint.speed_m_s
            self._outputs.append(setpoint)
        outputs, self._outputs = self._outputs, []
        return outputs

    @property
    def done(self) -> bool:
        return self.phase in (ON_STATION, FAILED)

    @property
    def following_curve(self) -> bool:
        """On a curve (common or subtask), not on a Dubins path to one: paths cross, curves do not."""
        return self._route is not None and self._route.path is None

    def diagnostics(self) -> Diagnostics:
        s_m = cross_m = math.nan
        if self._own is not None and self.plan is not None:
            s_m, cross_m = self._locate(self.plan.curve, self._own.x_m, self._own.y_m)
        return Diagnostics(self._gap_front_m, self._gap_behind_m, s_m, cross_m)

    def _advance(self, now_s: float) -> None:
        for _ in range(16):  # a long gap in steps can cross several windows at once
            if not self._advance_once(now_s):
                return

    def _advance_once(self, now_s: float) -> bool:
        if self.phase == WAITING:
            if now_s < self.t0_s:
                return False
            return self._start_iteration(self.t0_s, self._length_m, "trigger time t0 reached")
        current = self.plan
        if current is None:
            return False
        if self.phase == TRANSIT and now_s >= current.t_spacing_s:
            self._transition(SPACING, now_s, "transit window over: equalise spacing")
            return True
        if self.phase == SPACING and now_s >= current.t_polish_s:
            window = "Lemma 2 window" if current.full else "optimistic spacing window"
            self._transition(POLISH, now_s, f"{window} over: proportional polish")
            self._counter_estimator = CountEstimator(current.curve.length_m, current.t_measure_s, current.t_check_s)
            self._stale_s = 0.0
            return True
        if self.phase == POLISH:
            if now_s >= current.t_measure_s and not self._fix_fresh(now_s) and self._last_step_s is not None:
                self._stale_s += max(0.0, now_s - max(self._last_step_s, current.t_measure_s))
            if now_s >= current.t_check_s:
                self._decide(current.t_check_s)
                return True
            return False
        if self.phase in (CHECK_GROWN, CHECK_HOLD) and now_s >= current.t_end_s:
            self._conclude_check(current.t_end_s)
            return True
        if self.phase in (RECHECK_GROWN, RECHECK_INNER, RECHECK_HOLD) and now_s >= current.t_retry_s:
            self._conclude_recheck(current.t_retry_s)
            return True
        if self.phase == TO_SUBTASK and self._in_slot(now_s):
            self._transition(ON_STATION, now_s, "in the slot on the subtask trajectory")
            return True
        if self.phase == ON_STATION and not self._reported_lost and self._station_watch is not None:
            missing = self._station_watch.missing()
            if missing.any:
                self._reported_lost = True
                self._outputs.append(MemberLost(now_s, self.iteration, self.subtask_id, max(missing.ahead, missing.behind)))
        return False

    # -- the decisions --------------------------------------------------------------------

    def _start_iteration(self, t_start_s: float, length_m: float, reason: str) -> bool:
        if self.iteration >= self.mission.ata.max_iterations:
            return self._fail(t_start_s, f"no equal spacing after {self.iteration} curves (the iteration cap)")
        if length_m < plan.min_length_m(self.mission):
            return self._fail(t_start_s, f"the next curve ({length_m:.0f} m) would be inadmissible")
        from_length_m = None if self.plan is None else self._length_m  # where the fleet flies from
        full = from_length_m == length_m  # a curve's first flight is optimistic, a second one has Lemma 2's window
        new_plan = plan.plan_iteration(self.mission, self.iteration, length_m, t_start_s, from_length_m, full)
        if new_plan is None:
            return self._fail(t_start_s, f"no admissible curve of {length_m:.0f} m fits the area")
        self.plan = new_plan
        new_plan.curve.prepare(self._band_m)
        if length_m != self._length_m:
            self._noise_rechecks = 0
        self._length_m = length_m
        self._decision = None
        self._reset_counter()
        self._position = _AlongTrackSmoother()
        for gap_filter in self._filters:
            gap_filter.update(t_start_s, math.inf, 0.0, 0.0)
        self._route = self._route_to(new_plan.curve)
        self._transition(TRANSIT, t_start_s, f"{reason}; curve {self.iteration}: L = {new_plan.length_m:.0f} m")
        return True

    def _decide(self, t_s: float) -> None:
        decision = self._make_decision(t_s)
        self._outputs.append(decision)
        self._decision = decision
        if self._decided:
            self.subtask_id = decision.subtask_id
            self._route = self._route_to(self._planned().grown)
            self._transition(CHECK_GROWN, t_s, f"decided ({decision.reason}): fly Q'_k the other way")
        else:
            self._transition(CHECK_HOLD, t_s, f"abstained ({decision.reason}): hold Q_k")

    def _make_decision(self, t_s: float) -> Decision:
        current = self._planned()
        k = current.iteration

        def abstain(
            reason: str, n_estimate: int | None = None, n_estimate_raw: float | None = None, curve_too_long: bool = False
        ) -> Decision:
            return Decision(t_s=t_s, iteration=k, abstained=True, reason=reason, n_estimate=n_estimate,
                            n_estimate_raw=n_estimate_raw, curve_too_long=curve_too_long)

        window_s = max(1e-9, current.t_check_s - current.t_measure_s)
        fix_old = self._own is None or t_s - self._own.t_s > MAX_DECISION_FIX_AGE_S
        if fix_old or self._stale_s > MAX_STALE_FRACTION * window_s:
            return abstain(f"navigation fix stale for {self._stale_s:.1f} s of the measuring window")
        vehicle = self.mission.vehicle
        wind_m_s = self._measured_wind_m_s()
        if airframe_speed_band(vehicle, wind_m_s) is None:
            return abstain(
                f"wind {wind_m_s:.1f} m/s: no ground speed from v_f = {vehicle.cruise_speed_m_s:g} m/s up that this "
                f"airframe holds at every heading (airspeed {vehicle.min_speed_m_s:g}-{vehicle.max_speed_m_s:g} m/s)"
            )
        estimate = _required(self._counter_estimator, "the count's estimator").estimate(
            self.mission.ata.spacing_limit_fraction * self.mission.sensors.radar_range_m,
            alone_means_too_long=not current.full,
        )
        if not estimate.trusted:
            return abstain(estimate.reason, n_estimate_raw=estimate.raw, curve_too_long=estimate.curve_too_long)
        n = _required(estimate.n, "a trusted estimate's n")
        l_c = self._position.estimate(t_s)
        if l_c is None:
            return abstain("own arc-length position not measured", n_estimate=n, n_estimate_raw=estimate.raw)
        length = current.curve.length_m
        slot_m = length / n
        offset_m = math.fmod(l_c, slot_m)
        margin_m = self.boundary_margin_m()
        if offset_m < margin_m or slot_m - offset_m < margin_m:
            return abstain(
                f"l_c = {l_c:.1f} m within {margin_m:.1f} m of a slot boundary",
                n_estimate=n,
                n_estimate_raw=estimate.raw,
            )
        index = min(n - 1, int(l_c // slot_m))
        allocation = allocate(n, self.mission.subtasks)
        subtask_id, rank = allocation.slot_of(index)
        self.allocation = allocation
        self.rank = rank
        self.members = allocation.as_dict().get(subtask_id, allocation.unassigned) if subtask_id else allocation.unassigned
        return Decision(
            t_s=t_s,
            iteration=k,
            abstained=False,
            reason=estimate.reason,
            n_estimate=n,
            n_estimate_raw=estimate.raw,
            index_on_curve=index,
            subtask_id=subtask_id,
        )

    def boundary_margin_m(self) -> float:
        """How close to a slot boundary l_c may be: twice the GPS sigma plus a metre.

        l_c is the average of about a hundred fixes, so its own error is a fraction of the GPS
        sigma; the margin also covers a slowly wandering GPS bias.
        """
        return 2.0 * self.mission.sensors.gps_sigma_m + 1.0

    def _conclude_check(self, t_s: float) -> None:
        current = self._planned()
        established = self._decided and self._check_counter == 0
        if not self._decided:
            reason = "still on Q_k: the equal-distance condition was not established"
        elif self._check_counter:
            reason = f"saw {self._check_counter} aircraft still on Q_k"
        else:
            reason = "nobody left on Q_k: the equal-distance condition holds"
        # Nothing to recheck without an inner curve, nor with no curve left to fly after this one.
        recheck = not established and current.inner is not None and self.iteration + 1 < self.mission.ata.max_iterations
        next_m = None
        if not (established or recheck):
            # Without a recheck a failed optimistic flight says nothing about the curve's length.
            next_m = plan.next_length_m(self.mission, self._length_m) if current.full else self._length_m
        self._outputs.append(CheckResult(t_s, current.iteration, established, self._check_counter, reason, next_length_m=next_m))
        if established:
            self._assign(t_s)
        elif next_m is not None:
            retry = "retry on a shorter curve" if current.full else "the same curve with Lemma 2's whole window"
            self._retry(t_s, next_m, f"check failed: {retry}")
        else:
            self._start_recheck(t_s)

    def _start_recheck(self, t_s: float) -> None:
        self._reset_counter()
        if self._decided:
            self._transition(RECHECK_GROWN, t_s, "check failed: stay on Q'_k and count who holds Q_k")
        elif self._decision is not None and self._decision.curve_too_long:
            why = "a neighbour was out of range" if self._planned().full else "no neighbour was in range"
            self._transition(RECHECK_HOLD, t_s, f"check failed, {why}: hold Q_k")
        else:
            self._route = self._route_to(_required(self._planned().inner, "Q''_k"))
            self._transition(RECHECK_INNER, t_s, "check failed, unsure of n: fly Q''_k the other way")

    def _conclude_recheck(self, t_s: float) -> None:
        """Shrink if anyone held Q_k (its curve looked too long), else fly the same curve again.

        The exception: the hint's first curve, found only noisy twice, gives way to the
        largest (``plan.after_noise_m``). Lengths are the requested ones, as in
        ``plan.schedule_m``, not the built curve's: the curve flown again is then the very
        same one.
        """
        current = self._planned()
        if self.phase == RECHECK_HOLD:
            alone = "no neighbour in range here" if not current.full else "a neighbour was out of range here"
            shrink, reason = True, f"{alone}: the curve is too long"
        elif self._check_counter:
            shrink, reason = True, f"saw {self._check_counter} aircraft holding Q_k: the curve is too long"
        else:
            shrink, reason = False, "nobody held Q_k: only noise stood in the way"
        if shrink:
            next_m, retry = plan.next_length_m(self.mission, self._length_m), "recheck: shorter curve"
        else:
            # Only a flight with Lemma 2's whole window counts: an optimistic one may have been too short.
            self._noise_rechecks += current.full
            next_m = plan.after_noise_m(self.mission, self._length_m, self._noise_rechecks)
            retry = "recheck: same curve again" if current.full else "recheck: same curve again, with Lemma 2's whole window"
            if next_m != self._length_m:
                retry = f"recheck: the hint's first curve was only noisy {self._noise_rechecks} times: the largest curve"
        self._outputs.append(
            CheckResult(t_s, current.iteration, False, self._check_counter, reason, recheck=True, next_length_m=next_m)
        )
        self._retry(t_s, next_m, retry)

    @property
    def _decided(self) -> bool:
        return self._decision is not None and not self._decision.abstained

    def _retry(self, t_s: float, length_m: float, reason: str) -> None:
        self.iteration += 1
        self._start_iteration(t_s, length_m, reason)

    def _reset_counter(self) -> None:
        self._check_counter = 0
        self._tracks = []

    def _assign(self, t_s: float) -> None:
        if self.subtask_id is None:
            self._outputs.append(Assigned(t_s, self._planned().iteration, None, self.rank, self.members))
            self._transition(ON_STATION, t_s, "null subtask: hold on Q'_k")
            return
        trajectory = next(s.trajectory_m for s in self.mission.subtasks if s.id == self.subtask_id)
        self._station_curve = _station_curve(trajectory, self.mission.ata.direction)
        length_m = self._station_curve.length_m
        self._station_gap_m = min(length_m / max(1, self.members), STATION_GAP_FRACTION * self.mission.sensors.radar_range_m)
        ring = self._station_gap_m * self.members >= length_m - 1e-6
        current = self._planned()
        first_index = _required(_required(self._decision, "the decision").index_on_curve, "the decision's index") - self.rank
        self._train = station.plan_train(
            self.mission, current.curve, current.grown, self._station_curve, first_index, self.members,
            _required(self.allocation, "the allocation").n, self._station_gap_m, current.t_check_s, t_s, plan.transit_turn_radius_m(self.mission),
        )
        position = self._train.positions[self.rank]
        if self.members > 1:
            self._station_watch = FormationWatch(
                length_m, self._station_gap_m, self.mission.sensors.radar_range_m,
                ahead=self.members - 1 if ring else position, behind=0 if ring else self.members - 1 - position,
            )
        self.station_watch_from_s = t_s + plan.lemma_1_window_s(self.mission) + self._catch_up_s(length_m) + STATION_SETTLE_S
        watch_from_s = self.station_watch_from_s if self._station_watch is not None else None
        self._outputs.append(Assigned(t_s, self._planned().iteration, self.subtask_id, self.rank, self.members, watch_from_s))
        self._route = self._route_to(self._station_curve)
        self._transition(TO_SUBTASK, t_s, f"fly to {self.subtask_id} as {self.rank + 1} of {self.members}")

    def _catch_up_s(self, length_m: float) -> float:
        """A bound on lining up with the slot once on the trajectory: a whole lap at half the
        speed margin (a fixed wing upwind has less than its full margin)."""
        vehicle = self.mission.vehicle
        return length_m / max(0.1, 0.5 * (vehicle.max_speed_m_s - self._station_speed_m_s))

    def _fail(self, t_s: float, reason: str) -> bool:
        self._outputs.append(Failed(t_s, self.iteration, reason))
        self._transition(FAILED, t_s, f"cannot allocate: {reason}")
        return True

    def _transition(self, new_phase: str, t_s: float, reason: str) -> None:
        if new_phase not in TRANSITIONS[self.phase]:
            raise ProtocolError(f"{self.phase} -> {new_phase} is not in the transition table")
        old, self.phase = self.phase, new_phase
        self._outputs.append(PhaseChanged(t_s, self.iteration, old, new_phase, reason))

    # -- steering -------------------------------------------------------------------------

    def _planned(self) -> plan.CurvePlan:
        """The curve being flown: every phase after the first trigger-time step has one."""
        return _required(self.plan, "the curve's plan")

    def _station_curve_now(self) -> ClosedCurve:
        """The subtask's trajectory: set on assignment, before any phase that flies it."""
        return _required(self._station_curve, "the subtask's trajectory")

    def _fix_fresh(self, now_s: float) -> bool:
        return self._own is not None and now_s - self._own.t_s <= STALE_FIX_S

    def _route_to(self, curve: ClosedCurve) -> _Route:
        if self._own is None:
            return _Route(curve, None)
        pose = Pose(self._own.x_m, self._own.y_m, self._own.heading_rad)
        path = guidance.entry_path(curve, pose, plan.transit_turn_radius_m(self.mission), self.mission.area_m)
        return _Route(curve, path)

    def _setpoint(self, now_s: float) -> Setpoint | None:
        own = self._own
        if self.phase == WAITING or own is None or self._route is None:
            return None
        vehicle = self.mission.vehicle
        speed = vehicle.cruise_speed_m_s
        if self.phase == SPACING:
            speed = bang_bang_speed(self._gap_front_m, self._gap_behind_m, speed, vehicle.speed_up_factor, self._law_band())
        elif self.phase == POLISH:
            band = self._law_band()
            front, behind, front2, behind2 = (f.gap_m for f in self._filters)
            speed = polish_speed(front, behind, speed, vehicle.speed_up_factor, self._polish_gain_1_s(now_s), front2, behind2,
                                 band=band)
            speed = min(band.high_m_s, max(band.low_m_s, speed + self._phase_correction_m_s(now_s, front, behind, band)))
        route = self._route
        if self.phase in (TO_SUBTASK, ON_STATION) and self._station_curve is not None and route.path is None:
            speed = self._slot_speed(now_s)
        track = _on_track(own)
        if route.path is not None:
            setpoint, route.path_progress_m, finished = guidance.follow_path(
                route.path, route.path_progress_m, track, speed, vehicle
            )
            if not finished:
                return self._commanded(setpoint, own, now_s)
            route.path = None
        projection = route.curve.frame_at(*self._locate(route.curve, own.x_m, own.y_m))
        return self._commanded(guidance.track_curve(projection, track, speed, vehicle), own, now_s)

    def _commanded(self, setpoint: Setpoint, own: OwnState, now_s: float) -> Setpoint:
        """The guidance's ground speed and course rate as the airspeed and yaw rate to command,
        stamped ``now_s``."""
        air, yaw = self._air_setpoint(setpoint, own)
        if air == setpoint.speed_m_s and yaw == setpoint.yaw_rate_rad_s:
            return _stamped(setpoint, now_s)
        return Setpoint(now_s, air, yaw)

    def _phase_correction_m_s(self, now_s: float, front_m: float, behind_m: float, band: SpeedBand) -> float:
        """Common-mode steering of the fleet's phase to the middle of the slots.

        The subtask boundaries sit at multiples of d_n = L_k / n from the reference point;
        aircraft near one must abstain. Every aircraft predicts where it will be at the
        decision time (the fleet moves at the mid speed) and nudges itself towards the middle
        of its slot. All aircraft share the same phase, so they all nudge alike: the gaps do
        not change, the whole formation slides until no one sits on a boundary. The push is a
        sine of the phase: round the middle of the slot it pins each aircraft to the common
        lattice, which damps the longest spacing wave far faster than the polish law can
        (``spacing.PHASE_PINNING_RATE_1_S``); aircraft straddling a boundary are pushed apart as
        gently as they are pinned.
        """
        if not (math.isfinite(front_m) and math.isfinite(behind_m)) or self._own is None:
            return 0.0
        current = self._planned()
        length = current.curve.length_m
        n = round(2.0 * length / (front_m + behind_m))
        if n < 2:
            return 0.0
        slot_m = length / n
        s_m, _ = self._locate(current.curve, self._own.x_m, self._own.y_m)
        predicted = s_m + band.mid_m_s * (current.t_check_s - now_s)
        return phase_steering_speed(math.fmod(predicted, slot_m), slot_m, band)

    def _polish_gain_1_s(self, now_s: float) -> float:
        """The polish gain, lowered linearly to ``plan.polish_gain_end`` of itself over the window.

        A high gain removes the chatter and the long-wave error fast; a low one lets less
        radar noise through into the spacing that the n estimate then measures.
        """
        current = self._planned()
        progress = (now_s - current.t_polish_s) / max(1e-9, current.t_check_s - current.t_polish_s)
        progress = min(1.0, max(0.0, progress))
        spans = math.isfinite(self._filters[2].gap_m) and math.isfinite(self._filters[3].gap_m)
        end = plan.polish_gain_end(self.mission, spans, current.full)
        return current.polish_gain_1_s * (1.0 - (1.0 - end) * progress)

    def _slot_s(self, now_s: float) -> float:
        return _required(self._train, "the station train").slot_s(self._station_curve_now(), self.rank, now_s)

    def _slot_error_m(self, now_s: float) -> tuple[float, float]:
        own = _required(self._own, "the own fix")
        station_curve = self._station_curve_now()
        s_m, cross_m = self._locate(station_curve, own.x_m, own.y_m)
        return station_curve.signed_distance_m(s_m, self._slot_s(now_s)), cross_m

    def _slot_speed(self, now_s: float) -> float:
        vehicle = self.mission.vehicle
        along, _ = self._slot_error_m(now_s)
        wanted = self._station_speed_m_s + SLOT_GAIN_1_S * along
        return min(vehicle.max_speed_m_s, max(max(vehicle.min_speed_m_s, 0.0), wanted))

    def _in_slot(self, now_s: float) -> bool:
        if self._own is None or self._station_curve is None or (self._route and self._route.path is not None):
            return False
        along, cross = self._slot_error_m(now_s)
        return abs(along) < STATION_TOLERANCE_M and abs(cross) < STATION_TOLERANCE_M


def _required(value: _T | None, what: str) -> _T:
    """``value``, which the phase being run guarantees; a clear core failure should it be missing.

    The driver turns any exception of the core into a hand-back to the pilot, so a broken
    guarantee ends the run cleanly instead of steering on a half-set state.
    """
    if value is None:
        raise RuntimeError(f"{what} is not set in this phase")
    return value


def _on_track(own: OwnState) -> OwnState:
    """The fix as the guidance should steer it: by the ground track, not the nose.

    In a crosswind a fixed wing crabs: steering the nose onto the curve's tangent would leave
    the track off it by the crab angle and the aircraft drifting off the curve. The yaw rate
    turns the track as it turns the nose, so the laws are unchanged.
    """
    if own.course_rad is None or own.course_rad == own.heading_rad:
        return own
    return OwnState(own.t_s, own.x_m, own.y_m, own.course_rad, own.speed_m_s, own.course_rad)


def _stamped(setpoint: Setpoint, now_s: float) -> Setpoint:
    """The setpoint at ``now_s``: the tracking law stamps it with the fix's time, usually the same."""
    return setpoint if setpoint.t_s == now_s else Setpoint(now_s, setpoint.speed_m_s, setpoint.yaw_rate_rad_s)


def _nearest_gaps(
    s_own_m: float, on_curve: list[tuple[float, float, float]], length_m: float, reach_m: float
) -> tuple[float, float, float, float]:
    """Gaps along the curve to the nearest and second-nearest contact, ahead then behind (inf: none).

    Returned as (front, behind, front2, behind2), the order of the machine's gap filters.
    """
    front, front2 = _two_smallest([(s_m - s_own_m) % length_m for _, _, s_m in on_curve], reach_m)
    behind, behind2 = _two_smallest([(s_own_m - s_m) % length_m for _, _, s_m in on_curve], reach_m)
    return front, behind, front2, behind2


def _two_smallest(gaps_m: list[float], reach_m: float) -> tuple[float, float]:
    """The two smallest gaps in (0, ``reach_m``), inf where there are fewer."""
    first = second = math.inf
    for gap in gaps_m:
        if 0.0 < gap < reach_m:
            if gap < first:
                first, second = gap, first
            elif gap < second:
                second = gap
    return first, second


def _extrapolate(own: OwnState, t_s: float) -> tuple[float, float]:
    """Own position at a radar scan's time: the fix and scan clocks rarely coincide."""
    dt_s = t_s - own.t_s
    return (
        own.x_m + own.speed_m_s * math.cos(own.heading_rad) * dt_s,
        own.y_m + own.speed_m_s * math.sin(own.heading_rad) * dt_s,
    )


def prepare_curves(mission: MissionSpec) -> None:
    """Build and index now the curves the whole fleet will reach at one common time.

    Q_0, Q'_0 and every subtask trajectory follow from the mission alone and are cached, so
    a companion can call this while it waits for the trigger; left to the first use, every
    agent of a one-machine fleet would build them in the same instant of the flight.
    """
    curve_plan = plan.plan_iteration(mission, 0, plan.first_length_m(mission), 0.0)
    if curve_plan is not None:
        _index_curves(mission, curve_plan)
    for subtask in mission.subtasks:
        _station_curve(subtask.trajectory_m, mission.ata.direction).prepare()


def prepare_every_curve(mission: MissionSpec) -> int:
    """``prepare_curves`` for every curve the fleet may fly and every move between them.

    A curve costs tens to hundreds of milliseconds of geometry (the curve, Q'_k, Q''_k, their
    projection indexes, the farthest start, the turn rounds); built when the fleet moves to it,
    it holds up that control period in every aircraft at the same instant. On a computer
    shared by many agents, or slower than a desktop core, that stall outlasts PX4's
    COM_OF_LOSS_T (1 s) and drops the aircraft into its offboard failsafe. All of it follows
    from the mission alone, so a shell calls this off its control loop before t0 (the agent:
    in a worker thread at start) and the machine finds everything built. The moves are the
    machine's (any curve flown again, shrunk by ``next_length_m``, L_0 to the largest curve)
    and from anywhere in the area to each curve (t0 and a re-trigger start there for L_0; the
    simulators' time limits plan the others so). Returns how many curve plans it made.
    """
    prepare_curves(mission)
    first_m, largest_m = plan.first_length_m(mission), plan.largest_curve(mission).length_m
    moves: list[tuple[float | None, float]] = [(first_m, largest_m)]
    for length_m in plan.reachable_lengths_m(mission):
        moves += [(None, length_m), (length_m, length_m), (length_m, plan.next_length_m(mission, length_m))]
    made = 0
    for from_m, to_m in moves:
        if to_m < plan.min_length_m(mission):
            continue
        curve_plan = plan.plan_iteration(mission, 0, to_m, 0.0, from_m, full=from_m == to_m)
        if curve_plan is not None:
            _index_curves(mission, curve_plan)
            made += 1
    return made


def _index_curves(mission: MissionSpec, curve_plan: plan.CurvePlan) -> None:
    """The projection indexes of a plan's Q_k (as wide as the band), Q'_k and Q''_k."""
    curve_plan.curve.prepare(band_m(mission))
    curve_plan.grown.prepare()
    if curve_plan.inner is not None:
        curve_plan.inner.prepare()


def band_m(mission: MissionSpec) -> float:
    """Half-width of the band around Q_k inside which a contact counts as flying along it.

    Half of rho: an aircraft on Q'_k (rho out) or one crossing between curves is outside.
    """
    return 0.5 * mission.grow_distance_m


@lru_cache(maxsize=64)
def _station_curve(trajectory_m: tuple[tuple[float, float], ...], direction: int) -> ClosedCurve:
    return ClosedCurve.from_polygon(trajectory_m, direction=direction)


class _AlongTrackSmoother:
    """Own arc-length position l_c from many fixes: mean of (s - integral of speed) + integral.

    Integrating the aircraft's own measured speed removes its motion, so averaging a window
    of fixes reduces GPS noise without the lag a plain low-pass filter would add.
    """

    __slots__ = ("window_s", "_samples", "_integral_m", "_unwrapped_m", "_last", "_length_m")

    def __init__(self, window_s: float = 10.0) -> None:
        self.window_s = window_s
        self._samples: deque[tuple[float, float]] = deque()  # (t_s, unwrapped s - integral)
        self._integral_m = 0.0
        self._unwrapped_m = 0.0
        self._last: tuple[float, float, float] | None = None  # (t_s, s_m, speed_m_s)
        self._length_m = 0.0

    def add(self, t_s: float, s_m: float, speed_m_s: float, length_m: float) -> None:
        self._length_m = length_m
        if self._last is None:
            self._unwrapped_m = s_m
        else:
            last_t, last_s, last_speed = self._last
            self._unwrapped_m += math.remainder(s_m - last_s, length_m)
            self._integral_m += 0.5 * (speed_m_s + last_speed) * (t_s - last_t)
        self._last = (t_s, s_m, speed_m_s)
        self._samples.append((t_s, self._unwrapped_m - self._integral_m))
        while self._samples[0][0] < t_s - self.window_s:
            self._samples.popleft()

    def estimate(self, t_s: float) -> float | None:
        """l_c at ``t_s`` in [0, L), or None with too few fixes to average."""
        if len(self._samples) < 5 or self._last is None:
            return None
        offset = sum(o for _, o in self._samples) / len(self._samples)
        last_t, _, last_speed = self._last
        position = offset + self._integral_m + last_speed * (t_s - last_t)
        return math.fmod(math.fmod(position, self._length_m) + self._length_m, self._length_m)
