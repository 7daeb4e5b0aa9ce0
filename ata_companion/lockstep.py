"""The in-process lockstep harness: N drivers flying ``sitl``'s world on a virtual clock.

No sockets and no MAVLink: every control period each aircraft's driver (``ata_companion.driver``,
the same one the agent runs on an airframe) is fed its fix and radar scan straight from the
world that ``sitl.build`` makes, and its setpoint is applied to the fleet. The world is the
one ``ata-sitl`` flies over MAVLink, built from the same mission, seed and faults, so a
lockstep Monte-Carlo result speaks for the MAVLink path. Deterministic for a seed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ata_companion.core import plan
from ata_companion.core.altitude import climb_rate_m_s
from ata_companion.core.config import MissionSpec
from ata_companion.core.machine import AtaMachine
from ata_companion.core.watch import WINDOW_S as WATCH_WINDOW_S
from ata_companion.core.types import Contacts, OwnState
from ata_companion.driver import CoreFailure, Driver
from ata_companion.link.translate import MIN_SPEED_FOR_COURSE_M_S
from ata_companion.errors import ConfigError
from ata_companion.mission import Mission
from ata_companion.records import record
from ata_companion.summary import summarise
from sitl.build import LostAircraft, World, build_world, noise_summary
from sitl.config import SitlConfigError, SitlMission, parse_mission
from sitl.faults import Faults, parse_faults

TIME_LIMIT_MARGIN_S = 600.0
"""Beyond the schedule's longest run and two transits: time to reach the subtasks."""

RETRIGGER_LEAD_S = 10.0
"""A re-trigger's t0 is this long after it is sent, as ``ata-companion trigger --start-in``."""

MEMBER_WATCH_S = 60.0
"""After a ``lost@PHASE`` loss (and once the survivors watch their formations) the run goes on
this long, for them to notice it."""


@dataclass(slots=True)
class Run:
    """Everything a lockstep run produced: the summary, the records, the recorded tracks."""

    summary: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)
    track_t_s: np.ndarray | None = None
    track_xy_m: np.ndarray | None = None
    gap_error_m: np.ndarray | None = None
    iteration: np.ndarray | None = None


def world_mission(mission: Mission) -> SitlMission:
    """The mission as the world reads it (its ``simulation`` block, validated there)."""
    try:
        return parse_mission(dict(mission.document), source=mission.path)
    except SitlConfigError as exc:
        raise ConfigError(exc.key_path or mission.path, exc.problem) from None


def mission_faults(mission: Mission) -> Faults:
    """The mission's own ``simulation.faults``: what a run flies when no ``--faults`` is given."""
    return parse_faults(world_mission(mission).simulation.faults)


def lockstep_faults(mission: Mission, faults: Faults | None) -> Faults:
    """What a lockstep run flies: ``faults``, or the mission's when None; ``all`` without its
    link part, and a link profile asked for by name a ``ConfigError`` naming where it was asked."""
    source = "--faults"
    if faults is None:
        faults, source = mission_faults(mission), "simulation.faults"
    if faults.any_link and "all" not in faults.names:
        raise ConfigError(source, "link faults exist only on the MAVLink path (--sitl, ata-sitl)", ",".join(faults.names))
    return faults.without_link()


def make_world(
    mission: Mission, vehicles: int, seed: int, *, noise: bool | None = None, faults: Faults | None = None
) -> World:
    """The world of one run, exactly as ``ata-sitl`` builds it for the same arguments
    (``faults`` None: the mission's, as ``ata-sitl`` without ``--faults``)."""
    world = world_mission(mission)
    if faults is None:
        faults = parse_faults(world.simulation.faults)
    try:
        return build_world(world, vehicles, seed, faults=faults, noise=noise)
    except ValueError as exc:
        raise ConfigError("simulation.scatter", str(exc)) from None


