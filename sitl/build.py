"""The one world builder: a mission, a fleet size, a seed and the faults make one world.

Every simulator shell builds its world here: the in-process lockstep harness and ``ata-sitl``
(``sitl.server``). So for the same mission and seed both start every aircraft at the same pose,
with the same sensor models drawing from the same generators, and a lockstep Monte-Carlo result
speaks for the MAVLink path. Pure: no I/O, no clock.

Randomness comes from one ``numpy.random.SeedSequence(seed)`` tree with one child per purpose
(``STREAMS``), so adding draws to one purpose never shifts another's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import math
from typing import NamedTuple

import numpy as np

from sitl.config import SitlMission
from sitl.faults import LOST_DELAY_S, LOST_PHASES, NO_FAULTS, Faults
from sitl.world import AirframeParams, FleetDynamics, GpsModel, Radar, RadarTracks, WindModel, scatter

STREAMS = ("scatter", "radar", "gps", "wind", "boot", "link", "radar_link", "faults")
"""The generator tree's children, in spawn order (the order is part of what a seed means)."""

COPTER_MAX_LATERAL_FRACTION = 1.0
"""A multirotor can fly sideways as fast as forwards."""

GUST_TIME_CONSTANT_S = 5.0


class Fixes(NamedTuple):
    """What each autopilot would report: GPS position (with its noise), its yaw, and the
    ground velocity (wind included) as speed and course; ``valid`` False: the fix was lost."""

    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    ground_speed_m_s: np.ndarray
    course_rad: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True, slots=True)
class LostAircraft:
    """``lost@PHASE``: aircraft ``index`` goes silent ``delay_s`` after it announces a phase of ``phases``."""

    index: int
    phases: tuple[str, ...]
    delay_s: float


@dataclass(slots=True)
class World:
    """The simulated fleet and its sensors, stepped by whichever shell owns it.

    ``fleet`` holds the true states; ``radar``, ``gps`` and ``wind`` draw from their own
    generators; ``rng`` holds the remaining streams (``boot``, ``link``, ``radar_link``) for
    the shells' own use. ``altitude_m`` is each aircraft's altitude now (the shell keeps it:
    the planar fleet does not fly it), starting at its cruise layer. ``clock_offset_s`` is how
    far each aircraft's GPS clock is off; ``lost`` says which aircraft the ``lost@PHASE`` fault
    takes, and when.
    """

    mission: SitlMission
    fleet: FleetDynamics
    radar: Radar
    gps: GpsModel
    wind: WindModel
    altitude_m: np.ndarray
    home_x_m: np.ndarray
    home_y_m: np.ndarray
    fixed_wing: bool
    noise: bool
    faults: Faults
    rng: dict[str, np.random.Generator]
    clock_offset_s: np.ndarray
    lost: LostAircraft | None = None
    wind_now_m_s: np.ndarray = field(default_factory=lambda: np.zeros(2))
    now_s: float = 0.0

    @property
    def n(self) -> int:
        return self.fleet.n

    @property
    def tick_s(self) -> float:
        return 1.0 / self.mission.simulation.tick_hz

    @property
    def radar_period_s(self) -> float:
        return 1.0 / self.mission.simulation.radar_rate_hz

    @property
    def fix_period_s(self) -> float:
        return 1.0 / self.mission.simulation.telemetry_rate_hz

    def visible(self) -> np.ndarray:
        """Who the radars can see: airborne aircraft that have not failed."""
        return self.fleet.alive & ~self.fleet.grounded

    def scan(self) -> RadarTracks:
        """One radar scan of the whole fleet (3D range and beam), flat, by observer."""
        return self.radar.scan_tracks(self.fleet.x_m, self.fleet.y_m, self.visible(), self.altitude_m)

    def fixes(self) -> Fixes:
        """Every aircraft's navigation solution now, as its autopilot reports it (``Fixes``)."""
        x_m, y_m, valid = self.gps.measure(self.fleet.x_m, self.fleet.y_m, self.now_s)
        ve_m_s, vn_m_s = self.fleet.ground_velocity_m_s(self.wind_now_m_s)
        return Fixes(x_m, y_m, self.fleet.heading_rad, np.hypot(ve_m_s, vn_m_s), np.arctan2(vn_m_s, ve_m_s), valid)

    def advance(self, dt_s: float) -> None:
        """Fly ``dt_s`` on the current commands; the gust moves on (only fixed wings feel it).

        A multirotor's velocity loop holds its ground velocity, so wind is not modelled there.
        """
        if self.fixed_wing:
            self.wind_now_m_s = self.wind.sample(dt_s)
        self.fleet.step(dt_s, self.wind_now_m_s)
        self.now_s += dt_s

    def lose(self, i: int) -> None:
        """Aircraft i goes silent and leaves the sky (the radars stop seeing it)."""
        self.fleet.fail(i)


