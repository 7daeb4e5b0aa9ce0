"""One emulated autopilot, sans-I/O: MAVLink messages in, messages and airframe commands out.

The autopilot never reads a clock or a socket. The server hands it the simulated time with
every call (``now_s``), so timeouts, boot delays and stream rates all count in simulated time
and behave identically at any speed-up.

Per tick the server calls, for each aircraft:

- ``control(now_s, dt_s, state)``: what the autopilot asks of the airframe, as a Dubins command
  ``(forward_speed_m_s, yaw_rate_rad_s, lateral_speed_m_s)`` in ENU (yaw rate counter-clockwise
  positive); it also integrates the altitude, which the planar world does not model;
- ``telemetry(now_s, link, snapshot, i)``: the stream messages due on that link.

and for each message addressed to it, ``handle(msg, link, now_s)``, which returns the replies
for that link. Frames: MAVLink is NED with clockwise yaw; the world is ENU with headings
counter-clockwise from east. The conversions live in this module and ``sitl.server``'s
snapshot, nowhere else.

Behaviour copied from the real firmwares because clients depend on it:

- ArduPilot streams nothing but HEARTBEAT until asked (REQUEST_DATA_STREAM or
  SET_MESSAGE_INTERVAL); PX4 streams unasked.
- GPS time (SYSTEM_TIME.time_unix_usec) is 0 until the GPS has time, and GUIDED/OFFBOARD and
  arming are refused until the estimator is ready; both take a few simulated seconds.
- ArduCopter stops 3 s after the last velocity setpoint (staying in GUIDED); ArduPlane ignores
  velocity setpoints and takes MAV_CMD_GUIDED_CHANGE_SPEED/HEADING and SET_ATTITUDE_TARGET
  roll, loitering 3 s (GUID_TIMEOUT) after the last; PX4 refuses OFFBOARD without a fresh
  setpoint stream and switches to HOLD 1 s (COM_OF_LOSS_T) after it stops.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import NamedTuple, Protocol, Sequence

from pymavlink.dialects.v20 import all as mavlink

from sitl.codec import RawMessage, field_order_factory
from sitl.profiles import Profile

# The 1 Hz streams skip pymavlink's message objects (replies and one-shots keep them).
_HEARTBEAT = field_order_factory(mavlink.MAVLink_heartbeat_message)
_GPS_RAW_INT = field_order_factory(mavlink.MAVLink_gps_raw_int_message)
_SYS_STATUS = field_order_factory(mavlink.MAVLink_sys_status_message)
_SYSTEM_TIME = field_order_factory(mavlink.MAVLink_system_time_message)
_EXTENDED_SYS_STATE = field_order_factory(mavlink.MAVLink_extended_sys_state_message)
_VFR_HUD = field_order_factory(mavlink.MAVLink_vfr_hud_message)

_NOTHING: list = []
LINK_COMPANION = 0
LINK_GCS = 1
LINKS = (LINK_COMPANION, LINK_GCS)

GRAVITY_M_S2 = 9.80665
FORCE_DISARM_MAGIC = 21196
COPTER_CLIMB_M_S = 2.5
COPTER_DESCENT_M_S = 1.5
COPTER_LAND_M_S = 1.0
PLANE_CLIMB_M_S = 3.0
HEADING_GAIN_1_S = 1.5
PX4_TAKEOFF_CLIMB_M_S = 1.5
LANDED_DISARM_DELAY_S = 2.0
TIME_EPS_S = 1e-9
"""Simulated times this close are the same instant: tick times are sums of floats."""

# Which messages each ArduPilot stream group (REQUEST_DATA_STREAM) switches on.
ARDUPILOT_STREAM_GROUPS = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (
        mavlink.MAVLINK_MSG_ID_SYS_STATUS,
        mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
        mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    ),
    mavlink.MAV_DATA_STREAM_POSITION: (
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    mavlink.MAV_DATA_STREAM_EXTRA1: (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink.MAV_DATA_STREAM_EXTRA2: (mavlink.MAVLINK_MSG_ID_VFR_HUD,),
    mavlink.MAV_DATA_STREAM_EXTRA3: (mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,),
}

STREAMABLE = (
    mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
    mavlink.MAVLINK_MSG_ID_ATTITUDE,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mavlink.MAVLINK_MSG_ID_VFR_HUD,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
)
POSITION_MESSAGES = (
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
)

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)

# SET_POSITION_TARGET_* type_mask bits (POSITION_TARGET_TYPEMASK).
_IGNORE_VELOCITY = 0b111 << 3
_IGNORE_YAW = 1 << 10
_IGNORE_YAW_RATE = 1 << 11
_BODY_FRAMES = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED, mavlink.MAV_FRAME_BODY_FRD)
_WORLD_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
)


class Snapshot(Protocol):
    """Per-tick telemetry of the whole fleet, already in MAVLink units (see sitl.telemetry).

    The three fast streams come ready-packed for every aircraft, from this tick's state and
    each autopilot's altitude, climb rate and boot clock.
    """

    global_position_int: Sequence[RawMessage]
    local_position_ned: Sequence[RawMessage]
    attitude: Sequence[RawMessage]

    lat_e7: Sequence[int]
    lon_e7: Sequence[int]
    north_m: Sequence[float]
    east_m: Sequence[float]
    vn_m_s: Sequence[float]
    ve_m_s: Sequence[float]
    yaw_ned_rad: Sequence[float]
    yaw_rate_ned_rad_s: Sequence[float]
    roll_rad: Sequence[float]
    airspeed_m_s: Sequence[float]
    gps_valid: Sequence[bool]


class AircraftState(NamedTuple):
    """The true kinematic state the autopilot's controllers act on (world ENU)."""

    x_m: float
    y_m: float
    heading_rad: float
    speed_m_s: float