def simulate(
    mission: Mission,
    vehicles: int,
    seed: int,
    *,
    noise: bool | None = None,
    faults: Faults | None = None,
    record_period_s: float = 2.0,
    max_time_s: float | None = None,
    retrigger_s: float | None = None,
) -> Run:
    """Fly one whole mission in lockstep and summarise it (``noise`` and ``faults`` None: the
    mission's ``simulation.noise`` and ``simulation.faults``).

    Link faults exist only on the MAVLink path: ``all`` drops them here, and asking for them
    by name (on the command line or in the mission) is a ``ConfigError``. ``retrigger_s``: at
    that time the operator sends a new trigger (t0 ``RETRIGGER_LEAD_S`` later), as after a
    loss; every aircraft still flying starts ATA again from where it is, and the summary
    judges the new run.
    """
    spec = mission.spec
    world = make_world(mission, vehicles, seed, noise=noise, faults=lockstep_faults(mission, faults))
    flight = _Flight(spec, world)
    tracks = _Tracks(record_period_s)
    dt_s = spec.ata.control_period_s
    limit_s = max_time_s if max_time_s is not None else _time_limit_s(spec)
    next_fix_s = next_scan_s = 0.0
    wall_start = time.perf_counter()
    now_s = 0.0
    for tick in range(int(math.ceil(limit_s / dt_s)) + 1):
        now_s = tick * dt_s
        if retrigger_s is not None and flight.trigger_id == 1 and now_s >= retrigger_s:
            flight.retrigger(now_s + RETRIGGER_LEAD_S)
        flight.losses(now_s)
        if now_s >= next_fix_s - 1e-9:
            next_fix_s += world.fix_period_s
            flight.feed_fixes(now_s)
        if now_s >= next_scan_s - 1e-9:
            next_scan_s += world.radar_period_s
            flight.feed_scans(now_s)
        flight.step(now_s)
        flight.climb(dt_s)
        tracks.sample(now_s, world, flight.drivers)
        if flight.over(now_s):
            break
        world.fleet.command(flight.speeds_m_s, flight.yaw_rates_rad_s)
        world.advance(dt_s)
    summary = summarise(
        mission, flight.records, vehicles=vehicles, seed=seed, world=noise_summary(world), t_end_s=now_s,
        wall_s=time.perf_counter() - wall_start, lost=flight.lost_records,
    )
    return Run(summary, flight.records, *tracks.arrays())