def build_world(
    mission: SitlMission,
    vehicles: int,
    seed: int,
    *,
    faults: Faults = NO_FAULTS,
    noise: bool | None = None,
    frame: str | None = None,
    airborne: bool = True,
) -> World:
    """The world of one run. ``noise`` None = the mission's ``simulation.noise``.

    Raises ValueError if the scatter area cannot hold the fleet at its minimum separation.
    """
    sim = mission.simulation
    noisy = sim.noise if noise is None else noise
    fixed_wing = (frame or mission.frame) == "plane"
    rng = {name: np.random.default_rng(child) for name, child in zip(STREAMS, np.random.SeedSequence(seed).spawn(len(STREAMS)))}
    min_speed = mission.min_speed_m_s if fixed_wing else 0.0
    params = AirframeParams(
        min_speed_m_s=min_speed,
        max_speed_m_s=mission.max_speed_m_s,
        max_yaw_rate_rad_s=mission.max_yaw_rate_rad_s,
        speed_lag_s=faults.speed_lag_s,
        yaw_rate_lag_s=faults.yaw_rate_lag_s,
        speed_slew_m_s2=mission.speed_slew_m_s2,
        max_lateral_speed_m_s=0.0 if fixed_wing else mission.max_speed_m_s * COPTER_MAX_LATERAL_FRACTION,
    )
    x, y, heading = scatter(vehicles, sim.scatter_enu_m, rng["scatter"], min_separation_m=sim.min_separation_m)
    speed = mission.cruise_speed_m_s if fixed_wing and airborne else 0.0
    fleet = FleetDynamics(x, y, heading, speed, params)
    if not airborne:
        for i in range(vehicles):
            fleet.set_grounded(i, True)
    noise_model = sim.sensor_noise
    radar = Radar(
        range_m=mission.radar_range_m,
        range_sigma_m=_figure(faults.radar_range_sigma_m, noise_model.radar_range_sigma_m, noisy),
        bearing_sigma_rad=_figure(faults.radar_bearing_sigma_rad, noise_model.radar_bearing_sigma_rad, noisy),
        miss_probability=_figure(faults.radar_miss_probability, noise_model.radar_miss_probability, noisy),
        false_tracks_per_scan=faults.radar_false_tracks_per_scan,
        rng=rng.pop("radar"),
        elevation_fov_rad=mission.radar_elevation_fov_rad,
    )
    gps = GpsModel(
        sigma_m=_figure(faults.gps_sigma_m, noise_model.gps_sigma_m, noisy),
        dropout_probability=faults.gps_dropout_probability,
        rng=rng.pop("gps"),
        outage_rate_1_s=faults.gps_outage_rate_1_s,
        outage_s=faults.gps_outage_s,
    )
    draws = _fault_draws(rng.pop("faults"), vehicles)
    wind_mean_m_s = _mean_wind_m_s(faults, draws.wind_from_rad)
    wind = WindModel(wind_mean_m_s, faults.gust_sigma_m_s, GUST_TIME_CONSTANT_S, rng.pop("wind"))
    rng.pop("scatter")
    return World(
        mission=mission,
        fleet=fleet,
        radar=radar,
        gps=gps,
        wind=wind,
        altitude_m=sim.altitude_m + np.arange(vehicles) * sim.altitude_layer_m,
        home_x_m=x.copy(),
        home_y_m=y.copy(),
        fixed_wing=fixed_wing,
        noise=noisy,
        faults=faults,
        rng=rng,
        clock_offset_s=draws.clock_offset_s(faults),
        lost=draws.lost(faults),
        wind_now_m_s=np.asarray(wind_mean_m_s, dtype=float) if fixed_wing else np.zeros(2),
    )