@dataclass(frozen=True, slots=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    x_m: float
    y_m: float


@dataclass(frozen=True, slots=True)
class VehicleLimits:
    min_speed_m_s: float
    cruise_speed_m_s: float
    max_speed_m_s: float
    max_yaw_rate_rad_s: float
    max_lateral_speed_m_s: float


@dataclass(frozen=True, slots=True)
class Timing:
    """When this autopilot's boot milestones happen, in simulated seconds since the sim started."""

    boot_s: float
    gps_time_ready_s: float
    estimator_ready_s: float


@dataclass(slots=True)
class _Stream:
    interval_s: float
    next_due_s: float


@dataclass(slots=True)
class _Setpoint:
    body: bool
    forward_or_east_m_s: float
    left_or_north_m_s: float
    climb_m_s: float
    yaw_rate_rad_s: float | None
    heading_rad: float | None
    received_s: float


def _wrap_pi(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _int(value: float) -> int:
    """A command parameter as an integer; NaN (\"unset\") reads as 0."""
    return int(value) if math.isfinite(value) else 0


def _clamp(value: float, lo: float, hi: float) -> float:
    return lo if value < lo else hi if value > hi else value


def ned_yaw_to_enu_heading(yaw_rad: float) -> float:
    return (math.pi / 2.0 - yaw_rad) % (2.0 * math.pi)


def param_name(param_id: str | bytes) -> str:
    """A PARAM_* message's ``param_id`` as text: pymavlink gives str or bytes, NUL-padded."""
    name = param_id if isinstance(param_id, str) else param_id.decode("ascii", "replace")
    return name.rstrip("\x00")


class Vehicle:
    """The autopilot of one aircraft (system id ``system_id``, component 1)."""

    def __init__(
        self,
        system_id: int,
        profile: Profile,
        limits: VehicleLimits,
        home: Home,
        timing: Timing,
        gps_epoch_us: int,
        telemetry_rate_hz: float,
        cruise_alt_m: float,
        airborne: bool,
        gps_sigma_m: float = 0.0,
    ) -> None:
        self.system_id = system_id
        self.profile = profile
        self.limits = limits
        self.home = home
        self.timing = timing
        self.gps_epoch_us = gps_epoch_us
        self.telemetry_rate_hz = telemetry_rate_hz
        self.gps_sigma_m = gps_sigma_m
        self.params = {name: list(v) for name, v in profile.default_params.items()}
        id_param = "SYSID_THISMAV" if profile.autopilot == "ardupilot" else "MAV_SYS_ID"
        self.params[id_param][0] = float(system_id)
        self.failed = False
        self.armed = airborne
        self.on_ground = not airborne
        self.alt_m = cruise_alt_m if airborne else 0.0
        self.climb_m_s = 0.0
        self.target_alt_m = self.alt_m
        self.mode_name = profile.air_start_mode if airborne else profile.ground_start_mode
        self._behaviour = profile.behaviour(self.mode_name)
        self._fixed_wing = profile.fixed_wing
        self._mode_entered_s = 0.0
        self._armed_on_ground_s: float | None = None
        self._landed_s: float | None = None
        self._setpoint: _Setpoint | None = None
        self._last_setpoint_s = -math.inf
        # ArduPlane GUIDED targets.
        self._target_speed_m_s = limits.cruise_speed_m_s
        self._target_heading_rad: float | None = None
        self._target_roll_rad: float | None = None
        self._heading_rate_limit_rad_s = limits.max_yaw_rate_rad_s
        self._last_guided_command_s = -math.inf
        self._last_heading_rad = 0.0
        self._streams: list[dict[int, _Stream]] = [{} for _ in LINKS]
        self._next_due_s = [0.0 for _ in LINKS]  # earliest stream due per link: most ticks skip
        self._pending: list[list[mavlink.MAVLink_message]] = [[] for _ in LINKS]
        self._link_active = [False for _ in LINKS]
        hb = _Stream(1.0, 0.0)
        for link in LINKS:
            self._streams[link][mavlink.MAVLINK_MSG_ID_HEARTBEAT] = _Stream(hb.interval_s, hb.next_due_s)
            if profile.streams_unasked:
                for msg_id, interval_s in self._px4_default_intervals().items():
                    self._streams[link][msg_id] = _Stream(interval_s, 0.0)
        self._taking_off = False
        self._loiter_radius_cache: float | None = None
        self._gps_announced = False
        self._estimator_announced = False

    # ------------------------------------------------------------------ public hooks

    @property
    def custom_mode(self) -> int:
        return self.profile.modes[self.mode_name]

    @property
    def behaviour(self) -> str:
        return self._behaviour

    @property
    def last_setpoint_s(self) -> float:
        """Simulated time the last setpoint arrived (-inf if never): what timeouts count from."""
        return max(self._last_setpoint_s, self._last_guided_command_s)

    def estimator_ready(self, now_s: float) -> bool:
        return now_s >= self.timing.estimator_ready_s

    def gps_time_ready(self, now_s: float) -> bool:
        return now_s >= self.timing.gps_time_ready_s

    def time_boot_ms(self, now_s: float) -> int:
        return int((now_s - self.timing.boot_s) * 1000.0) & 0xFFFFFFFF

    def gps_time_us(self, now_s: float) -> int:
        return self.gps_epoch_us + int(round(now_s * 1e6))

    def fail(self) -> None:
        self.failed = True

    def activate_link(self, link: int) -> None:
        """A peer exists on this link (the GCS socket only streams once a GCS has spoken)."""
        self._link_active[link] = True

    def pilot_set_mode(self, mode_name: str, now_s: float) -> None:
        """The pilot flips the mode switch: no preconditions, as an RC override."""
        if mode_name not in self.profile.modes:
            raise ValueError(
                f"unknown mode {mode_name!r} for {self.profile.autopilot} {self.profile.frame}; "
                f"known: {', '.join(self.profile.modes)}"
            )
        self._enter_mode(mode_name, now_s, announce=True)

    # ------------------------------------------------------------------ control

    def control(self, now_s: float, dt_s: float, state: AircraftState) -> tuple[float, float, float]:
        """Advance the autopilot's controllers by ``dt_s``; return (forward, yaw rate, lateral)."""
        self._last_heading_rad = state[2]
        if self.failed:
            return 0.0, 0.0, 0.0
        self._check_timeouts(now_s)
        fwd, yaw_rate, lateral, climb = self._guidance(now_s, state)
        self._integrate_altitude(now_s, dt_s, climb)
        if self.on_ground:
            return 0.0, 0.0, 0.0
        return fwd, yaw_rate, lateral

    def setpoint_deadline_s(self) -> float:
        """When a setpoint timeout would change what this autopilot flies, if nothing new arrives.

        The server ends a physics step there, so a timeout takes effect at its exact simulated
        time whatever the tick rate: the step up to the deadline flies the setpoint, the step
        after it the timeout behaviour. math.inf when no timeout is pending.
        """
        if self.failed or self._behaviour != "guided":
            return math.inf
        p = self.profile
        if p.autopilot == "ardupilot" and self._fixed_wing:
            return self._last_guided_command_s + self._param("GUID_TIMEOUT", p.setpoint_timeout_s)
        deadline = math.inf if self._setpoint is None else self._setpoint.received_s + p.setpoint_timeout_s
        if p.timeout_action == "hold":
            deadline = min(deadline, self._last_setpoint_s + self._param("COM_OF_LOSS_T", p.setpoint_timeout_s))
        return deadline

    def _check_timeouts(self, now_s: float) -> None:
        p = self.profile
        if self.behaviour == "guided" and p.timeout_action == "hold":
            if now_s > self._last_setpoint_s + self._param("COM_OF_LOSS_T", p.setpoint_timeout_s) + TIME_EPS_S:
                self._status(mavlink.MAV_SEVERITY_CRITICAL, "Failsafe activated: no offboard signal")
                self._enter_mode(p.hold_mode, now_s, announce=False)
        if self.armed and self.on_ground and not self._fixed_wing:
            if self._landed_s is not None and self.behaviour in ("land", "rtl"):
                if now_s - self._landed_s >= LANDED_DISARM_DELAY_S:
                    self._disarm("Disarmed by landing")
            elif self._armed_on_ground_s is not None:
                delay = self._param("DISARM_DELAY", self._param("COM_DISARM_PRFLT", 10.0))
                if delay > 0 and now_s - self._armed_on_ground_s >= delay:
                    self._disarm("Disarming: auto disarm on ground")

    def _guidance(self, now_s: float, state: AircraftState) -> tuple[float, float, float, float]:
        """(forward, yaw rate, lateral, climb) the controllers ask for in the current mode."""
        lim = self.limits
        p = self.profile
        behaviour = self.behaviour
        cruise = lim.cruise_speed_m_s
        alt_hold_climb = self._climb_towards(self.target_alt_m)
        if not self.armed:
            return 0.0, 0.0, 0.0, 0.0
        if self._taking_off:
            climb = PLANE_CLIMB_M_S if self._fixed_wing else self._takeoff_climb_m_s()
            forward = cruise if self._fixed_wing else 0.0
            if self.alt_m < self.target_alt_m - 0.05:
                return forward, 0.0, 0.0, climb
            self.alt_m = self.target_alt_m
            self._taking_off = False
            if behaviour == "takeoff":
                self._enter_mode(p.hold_mode, now_s, announce=False)
                behaviour = self.behaviour
        if behaviour == "guided":
            return self._guided(now_s, state)
        if behaviour == "rtl":
            dx = self.home.x_m - state.x_m
            dy = self.home.y_m - state.y_m
            distance = math.hypot(dx, dy)
            if self._fixed_wing:
                if distance < self._loiter_radius_m():
                    return self._loiter(cruise) + (alt_hold_climb,)
                return cruise, self._turn_to(math.atan2(dy, dx), state.heading_rad), 0.0, alt_hold_climb
            if distance > 1.0:
                fwd = min(cruise, distance)
                return fwd, self._turn_to(math.atan2(dy, dx), state.heading_rad), 0.0, alt_hold_climb
            return 0.0, 0.0, 0.0, -COPTER_LAND_M_S
        if behaviour == "land":
            if self._fixed_wing:
                return self._loiter(cruise) + (alt_hold_climb,)
            return 0.0, 0.0, 0.0, -COPTER_LAND_M_S
        if behaviour == "hold" or behaviour == "mission":
            if self._fixed_wing:
                return self._loiter(cruise) + (alt_hold_climb,)
            return 0.0, 0.0, 0.0, alt_hold_climb
        # Stick modes, sticks centred.
        if self._fixed_wing:
            return cruise, 0.0, 0.0, 0.0
        return 0.0, 0.0, 0.0, 0.0

    def _takeoff_climb_m_s(self) -> float:
        if self.profile.autopilot == "px4":
            return PX4_TAKEOFF_CLIMB_M_S
        return self._param("WPNAV_SPEED_UP", COPTER_CLIMB_M_S * 100.0) / 100.0

    def _guided(self, now_s: float, state: AircraftState) -> tuple[float, float, float, float]:
        p = self.profile
        lim = self.limits
        if p.autopilot == "ardupilot" and self._fixed_wing:
            fresh = now_s <= self._last_guided_command_s + self._param("GUID_TIMEOUT", p.setpoint_timeout_s) + TIME_EPS_S
            climb = self._climb_towards(self.target_alt_m)
            if self._target_roll_rad is not None and fresh:
                v = max(state.speed_m_s, 1.0)
                yaw_rate = -GRAVITY_M_S2 * math.tan(self._target_roll_rad) / v
                return self._target_speed_m_s, yaw_rate, 0.0, climb
            if self._target_heading_rad is not None and fresh:
                yaw_rate = self._turn_to(self._target_heading_rad, state.heading_rad, self._heading_rate_limit_rad_s)
                return self._target_speed_m_s, yaw_rate, 0.0, climb
            return self._loiter(self._target_speed_m_s) + (climb,)
        sp = self._setpoint
        timed_out = sp is None or now_s > sp.received_s + p.setpoint_timeout_s + TIME_EPS_S
        if timed_out:
            # PX4 has already switched to HOLD in _check_timeouts; this is ArduCopter's stop.
            if self._fixed_wing:
                return self._loiter(lim.cruise_speed_m_s) + (self._climb_towards(self.target_alt_m),)
            return 0.0, 0.0, 0.0, 0.0
        if self.on_ground:
            if p.autopilot == "px4" and not self._fixed_wing and sp.climb_m_s > 0.3:
                return 0.0, 0.0, 0.0, sp.climb_m_s
            return 0.0, 0.0, 0.0, 0.0
        if sp.body:
            fwd, left = sp.forward_or_east_m_s, sp.left_or_north_m_s
        else:
            c, s = math.cos(state.heading_rad), math.sin(state.heading_rad)
            east, north = sp.forward_or_east_m_s, sp.left_or_north_m_s
            if self._fixed_wing:
                speed = math.hypot(east, north)
                course = math.atan2(north, east) if speed > 0.1 else state.heading_rad
                fwd, left = speed, 0.0
                if sp.yaw_rate_rad_s is None:
                    return fwd, self._turn_to(course, state.heading_rad), 0.0, sp.climb_m_s
            else:
                fwd = east * c + north * s
                left = -east * s + north * c
        if sp.yaw_rate_rad_s is not None:
            yaw_rate = sp.yaw_rate_rad_s
        elif sp.heading_rad is not None:
            yaw_rate = self._turn_to(sp.heading_rad, state.heading_rad)
        else:
            yaw_rate = 0.0
        return fwd, yaw_rate, left, sp.climb_m_s

    def _loiter_radius_m(self) -> float:
        radius = self._loiter_radius_cache
        if radius is None:
            lim = self.limits
            radius = self._param("WP_LOITER_RAD", self._param("NAV_LOITER_RAD", 80.0))
            radius = max(abs(radius), lim.cruise_speed_m_s / lim.max_yaw_rate_rad_s)
            self._loiter_radius_cache = radius
        return radius

    def _loiter(self, speed_m_s: float) -> tuple[float, float, float]:
        """A clockwise loiter circle, as both firmwares fly by default."""
        speed = _clamp(speed_m_s, self.limits.min_speed_m_s, self.limits.max_speed_m_s)
        return speed, -speed / self._loiter_radius_m(), 0.0

    def _turn_to(self, heading_rad: float, current_rad: float, limit_rad_s: float | None = None) -> float:
        limit = self.limits.max_yaw_rate_rad_s if limit_rad_s is None else limit_rad_s
        return _clamp(HEADING_GAIN_1_S * _wrap_pi(heading_rad - current_rad), -limit, limit)

    def _climb_towards(self, alt_m: float) -> float:
        climb = PLANE_CLIMB_M_S if self._fixed_wing else COPTER_CLIMB_M_S
        return _clamp(alt_m - self.alt_m, -climb, climb)

    def _integrate_altitude(self, now_s: float, dt_s: float, climb_m_s: float) -> None:
        if not self.armed:
            climb_m_s = 0.0 if self.on_ground else -COPTER_DESCENT_M_S * 4
        up = PLANE_CLIMB_M_S if self._fixed_wing else COPTER_CLIMB_M_S
        down = PLANE_CLIMB_M_S if self._fixed_wing else COPTER_DESCENT_M_S
        climb_m_s = _clamp(climb_m_s, -down, up)
        if self.on_ground and climb_m_s <= 0.0:
            self.climb_m_s = 0.0
            return
        self.alt_m += climb_m_s * dt_s
        self.climb_m_s = climb_m_s
        if self.on_ground and self.alt_m > 0.0:
            self.on_ground = False
            self._armed_on_ground_s = None
            self._landed_s = None
        elif not self.on_ground and self.alt_m <= 0.0:
            self.alt_m = 0.0
            self.climb_m_s = 0.0
            self.on_ground = True
            self._landed_s = now_s
            if self.armed:
                self._armed_on_ground_s = now_s

    # ------------------------------------------------------------------ telemetry

    def _px4_default_intervals(self) -> dict[int, float]:
        fast = 1.0 / self.telemetry_rate_hz
        return {
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: fast,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: fast,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: fast,
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
            mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
            mavlink.MAVLINK_MSG_ID_VFR_HUD: 1.0,
        }

    def _default_interval_s(self, msg_id: int) -> float:
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return 1.0
        return self._px4_default_intervals().get(msg_id, 1.0)

    def telemetry(self, now_s: float, link: int, snap: Snapshot, i: int) -> list[mavlink.MAVLink_message]:
        """Messages due on ``link`` at ``now_s``: queued replies first, then due streams."""
        if self.failed:
            return []
        out = self._pending[link]
        if out:
            self._pending[link] = []
        if not self._link_active[link] or now_s + 1e-9 < self._next_due_s[link]:
            return list(out) if out else _NOTHING
        out = list(out)
        self._announce_milestones(now_s)
        earliest = math.inf
        for msg_id, stream in self._streams[link].items():
            if now_s + 1e-9 >= stream.next_due_s:
                stream.next_due_s += stream.interval_s
                if stream.next_due_s <= now_s:
                    stream.next_due_s = now_s + stream.interval_s
                msg = self._build(msg_id, now_s, snap, i)
                if msg is not None:
                    out.append(msg)
            if stream.next_due_s < earliest:
                earliest = stream.next_due_s
        self._next_due_s[link] = earliest
        out.extend(self._pending[link])
        self._pending[link] = []
        return out

    def _announce_milestones(self, now_s: float) -> None:
        if not self._gps_announced and self.gps_time_ready(now_s):
            self._gps_announced = True
            if self.profile.autopilot == "ardupilot":
                self._status(mavlink.MAV_SEVERITY_INFO, "GPS 1: detected u-blox")
        if not self._estimator_announced and self.estimator_ready(now_s):
            self._estimator_announced = True
            text = "EKF3 IMU0 is using GPS" if self.profile.autopilot == "ardupilot" else "home set"
            self._status(mavlink.MAV_SEVERITY_INFO, text)

    def _build(self, msg_id: int, now_s: float, snap: Snapshot, i: int) -> mavlink.MAVLink_message | RawMessage | None:
        position_ok = self.estimator_ready(now_s)
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return _HEARTBEAT(*self._heartbeat_fields())
        if msg_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            if not position_ok:
                if self.profile.autopilot == "px4":
                    return None
                return mavlink.MAVLink_global_position_int_message(self.time_boot_ms(now_s), 0, 0, 0, 0, 0, 0, 0, 65535)
            if not snap.gps_valid[i]:
                return None
            return snap.global_position_int[i]
        if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            if not position_ok or not snap.gps_valid[i]:
                return None
            return snap.local_position_ned[i]
        if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            return snap.attitude[i]
        if msg_id == mavlink.MAVLINK_MSG_ID_GPS_RAW_INT:
            have_fix = self.gps_time_ready(now_s) and snap.gps_valid[i]
            speed = math.hypot(snap.vn_m_s[i], snap.ve_m_s[i])
            cog = (int(math.degrees(math.atan2(snap.ve_m_s[i], snap.vn_m_s[i])) * 100.0) % 36000) if speed > 0.2 else 0
            sigma_mm = int(max(self.gps_sigma_m, 0.3) * 1000)
            return _GPS_RAW_INT(
                int((now_s - self.timing.boot_s) * 1e6),
                mavlink.GPS_FIX_TYPE_3D_FIX if have_fix else mavlink.GPS_FIX_TYPE_NO_FIX,
                snap.lat_e7[i] if have_fix else 0,
                snap.lon_e7[i] if have_fix else 0,
                int(round((self.home.alt_msl_m + self.alt_m) * 1000.0)) if have_fix else 0,
                121 if have_fix else 9999,
                200 if have_fix else 9999,
                int(round(speed * 100.0)) if have_fix else 0,
                cog,
                14 if have_fix else 0,
                0,
                sigma_mm,
                2 * sigma_mm,
                250,
                0,
                0,
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            sensors = (
                mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
                | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
                | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                | mavlink.MAV_SYS_STATUS_SENSOR_GPS
                | mavlink.MAV_SYS_STATUS_AHRS
                | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
            )
            health = sensors
            if not (self.gps_time_ready(now_s) and snap.gps_valid[i]):
                health &= ~mavlink.MAV_SYS_STATUS_SENSOR_GPS
            if not position_ok:
                health &= ~mavlink.MAV_SYS_STATUS_AHRS
            return _SYS_STATUS(
                sensors, sensors, health, 250, 16200, 1200 if self.armed else 50, 90, 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
            unix_us = self.gps_time_us(now_s) if self.gps_time_ready(now_s) else 0
            return _SYSTEM_TIME(unix_us, self.time_boot_ms(now_s))
        if msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            if self.on_ground:
                landed = mavlink.MAV_LANDED_STATE_ON_GROUND
            elif self.behaviour == "takeoff" or self._taking_off:
                landed = mavlink.MAV_LANDED_STATE_TAKEOFF
            elif self.behaviour == "land" and not self._fixed_wing:
                landed = mavlink.MAV_LANDED_STATE_LANDING
            else:
                landed = mavlink.MAV_LANDED_STATE_IN_AIR
            vtol = mavlink.MAV_VTOL_STATE_UNDEFINED
            return _EXTENDED_SYS_STATE(vtol, landed)
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return self.home_position(now_s)
        if msg_id == mavlink.MAVLINK_MSG_ID_VFR_HUD:
            heading_deg = int(math.degrees(snap.yaw_ned_rad[i])) % 360
            return _VFR_HUD(
                snap.airspeed_m_s[i],
                math.hypot(snap.vn_m_s[i], snap.ve_m_s[i]),
                heading_deg,
                45 if self.armed and not self.on_ground else 0,
                self.home.alt_msl_m + self.alt_m,
                self.climb_m_s,
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self.autopilot_version()
        return None

    def heartbeat(self) -> mavlink.MAVLink_heartbeat_message:
        return mavlink.MAVLink_heartbeat_message(*self._heartbeat_fields())

    def _heartbeat_fields(self) -> tuple[int, int, int, int, int, int]:
        behaviour = self.behaviour
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        if behaviour in ("guided", "rtl", "land", "takeoff", "hold", "mission"):
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if behaviour in ("rtl", "land", "takeoff", "mission"):
            base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        if self.mode_name in ("MANUAL", "ACRO", "STABILIZE", "STABILIZED", "ALTCTL", "POSCTL", "ALT_HOLD", "FBWA"):
            base |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        state = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return self.profile.mav_type, self.profile.mav_autopilot, base, self.custom_mode, state, 3

    def home_position(self, now_s: float) -> mavlink.MAVLink_home_position_message | None:
        if not self.estimator_ready(now_s):
            return None
        return mavlink.MAVLink_home_position_message(
            int(round(self.home.lat_deg * 1e7)),
            int(round(self.home.lon_deg * 1e7)),
            int(round(self.home.alt_msl_m * 1000.0)),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            self.gps_time_us(now_s) if self.gps_time_ready(now_s) else 0,
        )

    def autopilot_version(self) -> mavlink.MAVLink_autopilot_version_message:
        uid = 0x5349544C00000000 | self.system_id
        return mavlink.MAVLink_autopilot_version_message(
            CAPABILITIES | self.profile.param_encoding_capability,
            self.profile.flight_sw_version,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0x1209,
            0x5741,
            uid,
            [0] * 18,
        )

    def _status(self, severity: int, text: str) -> None:
        for link in LINKS:
            if self._link_active[link]:
                self._pending[link].append(mavlink.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))

    # ------------------------------------------------------------------ incoming

    def handle(self, msg: mavlink.MAVLink_message, link: int, now_s: float) -> list[mavlink.MAVLink_message]:
        """React to one message received on ``link``; return the replies for that link."""
        if self.failed:
            return []
        self._link_active[link] = True
        handler = _HANDLERS.get(msg.get_msgId())
        if handler is None:
            return []
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.system_id):
            return []
        component = getattr(msg, "target_component", 0)
        if component not in (0, mavlink.MAV_COMP_ID_AUTOPILOT1):
            return []
        return handler(self, msg, link, now_s)

    def _on_command_long(self, msg, link, now_s):
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return self._command(msg.command, params, msg, link, now_s)

    def _on_command_int(self, msg, link, now_s):
        params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        return self._command(msg.command, params, msg, link, now_s)

    def _command(self, command: int, p: tuple, msg, link: int, now_s: float) -> list:
        replies: list = []
        result = self._execute(command, p, msg, link, now_s, replies)
        ack = mavlink.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        return [ack] + replies

    def _execute(self, command: int, p: tuple, msg, link: int, now_s: float, replies: list) -> int:
        cmd = mavlink
        accepted = cmd.MAV_RESULT_ACCEPTED
        reject = self.profile.reject_result
        if command == cmd.MAV_CMD_DO_SET_MODE:
            mode_name = self._decode_mode(_int(p[0]), p[1], p[2])
            if mode_name is None:
                return cmd.MAV_RESULT_DENIED if self.profile.autopilot == "px4" else cmd.MAV_RESULT_FAILED
            return accepted if self._request_mode(mode_name, now_s) else reject
        if command == cmd.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0] > 0.5, _int(p[1]) == FORCE_DISARM_MAGIC, now_s)
        if command == cmd.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(p[6], now_s)
        if command == cmd.MAV_CMD_NAV_LAND:
            if self._fixed_wing:
                return cmd.MAV_RESULT_UNSUPPORTED
            return accepted if self._request_mode("LAND", now_s) else reject
        if command == cmd.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return accepted if self._request_mode("RTL", now_s) else reject
        if command == cmd.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(link, _int(p[0]), p[1] if math.isfinite(p[1]) else 0.0, now_s)
        if command == cmd.MAV_CMD_GET_MESSAGE_INTERVAL:
            stream = self._streams[link].get(_int(p[0]))
            interval_us = int(stream.interval_s * 1e6) if stream else 0
            replies.append(mavlink.MAVLink_message_interval_message(_int(p[0]), interval_us))
            return accepted
        if command == cmd.MAV_CMD_REQUEST_MESSAGE:
            reply = self._build_one_shot(_int(p[0]), now_s)
            if reply is None:
                return cmd.MAV_RESULT_DENIED
            self._pending[link].append(reply)
            return accepted
        if command == cmd.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._pending[link].append(self.autopilot_version())
            return accepted
        if command == cmd.MAV_CMD_GET_HOME_POSITION:
            home = self.home_position(now_s)
            if home is None:
                return reject
            self._pending[link].append(home)
            return accepted
        if command == cmd.MAV_CMD_DO_CHANGE_SPEED:
            if math.isfinite(p[1]) and p[1] > 0:
                self._target_speed_m_s = _clamp(p[1], self.limits.min_speed_m_s, self.limits.max_speed_m_s)
            return accepted
        if self.profile.autopilot == "ardupilot" and self._fixed_wing:
            if command == cmd.MAV_CMD_GUIDED_CHANGE_SPEED:
                if self.behaviour != "guided":
                    return cmd.MAV_RESULT_FAILED
                self._target_speed_m_s = _clamp(p[1], self.limits.min_speed_m_s, self.limits.max_speed_m_s)
                self._last_guided_command_s = now_s
                return accepted
            if command == cmd.MAV_CMD_GUIDED_CHANGE_HEADING:
                if self.behaviour != "guided":
                    return cmd.MAV_RESULT_FAILED
                self._target_heading_rad = ned_yaw_to_enu_heading(math.radians(p[1]))
                self._target_roll_rad = None
                accel = p[2]
                v = max(self._target_speed_m_s, 1.0)
                limit = self.limits.max_yaw_rate_rad_s
                self._heading_rate_limit_rad_s = min(limit, accel / v) if accel > 0 else limit
                self._last_guided_command_s = now_s
                return accepted
            if command == cmd.MAV_CMD_GUIDED_CHANGE_ALTITUDE:
                if self.behaviour != "guided":
                    return cmd.MAV_RESULT_FAILED
                self.target_alt_m = max(p[6] - self._frame_alt_offset(msg), 0.0)
                return accepted
        return cmd.MAV_RESULT_UNSUPPORTED

    def _frame_alt_offset(self, msg) -> float:
        frame = getattr(msg, "frame", mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
        if frame in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
            return self.home.alt_msl_m
        return 0.0

    def _build_one_shot(self, msg_id: int, now_s: float):
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self.autopilot_version()
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return self.home_position(now_s)
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        if msg_id == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
            unix_us = self.gps_time_us(now_s) if self.gps_time_ready(now_s) else 0
            return mavlink.MAVLink_system_time_message(unix_us, self.time_boot_ms(now_s))
        if msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            landed = mavlink.MAV_LANDED_STATE_ON_GROUND if self.on_ground else mavlink.MAV_LANDED_STATE_IN_AIR
            return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)
        return None

    def _set_interval(self, link: int, msg_id: int, interval_us: float, now_s: float) -> int:
        if msg_id not in STREAMABLE:
            return mavlink.MAV_RESULT_DENIED
        streams = self._streams[link]
        if interval_us < 0:
            streams.pop(msg_id, None)
            return mavlink.MAV_RESULT_ACCEPTED
        interval_s = self._default_interval_s(msg_id) if interval_us == 0 else interval_us / 1e6
        streams[msg_id] = _Stream(interval_s, now_s)
        self._next_due_s[link] = now_s
        return mavlink.MAV_RESULT_ACCEPTED

    def _on_request_data_stream(self, msg, link, now_s):
        if self.profile.autopilot != "ardupilot":
            return []
        groups = (
            list(ARDUPILOT_STREAM_GROUPS) if msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL else [msg.req_stream_id]
        )
        for group in groups:
            for msg_id in ARDUPILOT_STREAM_GROUPS.get(group, ()):
                if msg.start_stop == 0 or msg.req_message_rate == 0:
                    self._streams[link].pop(msg_id, None)
                else:
                    self._streams[link][msg_id] = _Stream(1.0 / msg.req_message_rate, now_s)
                    self._next_due_s[link] = now_s
        return []

    def _decode_mode(self, base_mode: int, custom: float, sub: float) -> str | None:
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        if self.profile.autopilot == "px4":
            number = (_int(custom) << 16) | (_int(sub) << 24)
            if _int(custom) == 4 and _int(sub) == 0:
                number = self.profile.modes["HOLD"]
        else:
            number = _int(custom)
        return self.profile.mode_names.get(number)

    def _on_set_mode(self, msg, link, now_s):
        if self.profile.autopilot == "px4":
            mode_name = self.profile.mode_names.get(msg.custom_mode)
        else:
            mode_name = self.profile.mode_names.get(msg.custom_mode)
        if mode_name is not None:
            self._request_mode(mode_name, now_s)
        return []

    def _request_mode(self, mode_name: str, now_s: float) -> bool:
        """A mode change asked over MAVLink: checked as the firmware checks it."""
        behaviour = self.profile.behaviour(mode_name)
        needs_position = behaviour in ("guided", "rtl", "land", "takeoff", "hold", "mission")
        if needs_position and not self.estimator_ready(now_s):
            self._status(mavlink.MAV_SEVERITY_WARNING, f"Mode change to {mode_name} failed: requires position")
            return False
        if behaviour == "mission":
            self._status(mavlink.MAV_SEVERITY_WARNING, "Mode change failed: no mission")
            return False
        if behaviour == "takeoff" and self.profile.autopilot == "ardupilot" and not self.armed:
            return False
        if mode_name == "OFFBOARD":
            timeout = self._param("COM_OF_LOSS_T", self.profile.setpoint_timeout_s)
            if now_s - self._last_setpoint_s > timeout:
                self._status(mavlink.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available")
                return False
        if behaviour == "takeoff":
            self._begin_takeoff(math.nan, now_s)
        self._enter_mode(mode_name, now_s, announce=False)
        return True

    def _enter_mode(self, mode_name: str, now_s: float, announce: bool) -> None:
        if mode_name == self.mode_name:
            return
        self.mode_name = mode_name
        self._behaviour = self.profile.behaviour(mode_name)
        self._mode_entered_s = now_s
        behaviour = self.behaviour
        if behaviour == "guided":
            self._target_heading_rad = None
            self._target_roll_rad = None
            self._target_speed_m_s = self.limits.cruise_speed_m_s
            self._last_guided_command_s = -math.inf
        if behaviour != "takeoff":
            self._taking_off = False
            self.target_alt_m = 0.0 if self.on_ground else self.alt_m
        if announce:
            self._status(mavlink.MAV_SEVERITY_INFO, f"Mode {mode_name}")

    def _arm_disarm(self, arm: bool, force: bool, now_s: float) -> int:
        reject = self.profile.reject_result
        if arm:
            if self.armed:
                return mavlink.MAV_RESULT_ACCEPTED
            if not force and not self.estimator_ready(now_s):
                text = "PreArm: Need Position Estimate" if self.profile.autopilot == "ardupilot" else (
                    "Arming denied: Preflight checks failed"
                )
                self._status(mavlink.MAV_SEVERITY_CRITICAL, text)
                return reject
            if self.behaviour in ("rtl", "land", "mission") and not force:
                return reject
            self.armed = True
            if self.on_ground:
                self._armed_on_ground_s = now_s
                self._landed_s = None
            return mavlink.MAV_RESULT_ACCEPTED
        if not self.armed:
            return mavlink.MAV_RESULT_ACCEPTED
        if not self.on_ground and not force:
            self._status(mavlink.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return reject
        self._disarm("Disarming")
        return mavlink.MAV_RESULT_ACCEPTED

    def _disarm(self, text: str) -> None:
        self.armed = False
        self._armed_on_ground_s = None
        self._taking_off = False
        self._status(mavlink.MAV_SEVERITY_INFO, text)

    def _takeoff(self, alt_param: float, now_s: float) -> int:
        p = self.profile
        reject = p.reject_result
        if not self.armed or not self.on_ground or not self.estimator_ready(now_s):
            return reject
        if p.autopilot == "ardupilot" and not self._fixed_wing and self.behaviour != "guided":
            return reject
        self._begin_takeoff(alt_param, now_s)
        if p.autopilot == "px4" or self._fixed_wing:
            self._enter_mode("TAKEOFF", now_s, announce=False)
        return mavlink.MAV_RESULT_ACCEPTED

    def _begin_takeoff(self, alt_param: float, now_s: float) -> None:
        p = self.profile
        if p.autopilot == "px4":
            default = self._param("MIS_TAKEOFF_ALT", 2.5)
            # PX4's takeoff altitude is AMSL; NaN means "my default".
            alt = default if not math.isfinite(alt_param) else alt_param - self.home.alt_msl_m
        else:
            default = self._param("TKOFF_ALT", 50.0) if self._fixed_wing else 0.0
            alt = alt_param if math.isfinite(alt_param) and alt_param > 0 else default
        if alt <= 0.0:
            alt = default if default > 0 else 2.5
        self.target_alt_m = alt
        self._taking_off = True
        if self._fixed_wing:
            # A hand launch: the aircraft is flying the moment it leaves the hand.
            self.on_ground = False
            self.alt_m = max(self.alt_m, 0.5)
            self._armed_on_ground_s = None

    def _param(self, name: str, default: float) -> float:
        value = self.params.get(name)
        return value[0] if value is not None else default

    def _on_set_position_target(self, msg, link, now_s):
        p = self.profile
        if p.autopilot == "ardupilot" and self._fixed_wing:
            return []  # ArduPlane ignores velocity setpoints in GUIDED.
        mask = msg.type_mask
        if mask & _IGNORE_VELOCITY == _IGNORE_VELOCITY:
            return []
        frame = msg.coordinate_frame
        if frame in _BODY_FRAMES:
            body = True
            a, b = msg.vx, -msg.vy
        elif frame in _WORLD_FRAMES:
            body = False
            a, b = msg.vy, msg.vx
        else:
            return []
        yaw_rate = None if mask & _IGNORE_YAW_RATE else -msg.yaw_rate
        heading = None
        if yaw_rate is None and not mask & _IGNORE_YAW:
            heading = ned_yaw_to_enu_heading(msg.yaw)
            if body:
                heading = (self._last_heading_rad + heading - math.pi / 2.0) % (2.0 * math.pi)
        self._setpoint = _Setpoint(body, a, b, -msg.vz, yaw_rate, heading, now_s)
        self._last_setpoint_s = now_s
        return []

    def _on_set_attitude_target(self, msg, link, now_s):
        p = self.profile
        self._last_setpoint_s = now_s
        if not (p.autopilot == "ardupilot" and self._fixed_wing):
            return []
        if msg.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            return []
        w, x, y, z = msg.q
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        self._target_roll_rad = roll
        self._last_guided_command_s = now_s
        return []

    # -------------------------------------------------------------- parameters and missions

    def _param_value(self, index: int, name: str) -> mavlink.MAVLink_param_value_message:
        value, ptype = self.params[name]
        if self.profile.autopilot == "px4" and ptype != mavlink.MAV_PARAM_TYPE_REAL32:
            wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        else:
            wire = float(value)
        return mavlink.MAVLink_param_value_message(name.encode(), wire, ptype, len(self.params), index)

    def _on_param_request_list(self, msg, link, now_s):
        return [self._param_value(i, name) for i, name in enumerate(self.params)]

    def _on_param_request_read(self, msg, link, now_s):
        names = list(self.params)
        name = param_name(msg.param_id)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                return []
            name = names[msg.param_index]
        if name not in self.params:
            return []
        return [self._param_value(names.index(name), name)]

    def _on_param_set(self, msg, link, now_s):
        name = param_name(msg.param_id)
        if name not in self.params:
            return []
        ptype = self.params[name][1]
        if self.profile.autopilot == "px4" and ptype != mavlink.MAV_PARAM_TYPE_REAL32:
            value = float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
        elif ptype == mavlink.MAV_PARAM_TYPE_REAL32:
            value = float(msg.param_value)
        else:
            value = float(int(msg.param_value))
        self.params[name][0] = value
        self._loiter_radius_cache = None
        return [self._param_value(list(self.params).index(name), name)]

    def _on_mission_request_list(self, msg, link, now_s):
        return [mavlink.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), 0, msg.mission_type)]

    def _on_mission_count(self, msg, link, now_s):
        return [
            mavlink.MAVLink_mission_ack_message(
                msg.get_srcSystem(), msg.get_srcComponent(), mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type
            )
        ]

    def _on_mission_clear_all(self, msg, link, now_s):
        return [
            mavlink.MAVLink_mission_ack_message(
                msg.get_srcSystem(), msg.get_srcComponent(), mavlink.MAV_MISSION_ACCEPTED, msg.mission_type
            )
        ]

    def _on_timesync(self, msg, link, now_s):
        if msg.tc1 != 0:
            return []
        now_ns = int((now_s - self.timing.boot_s) * 1e9)
        return [mavlink.MAVLink_timesync_message(now_ns, msg.ts1)]


_HANDLERS = {
    mavlink.MAVLINK_MSG_ID_COMMAND_LONG: Vehicle._on_command_long,
    mavlink.MAVLINK_MSG_ID_COMMAND_INT: Vehicle._on_command_int,
    mavlink.MAVLINK_MSG_ID_SET_MODE: Vehicle._on_set_mode,
    mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: Vehicle._on_set_position_target,
    mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: Vehicle._on_set_position_target,
    mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: Vehicle._on_set_attitude_target,
    mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: Vehicle._on_request_data_stream,
    mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: Vehicle._on_param_request_list,
    mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: Vehicle._on_param_request_read,
    mavlink.MAVLINK_MSG_ID_PARAM_SET: Vehicle._on_param_set,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: Vehicle._on_mission_request_list,
    mavlink.MAVLINK_MSG_ID_MISSION_COUNT: Vehicle._on_mission_count,
    mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: Vehicle._on_mission_clear_all,
    mavlink.MAVLINK_MSG_ID_TIMESYNC: Vehicle._on_timesync,
}