class _Flight:
    """The drivers of the whole fleet on the world's clock, each reading its own (skewed) clock."""

    def __init__(self, spec: MissionSpec, world: World) -> None:
        n = world.n
        self.spec = spec
        self.world = world
        self.records: list[dict[str, Any]] = []
        self.trigger_id = 0
        self.commanding = np.ones(n, dtype=bool)
        self.drivers = self._new_drivers(0.0)
        self.successors: list[Driver] | None = None
        self.speeds_m_s = world.fleet.speed_m_s.copy()
        self.yaw_rates_rad_s = np.zeros(n)
        self.clock_offset_s = world.clock_offset_s.tolist()
        self.lost_records: list[dict[str, Any]] = []
        self._loss_at_s: float | None = None
        self._lost_at_s: float | None = None  # when the lost aircraft went silent

    def _new_drivers(self, t0_s: float) -> list[Driver]:
        """Every aircraft still flying hears the trigger with start time ``t0_s`` (and records it)."""
        self.trigger_id += 1
        drivers = []
        for i in range(self.world.n):
            if self.commanding[i]:
                self.records.append(record("trigger", i + 1, 0.0 if t0_s == 0.0 else t0_s - RETRIGGER_LEAD_S, t0_s,
                                           trigger_id=self.trigger_id, t0_s=t0_s))
            drivers.append(Driver(AtaMachine(self.spec, t0_s), vehicle=i + 1, t0_s=t0_s,
                                  control_period_s=self.spec.ata.control_period_s, limits=self.spec.vehicle,
                                  emit=self.records.append))
        return drivers

    def retrigger(self, t0_s: float) -> None:
        """A new run for every aircraft still flying; the old runs steer until ``t0_s``, silently."""
        for driver in self.drivers:
            driver.mute()
        self.successors = self._new_drivers(t0_s)
        for i, successor in enumerate(self.successors):
            if not self.commanding[i]:
                successor.mute()  # lost or failed before the trigger: it never hears it

    def clock_s(self, i: int, now_s: float) -> float:
        """Aircraft i's GPS clock at world time ``now_s``."""
        return now_s + self.clock_offset_s[i]

    def feed_fixes(self, now_s: float) -> None:
        fixes = self.world.fixes()
        rows = zip(fixes.x_m.tolist(), fixes.y_m.tolist(), fixes.heading_rad.tolist(),
                   fixes.ground_speed_m_s.tolist(), fixes.course_rad.tolist(), fixes.valid.tolist())
        for i, (listeners, (x_m, y_m, heading_rad, speed_m_s, course_rad, valid)) in enumerate(zip(self._listeners(), rows)):
            if valid and self.commanding[i]:
                moving = speed_m_s >= MIN_SPEED_FOR_COURSE_M_S  # as the agent reads GLOBAL_POSITION_INT
                fix = OwnState(self.clock_s(i, now_s), x_m, y_m, heading_rad, speed_m_s, course_rad if moving else None)
                for driver in listeners:
                    driver.feed(fix)

    def feed_scans(self, now_s: float) -> None:
        tracks = self.world.scan()
        bounds = np.searchsorted(tracks.observer, np.arange(len(self.drivers) + 1)).tolist()
        dx, dy = tracks.dx_m.tolist(), tracks.dy_m.tolist()
        for i, listeners in enumerate(self._listeners()):
            if self.commanding[i]:
                a, b = bounds[i], bounds[i + 1]
                scan = Contacts(self.clock_s(i, now_s), tuple(dx[a:b]), tuple(dy[a:b]))
                for driver in listeners:
                    driver.feed(scan)

    def _listeners(self) -> list[tuple[Driver, ...]]:
        """Per aircraft, the drivers that must see its sensors: its run, and a re-trigger's."""
        if self.successors is None:
            return [(d,) for d in self.drivers]
        return list(zip(self.drivers, self.successors))

    def step(self, now_s: float) -> None:
        if self.successors is not None and now_s >= self.successors[0].t0_s:
            self.drivers, self.successors = self.successors, None
        for i, driver in enumerate(self.drivers):
            if not self.commanding[i]:
                continue
            try:
                setpoint = driver.tick(self.clock_s(i, now_s))
            except CoreFailure as exc:
                self._hand_back(i, now_s, exc)
                continue
            if setpoint is not None:
                self.speeds_m_s[i] = setpoint.speed_m_s
                self.yaw_rates_rad_s[i] = setpoint.yaw_rate_rad_s

    def climb(self, dt_s: float) -> None:
        """Every aircraft climbs to its altitude plan's target by the agent's own climb law."""
        plan = self.spec.altitude
        if plan is None:
            return
        altitude_m = self.world.altitude_m
        for i, driver in enumerate(self.drivers):
            if self.commanding[i]:
                machine = driver.machine
                target_m = plan.target_m(i + 1, machine.phase, machine.following_curve)
                altitude_m[i] += climb_rate_m_s(target_m, float(altitude_m[i])) * dt_s

    def losses(self, now_s: float) -> None:
        """``lost@PHASE``: the chosen aircraft goes silent ``delay_s`` after it entered the phase."""
        lost = self.world.lost
        if lost is None or not self.commanding[lost.index] and self._loss_at_s is None:
            return
        if self._loss_at_s is None:
            if self.drivers[lost.index].machine.phase in lost.phases:
                self._loss_at_s = now_s + lost.delay_s
            return
        if now_s >= self._loss_at_s and self.commanding[lost.index]:
            phase = self.drivers[lost.index].machine.phase
            self.commanding[lost.index] = False
            self.world.lose(lost.index)
            t0_s = self.drivers[lost.index].t0_s
            self.lost_records.append({"vehicle": lost.index + 1, "t_s": round(now_s - t0_s, 3), "time_s": round(now_s, 3),
                                      "phase": phase})
            self._lost_at_s = now_s

    def over(self, now_s: float) -> bool:
        """Every aircraft still flying is done, and a pending loss has happened and been watched."""
        if self.successors is not None:
            return False
        if not all(d.done or not self.commanding[i] for i, d in enumerate(self.drivers)):
            return False
        lost = self.world.lost
        if lost is None or not any(self.commanding):
            return True
        if self._lost_at_s is None:
            return self._loss_at_s is None and self.drivers[lost.index].done and not _phase_reachable(lost)
        watch_from_s = [d.machine.station_watch_from_s for i, d in enumerate(self.drivers)
                        if self.commanding[i] and math.isfinite(getattr(d.machine, "station_watch_from_s", math.inf))]
        return now_s >= loss_watched_until_s(self._lost_at_s, watch_from_s)

    def _hand_back(self, i: int, now_s: float, exc: CoreFailure) -> None:
        """What the agent does on a core failure: stop commanding, say so; the aircraft holds course."""
        self.commanding[i] = False
        self.records.append(record("failed", i + 1, self.clock_s(i, now_s), 0.0, iteration=None, reason=str(exc)))