def _figure(fault: float | None, mission_figure: float, noisy: bool) -> float:
    """A sensor error: the fault profile's if it sets one, else the mission's with noise on."""
    if fault is not None:
        return fault
    return mission_figure if noisy else 0.0


def _mean_wind_m_s(faults: Faults, from_rad: float) -> tuple[float, float]:
    if faults.wind_m_s != (0.0, 0.0) or faults.wind_speed_m_s <= 0.0:
        return faults.wind_m_s
    # A wind "from" a direction blows towards the opposite one.
    return (-faults.wind_speed_m_s * math.cos(from_rad), -faults.wind_speed_m_s * math.sin(from_rad))


@dataclass(frozen=True, slots=True)
class _FaultDraws:
    """Every seeded choice of the faults, drawn in one fixed order whatever is switched on,
    so switching a fault on never changes another's draw."""

    clock_unit: np.ndarray  # uniform in [-1, 1] per aircraft
    clock_outlier: int
    lost_index: int
    lost_unit: float  # uniform in [0, 1)
    wind_from_rad: float

    def clock_offset_s(self, faults: Faults) -> np.ndarray:
        offsets = faults.clock_spread_s * self.clock_unit
        if faults.clock_outlier_s and offsets.shape[0]:
            offsets[self.clock_outlier] = faults.clock_outlier_s
        return offsets

    def lost(self, faults: Faults) -> LostAircraft | None:
        if faults.lost_phase is None or self.clock_unit.shape[0] == 0:
            return None
        low, high = LOST_DELAY_S
        return LostAircraft(self.lost_index, LOST_PHASES[faults.lost_phase], low + (high - low) * self.lost_unit)


def _fault_draws(rng: np.random.Generator, vehicles: int) -> _FaultDraws:
    clock_unit = rng.uniform(-1.0, 1.0, vehicles)
    pick = rng.integers(0, max(vehicles, 1), 2)
    return _FaultDraws(
        clock_unit=clock_unit,
        clock_outlier=int(pick[0]),
        lost_index=int(pick[1]),
        lost_unit=float(rng.random()),
        wind_from_rad=float(rng.uniform(0.0, 2.0 * math.pi)),
    )


def noise_summary(world: World) -> dict[str, object]:
    """What the world's sensors and air did, for a run's ``summary.json``."""
    radar, gps, faults = world.radar, world.gps, world.faults
    return {
        "noise": {
            "radar_range_sigma_m": radar.range_sigma_m,
            "radar_bearing_sigma_rad": radar.bearing_sigma_rad,
            "radar_miss_probability": radar.miss_probability,
            "radar_false_tracks_per_scan": radar.false_tracks_per_scan,
            "gps_sigma_m": gps.sigma_m,
            "gps_dropout_probability": gps.dropout_probability,
            "gps_outage_rate_1_s": gps.outage_rate_1_s,
            "gps_outage_s": gps.outage_s,
        },
        "faults": list(faults.names),
        "wind_m_s": [round(float(v), 3) for v in world.wind.mean_m_s],
        "gust_sigma_m_s": faults.gust_sigma_m_s,
        "clock_offset_max_s": round(float(np.abs(world.clock_offset_s).max(initial=0.0)), 4),
    }
