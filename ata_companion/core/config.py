"""The core's view of a mission: plain frozen values, already validated and in local metres.

``ata_companion.mission`` builds these from the YAML file (and names the key path of anything
wrong); the core trusts them. Everything here is common knowledge of the fleet: every aircraft
derives the same curves, windows and allocation from it, which is what lets the fleet agree
without talking.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from ata_companion.core.altitude import AltitudePlan


@dataclass(frozen=True, slots=True)
class VehicleLimits:
    """Dubins-car limits of one airframe type.

    ``cruise_speed_m_s`` is the paper's v_f and ``speed_up_factor`` its k_up: the spacing law
    flies at v_f or k_up * v_f, so k_up * v_f must not exceed ``max_speed_m_s``.
    """

    min_speed_m_s: float
    cruise_speed_m_s: float
    max_speed_m_s: float
    max_yaw_rate_rad_s: float
    speed_up_factor: float
    fixed_wing: bool = True
    speed_slew_m_s2: float | None = None
    """How fast the autopilot moves its own speed setpoint towards the one commanded (None: at
    once). PX4 fixed wings slew the airspeed setpoint at 1 m/s^2 (``ASPD_SP_SLEW_RATE``): the
    machine takes the airspeed flown to be its command reached at that rate, so the slew is not
    read as wind (``AtaMachine._air_speed_at``), the polish gain is lowered to what the slew
    follows as far as each curve allows (``plan.polish_gain_1_s``), and the simulators fly it."""

    @property
    def min_turn_radius_m(self) -> float:
        """r_min = v_max / w_max: the tightest turn at the fastest speed the aircraft flies."""
        return self.max_speed_m_s / self.max_yaw_rate_rad_s


@dataclass(frozen=True, slots=True)
class SensorModel:
    """What the fleet assumes about its sensors; it sizes the decision margins.

    These are the noise levels the allocation must be robust to, not the simulator's settings
    (a simulator may be configured noisier to test the abstention logic).
    """

    radar_range_m: float
    radar_sigma_m: float = 3.0
    gps_sigma_m: float = 1.5
    radar_elevation_fov_rad: float = math.pi
    """The beam's full width in elevation (pi: it sees every altitude, the paper's radar)."""


@dataclass(frozen=True, slots=True)
class Subtask:
    """One subtask: a closed trajectory and what share of the fleet it needs.

    Exactly one of ``fraction`` and ``count`` is set. ``priority`` orders both the serving of
    demands (lower serves first) and the arc-length intervals on the common curve.
    """

    id: str
    trajectory_m: tuple[tuple[float, float], ...]
    priority: int
    fraction: Fraction | None = None
    count: int | None = None


@dataclass(frozen=True, slots=True)
class AtaParams:
    """Tuning of the algorithm, each with the reason for its default in ``mission.py``."""

    direction: int = 1  # +1 counter-clockwise, -1 clockwise
    curve_margin_m: float = 20.0
    turn_radius_margin: float = 1.2
    grow_distance_m: float | None = None  # rho; None = radar_range_m / 2
    min_spacing_m: float = 50.0
    shrink: str = "geometric"  # or "paper"
    fleet_size_hint: int | None = None
    max_iterations: int = 8
    spacing_limit_fraction: float = 0.95  # abstain when the gap exceeds this share of d_s
    polish_fraction: float = 0.5
    polish_decay: float = 5.0  # e-folds the slowest spacing mode gets over the polish
    max_polish_fraction: float = 1.5  # ... within this share of Lemma 2's window
    min_polish_s: float | None = None  # None: the measuring window and the filters' settling (plan.polish_window_s)
    measure_s: float | None = None  # None: from the radar noise in n (plan.measure_window_s)
    measure_fraction: float = 0.5  # ... or this share of the polish, if longer (long curves)
    polish_gain_1_s: float = 2.0
    polish_gain_end: float = 0.15
    polish_gain_end_optimistic: float = 0.05  # ... on a curve's optimistic first flight
    polish_gain_end_span: float = 0.05  # ... with the second neighbours in range
    gap_filter_s: float = 1.0
    control_period_s: float = 0.1
    planning_wind_m_s: float = 0.0  # the wind a fixed wing's spacing windows are planned for (plan.spacing_window_s)


@dataclass(frozen=True, slots=True)
class MissionSpec:
    """Everything the core needs: the area, the subtasks, the airframe, the sensors."""

    name: str
    area_m: tuple[tuple[float, float], ...]
    subtasks: tuple[Subtask, ...]
    vehicle: VehicleLimits
    sensors: SensorModel
    ata: AtaParams
    altitude: AltitudePlan | None = None
    """Layers and the band (``core.altitude``); None: every aircraft keeps its own altitude."""
    launch_m: tuple[tuple[float, float], ...] | None = None
    """Where the fleet is when the trigger's t0 comes (inside the area); None: anywhere in it."""

    @property
    def turn_radius_m(self) -> float:
        """The radius every planned curve and Dubins path respects (r_min with its margin)."""
        return self.vehicle.min_turn_radius_m * self.ata.turn_radius_margin

    @property
    def grow_distance_m(self) -> float:
        """rho of Step 4: about d_s / 2 (rho = d_s lost consensus in every noisy trial)."""
        if self.ata.grow_distance_m is not None:
            return self.ata.grow_distance_m
        return self.sensors.radar_range_m / 2.0

    @property
    def area_bounds_m(self) -> tuple[float, float, float, float]:
        xs = [p[0] for p in self.area_m]
        ys = [p[1] for p in self.area_m]
        return min(xs), min(ys), max(xs), max(ys)

    @property
    def area_diagonal_m(self) -> float:
        x0, y0, x1, y1 = self.area_bounds_m
        return math.hypot(x1 - x0, y1 - y0)