def loss_watched_until_s(lost_at_s: float | None, watch_from_s: Iterable[float]) -> float:
    """When a run with a loss may end, in every shell: ``MEMBER_WATCH_S`` after the loss, and
    after the first window of every survivor's station watch (each begins only once every
    member of its train can be in its slot), so the trains have had time to see it."""
    ends = [w + WATCH_WINDOW_S + MEMBER_WATCH_S for w in watch_from_s]
    if lost_at_s is not None:
        ends.append(lost_at_s + MEMBER_WATCH_S)
    return max(ends, default=-math.inf)


def _phase_reachable(lost: LostAircraft) -> bool:
    """Can a finished aircraft still enter one of the phases it is to be lost in? Only on station."""
    return "on_station" in lost.phases


class _Tracks:
    """Positions, gap errors and iterations every ``period_s``, for the report's plots."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._next_s = 0.0
        self.t_s: list[float] = []
        self.xy_m: list[np.ndarray] = []
        self.gap_error_m: list[np.ndarray] = []
        self.iteration: list[np.ndarray] = []

    def sample(self, now_s: float, world: World, drivers: list[Driver]) -> None:
        if now_s < self._next_s:
            return
        self._next_s += self.period_s
        machines = [d.machine for d in drivers]
        self.t_s.append(now_s)
        self.xy_m.append(np.stack([world.fleet.x_m, world.fleet.y_m], axis=1).copy())
        self.gap_error_m.append(_gap_errors(machines))
        self.iteration.append(np.array([m.iteration for m in machines]))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return np.array(self.t_s), np.array(self.xy_m), np.array(self.gap_error_m), np.array(self.iteration)


def _gap_errors(machines: list[AtaMachine]) -> np.ndarray:
    """Each aircraft's d_f - L_k / n_true (nan off the curve or with no neighbour ahead)."""
    n = len(machines)
    out = np.full(n, np.nan)
    for i, machine in enumerate(machines):
        if machine.plan is None or machine.phase not in ("spacing", "polish"):
            continue
        gap = machine.diagnostics().gap_front_m
        if math.isfinite(gap):
            out[i] = gap - machine.plan.curve.length_m / n
    return out


def _time_limit_s(spec: MissionSpec) -> float:
    """Long enough for every allowed iteration plus the flight to station, never past (6)."""
    return min(plan.paper_bound_s(spec), plan.longest_run_s(spec) + 2.0 * plan.transit_window_s(spec) + TIME_LIMIT_MARGIN_S)
