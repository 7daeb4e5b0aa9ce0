"""What differs between autopilots, as data and a few small functions.

A profile is picked from the autopilot's HEARTBEAT (``autopilot`` and ``type`` fields). It
says which mode hands control to the companion (ArduPilot GUIDED, PX4 OFFBOARD), which mode
to hand back on exit (LOITER / HOLD), how long the autopilot waits for setpoints before its
own failsafe acts, and how a (speed, yaw rate) setpoint is spelled for that airframe:

- ArduCopter and PX4 multicopters take a body-frame velocity and yaw rate
  (SET_POSITION_TARGET_LOCAL_NED, MAV_FRAME_BODY_NED, type_mask 1479).
- ArduPlane takes no velocity setpoints in GUIDED; it takes MAV_CMD_GUIDED_CHANGE_SPEED and
  MAV_CMD_GUIDED_CHANGE_HEADING (COMMAND_INT only: sent as COMMAND_LONG they are acknowledged
  but not executed). The yaw rate becomes a heading a short look-ahead away plus the lateral
  acceleration that turns at that rate.
- PX4 fixed-wing (v1.15 and later, checked against AUTOPILOT_VERSION before engaging, the first
  with offboard path following; MAV_TYPE_FIXED_WING only) takes no velocity, yaw-rate or
  airspeed setpoint in OFFBOARD: "velocity-only and acceleration-only setpoints are not
  supported" and a body-frame position is ignored (PX4 docs, Offboard Mode, Fixed-wing). What
  it flies is a position setpoint, and a position with a velocity as a path: the line through
  the position along the velocity, followed by its own path controller (NPFG) and energy
  controller (TECS), stall protection and all. So the yaw rate becomes such a line
  (SET_POSITION_TARGET_GLOBAL_INT, MAV_FRAME_GLOBAL_INT, type_mask 3520: position and velocity;
  ``link.fw_path`` says why it turns at the commanded rate), the height its altitude (AMSL,
  the frame PX4 converts exactly; its GLOBAL_RELATIVE_ALT_INT conversion is off by twice any
  difference between home and the EKF origin). The speed is the one thing that path is flown
  at and no setpoint carries: PX4 sets the offboard cruising speed to NaN, ignores the
  velocity's magnitude (PR #21211, which would have used it, was closed) and applies
  MAV_CMD_DO_CHANGE_SPEED only in its other modes (issues #18408, #21147), so it flies
  FW_AIRSPD_TRIM, clamped by PX4 to FW_AIRSPD_MIN..MAX and slewed at 1 m/s^2. The agent
  therefore sets FW_AIRSPD_TRIM (PARAM_SET, gated by ``CommandGate``; PX4 saves a changed
  parameter at most every 2 s) and puts the operator's value back when it lets go. Attitude
  and thrust (SET_ATTITUDE_TARGET) would carry a speed only through a throttle loop of our
  own, with PX4's TECS and its underspeed protection switched off: not taken.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from ata_companion.core.config import VehicleLimits
from ata_companion.core.types import Setpoint
from ata_companion.link import fw_path, translate
from ata_companion.link.codec import AUTOPILOT_COMPONENT_ID, MAVLinkMessage, mavlink, param_name, param_set_message

__all__ = [
    "ARDUCOPTER",
    "ARDUPLANE",
    "PX4_FIXED_WING",
    "PX4_MULTICOPTER",
    "AutopilotProfile",
    "CommandGate",
    "airspeed_message",
    "detect_profile",
    "firmware_version",
    "setpoint_messages",
    "takeoff_params",
]

BODY_VELOCITY_YAW_RATE_MASK = 1479
"""type_mask: ignore position (bits 0-2), acceleration (6-8) and yaw (10); use vx, vy, vz, yaw rate."""
PX4_FW_PATH_MASK = 3520
"""type_mask: ignore acceleration (bits 6-8), yaw (10) and yaw rate (11); use position and vx, vy, vz
(PX4 v1.15 follows the path only with all three velocity components finite)."""

ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
CUSTOM_MODE_FLAG = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

#: How far ahead ArduPlane's heading target is put, turning a yaw rate into a heading.
PLANE_HEADING_LOOKAHEAD_S = 2.0
#: The smallest lateral acceleration allowed to ArduPlane, so it still corrects small errors.
PLANE_MIN_LATERAL_ACCEL_M_S2 = 0.5
#: ArduPlane keeps a GUIDED speed/heading until told otherwise or GUID_TIMEOUT (3 s) passes, so
#: a command is repeated only when its value moved this much, or after the keep-alive period.
PLANE_SPEED_RESEND_M_S = 0.2
PLANE_HEADING_RESEND_DEG = 0.5
PLANE_LATERAL_ACCEL_RESEND_M_S2 = 0.1
PLANE_KEEPALIVE_S = 1.0
#: The climb rate asked of ArduPlane on an altitude change (gentle, as the multirotors').
PLANE_CLIMB_RATE_M_S = 1.0
PLANE_ALTITUDE_RESEND_M = 0.5
#: PX4 fixed wing: the parameter its offboard path is flown at, and how often it is rewritten:
#: as ArduPlane's speed command, at once when the speed moved this much and the exact value
#: again after the keep-alive. The spacing law needs its speed changes applied when it makes
#: them: holding each value for a second (at most one PARAM_SET a second) left 8 emulated PX4
#: planes of the built-in mission with n estimates spread 7.6..8.3 on the curve where they
#: otherwise read 8.00 +- 0.04 and allocate (a 0.2 m/s dead band with a 5 s keep-alive did
#: as badly). It averages about one PARAM_SET a second; PX4 saves a changed parameter at most
#: every 2 s.
PX4_FW_AIRSPEED_PARAM = "FW_AIRSPD_TRIM"
PX4_FW_AIRSPEED_RESEND_M_S = 0.2
PX4_FW_AIRSPEED_MIN_INTERVAL_S = 0.0
PX4_FW_AIRSPEED_KEEPALIVE_S = 1.0
PX4_FW_AIRSPEED_SLEW_M_S2 = 1.0
"""FixedwingPositionControl slews its airspeed setpoint at this rate (``ASPD_SP_SLEW_RATE``, a
constant of the code, not a parameter): the mission's ``vehicle.speed_slew_m_s2``."""

_COPTER_MODES = {0: "STABILIZE", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
                 9: "LAND", 16: "POSHOLD", 17: "BRAKE", 20: "GUIDED_NOGPS", 21: "SMART_RTL"}
_PLANE_MODES = {0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 5: "FBWA", 6: "FBWB", 7: "CRUISE",
                10: "AUTO", 11: "RTL", 12: "LOITER", 13: "TAKEOFF", 15: "GUIDED", 17: "QSTABILIZE",
                18: "QHOVER", 19: "QLOITER", 20: "QLAND", 21: "QRTL"}
_PX4_MAIN_MODES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
                   7: "STABILIZED", 8: "RATTITUDE"}
_PX4_AUTO_SUB_MODES = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
                       8: "FOLLOW_TARGET", 9: "PRECLAND"}


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4 packs its mode into HEARTBEAT.custom_mode: main mode in bits 16-23, sub mode 24-31."""
    return (main_mode << 16) | (sub_mode << 24)


@dataclass(frozen=True, slots=True)
class AutopilotProfile:
    """One autopilot family and airframe class (see the module docstring)."""

    name: str
    firmware: str  # "ardupilot" or "px4"
    fixed_wing: bool
    guided_mode: int  # HEARTBEAT.custom_mode that hands control to the companion
    safe_mode: int  # custom_mode handed back on exit
    setpoint_timeout_s: float  # the autopilot's own default: GUID_TIMEOUT / COM_OF_LOSS_T
    stream_before_switch: bool  # PX4: OFFBOARD is refused without a setpoint stream first
    setpoint_kind: str  # "body_velocity" or "speed_heading"
    can_take_off: bool
    mode_names: Mapping[int, str] = field(default_factory=dict)
    guided_before_arming: bool = False  # ArduPilot arms and takes off in GUIDED
    takeoff_altitude_amsl: bool = False  # PX4's NAV_TAKEOFF param7 is AMSL, ArduPilot's above home
    airspeed_param: str | None = None  # PX4 fixed wing: the speed is this parameter, not a setpoint
    min_version: tuple[int, int] | None = None  # oldest firmware (major, minor) whose setpoints these are
    engage_params: tuple[str, ...] = ()  # read before engaging (the speed's original, the path's gain)
    speed_slew_m_s2: float | None = None  # how fast the firmware moves its speed setpoint (None: at once)
    takeoff_modes: tuple[int, ...] = ()  # the mode the firmware's own take-off climbs in (PX4: TAKEOFF)
    takeoff_done_modes: tuple[int, ...] = ()  # where that take-off ends, at its altitude (PX4: LOITER)

    def in_guided(self, custom_mode: int) -> bool:
        if self.firmware == "px4":
            return (custom_mode >> 16) & 0xFF == (self.guided_mode >> 16) & 0xFF
        return custom_mode == self.guided_mode

    def mode_name(self, custom_mode: int) -> str:
        if self.firmware == "px4":
            main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
            name = _PX4_MAIN_MODES.get(main, f"MODE_{main}")
            if main == 4:
                name += "_" + _PX4_AUTO_SUB_MODES.get(sub, str(sub))
            return name
        return self.mode_names.get(custom_mode, f"MODE_{custom_mode}")

    def set_mode_params(self, custom_mode: int) -> tuple[float, float, float]:
        """param1..3 of MAV_CMD_DO_SET_MODE for ``custom_mode``."""
        if self.firmware == "px4":
            return float(CUSTOM_MODE_FLAG), float((custom_mode >> 16) & 0xFF), float((custom_mode >> 24) & 0xFF)
        return float(CUSTOM_MODE_FLAG), float(custom_mode), 0.0


ARDUCOPTER = AutopilotProfile(
    name="arducopter", firmware="ardupilot", fixed_wing=False, guided_mode=4, safe_mode=5,
    setpoint_timeout_s=3.0, stream_before_switch=False, setpoint_kind="body_velocity",
    can_take_off=True, mode_names=_COPTER_MODES, guided_before_arming=True,
)
ARDUPLANE = AutopilotProfile(
    name="arduplane", firmware="ardupilot", fixed_wing=True, guided_mode=15, safe_mode=12,
    setpoint_timeout_s=3.0, stream_before_switch=False, setpoint_kind="speed_heading",
    can_take_off=False, mode_names=_PLANE_MODES,
)
PX4_MULTICOPTER = AutopilotProfile(
    name="px4-multicopter", firmware="px4", fixed_wing=False, guided_mode=px4_custom_mode(6),
    safe_mode=px4_custom_mode(4, 3), setpoint_timeout_s=1.0, stream_before_switch=True,
    setpoint_kind="body_velocity", can_take_off=True, takeoff_altitude_amsl=True,
    takeoff_modes=(px4_custom_mode(4, 2),), takeoff_done_modes=(px4_custom_mode(4, 3),),
)

PX4_FIXED_WING = AutopilotProfile(
    name="px4-fixed-wing", firmware="px4", fixed_wing=True, guided_mode=px4_custom_mode(6),
    safe_mode=px4_custom_mode(4, 3), setpoint_timeout_s=1.0, stream_before_switch=True,
    setpoint_kind="path", can_take_off=False, takeoff_altitude_amsl=True,
    airspeed_param=PX4_FW_AIRSPEED_PARAM, min_version=(1, 15),
    engage_params=(PX4_FW_AIRSPEED_PARAM, fw_path.NPFG_PERIOD_PARAM, fw_path.NPFG_DAMPING_PARAM),
    speed_slew_m_s2=PX4_FW_AIRSPEED_SLEW_M_S2,
)

_MULTIROTOR_TYPES = frozenset({
    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_TYPE_COAXIAL, mavlink.MAV_TYPE_HELICOPTER,
    mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_TYPE_OCTOROTOR, mavlink.MAV_TYPE_TRICOPTER,
    mavlink.MAV_TYPE_DODECAROTOR, mavlink.MAV_TYPE_DECAROTOR,
})
_PLANE_TYPES = frozenset({
    mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_TYPE_VTOL_DUOROTOR,
    mavlink.MAV_TYPE_VTOL_QUADROTOR, mavlink.MAV_TYPE_VTOL_TILTROTOR,
})


def is_autopilot_heartbeat(msg: MAVLinkMessage) -> bool:
    """A HEARTBEAT from a flight controller (not a GCS, camera or another companion)."""
    return (
        msg.get_type() == "HEARTBEAT"
        and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
        and msg.type not in (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER)
    )


def unplanned_speed_slew_m_s2(profile: AutopilotProfile, vehicle: VehicleLimits) -> float | None:
    """The firmware's speed slew where the mission does not plan for it (None: it does, or the
    firmware has none): the mission's ``speed_slew_m_s2`` unset, or faster than the firmware's."""
    slew = profile.speed_slew_m_s2
    declared = vehicle.speed_slew_m_s2
    if slew is None or (declared is not None and declared <= slew):
        return None
    return slew


def detect_profile(heartbeat: MAVLinkMessage) -> AutopilotProfile | None:
    """The profile for an autopilot HEARTBEAT, or None if this airframe is not supported."""
    if heartbeat.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        if heartbeat.type in _MULTIROTOR_TYPES:
            return ARDUCOPTER
        if heartbeat.type in _PLANE_TYPES:
            return ARDUPLANE
    elif heartbeat.autopilot == mavlink.MAV_AUTOPILOT_PX4:
        if heartbeat.type in _MULTIROTOR_TYPES:
            return PX4_MULTICOPTER
        if heartbeat.type == mavlink.MAV_TYPE_FIXED_WING:
            # Not PX4's VTOLs: in hover the same setpoints are multicopter positions, a point
            # tens of metres ahead to fly to, which this profile does not mean.
            return PX4_FIXED_WING
    return None


def set_mode_command(profile: AutopilotProfile, custom_mode: int) -> tuple[int, tuple[float, ...]]:
    """(command, params) of the MAV_CMD_DO_SET_MODE that selects ``custom_mode``."""
    return mavlink.MAV_CMD_DO_SET_MODE, profile.set_mode_params(custom_mode)


def takeoff_params(profile: AutopilotProfile, altitude_m: float, home_amsl_m: float | None) -> tuple[float, ...]:
    """MAV_CMD_NAV_TAKEOFF params for a climb to ``altitude_m`` above home.

    PX4 reads param7 as an altitude above mean sea level (NaN: its own default when home is
    unknown); ArduPilot as metres above home.
    """
    if profile.takeoff_altitude_amsl:
        target = math.nan if home_amsl_m is None else home_amsl_m + altitude_m
    else:
        target = altitude_m
    return (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, target)


def setpoint_messages(
    profile: AutopilotProfile,
    target_system: int,
    setpoint: Setpoint,
    *,
    time_boot_ms: int,
    heading_rad: float,
    climb_m_s: float = 0.0,
    altitude_m: float | None = None,
    fix: translate.GlobalFix | None = None,
    home_amsl_m: float | None = None,
    path_gain_1_s: float = fw_path.gain_from_params({}),
    path_lead_s: float = 0.0,
) -> list[MAVLinkMessage]:
    """The messages that command ``setpoint`` (forward speed, ENU yaw rate) on this airframe.

    Height: a multirotor's body velocity carries ``climb_m_s``; ArduPlane gets
    MAV_CMD_GUIDED_CHANGE_ALTITUDE to ``altitude_m`` above home (it climbs there itself); a
    PX4 fixed wing's path is drawn at ``home_amsl_m + altitude_m`` AMSL. The PX4 path starts
    at ``fix`` (none without one: PX4 would drop a global setpoint it cannot place either),
    ``path_lead_s`` on, with NPFG's gain ``path_gain_1_s`` (``fw_path``); its speed is
    ``airspeed_message``'s.
    """
    if profile.setpoint_kind == "body_velocity":
        body = translate.body_velocity(setpoint.speed_m_s, setpoint.yaw_rate_rad_s, climb_m_s)
        return [
            mavlink.MAVLink_set_position_target_local_ned_message(
                time_boot_ms & 0xFFFFFFFF, target_system, AUTOPILOT_COMPONENT_ID,
                mavlink.MAV_FRAME_BODY_NED, BODY_VELOCITY_YAW_RATE_MASK,
                0.0, 0.0, 0.0, body.vx_m_s, body.vy_m_s, body.vz_m_s,
                0.0, 0.0, 0.0, 0.0, body.yaw_rate_ned_rad_s,
            )
        ]
    if profile.setpoint_kind == "speed_heading":
        return _plane_commands(target_system, setpoint, heading_rad, altitude_m)
    if profile.setpoint_kind == "path":
        if fix is None:
            return []
        return [_path_message(target_system, setpoint, time_boot_ms, fix, altitude_m, home_amsl_m, path_gain_1_s,
                              path_lead_s)]
    raise ValueError(f"unknown setpoint kind {profile.setpoint_kind!r}")


def _plane_commands(target_system: int, setpoint: Setpoint, heading_rad: float,
                    altitude_m: float | None) -> list[MAVLinkMessage]:
    """ArduPlane: speed, a heading a look-ahead away with the lateral acceleration of the turn, altitude."""
    target_heading_rad = heading_rad + setpoint.yaw_rate_rad_s * PLANE_HEADING_LOOKAHEAD_S
    lateral_accel_m_s2 = max(abs(setpoint.speed_m_s * setpoint.yaw_rate_rad_s), PLANE_MIN_LATERAL_ACCEL_M_S2)
    messages = [
        _command_int(target_system, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED,
                     float(mavlink.SPEED_TYPE_AIRSPEED), setpoint.speed_m_s, 0.0),
        _command_int(target_system, mavlink.MAV_CMD_GUIDED_CHANGE_HEADING,
                     float(mavlink.HEADING_TYPE_COURSE_OVER_GROUND),
                     translate.compass_deg_from_enu_heading(target_heading_rad),
                     lateral_accel_m_s2),
    ]
    if altitude_m is not None and math.isfinite(altitude_m):
        messages.append(mavlink.MAVLink_command_int_message(
            target_system, AUTOPILOT_COMPONENT_ID, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE, 0, 0, 0.0, 0.0, PLANE_CLIMB_RATE_M_S, 0.0, 0, 0,
            float(altitude_m),
        ))
    return messages


def _path_message(target_system: int, setpoint: Setpoint, time_boot_ms: int, fix: translate.GlobalFix,
                  altitude_m: float | None, home_amsl_m: float | None, gain_1_s: float,
                  lead_s: float) -> MAVLinkMessage:
    """PX4 fixed wing: the line ``fw_path`` draws, as a position and a velocity along it."""
    target = fw_path.path_target(setpoint.speed_m_s, setpoint.yaw_rate_rad_s, fix.course_rad, gain_1_s, lead_s)
    lat_deg, lon_deg = translate.offset_lat_lon_deg(fix.lat_deg, fix.lon_deg, target.east_m, target.north_m,
                                                   fix.alt_amsl_m)
    known = altitude_m is not None and home_amsl_m is not None and math.isfinite(altitude_m)
    alt_amsl_m = home_amsl_m + altitude_m if known else fix.alt_amsl_m  # type: ignore[operator]
    v_north_m_s, v_east_m_s = translate.ned_velocity_m_s(setpoint.speed_m_s, target.bearing_rad)
    return mavlink.MAVLink_set_position_target_global_int_message(
        time_boot_ms & 0xFFFFFFFF, target_system, AUTOPILOT_COMPONENT_ID, mavlink.MAV_FRAME_GLOBAL_INT,
        PX4_FW_PATH_MASK, round(lat_deg * 1e7), round(lon_deg * 1e7), float(alt_amsl_m),
        v_north_m_s, v_east_m_s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    )


def firmware_version(flight_sw_version: int) -> tuple[int, int, int]:
    """AUTOPILOT_VERSION.flight_sw_version as (major, minor, patch): bytes 3, 2, 1 (byte 0 is the
    release type), as PX4 and ArduPilot both pack it."""
    return (flight_sw_version >> 24) & 0xFF, (flight_sw_version >> 16) & 0xFF, (flight_sw_version >> 8) & 0xFF


def airspeed_message(profile: AutopilotProfile, target_system: int, speed_m_s: float) -> MAVLinkMessage | None:
    """The PARAM_SET that makes a PX4 fixed wing fly ``speed_m_s`` (None where a setpoint carries it).

    Sent only while the agent has control: outside OFFBOARD it would change the speed the
    autopilot's own modes fly. PX4 clamps the value to FW_AIRSPD_MIN..FW_AIRSPD_MAX.
    """
    if profile.airspeed_param is None:
        return None
    return param_set_message(target_system, profile.airspeed_param, speed_m_s)


@dataclass(frozen=True, slots=True)
class _Resend:
    """When ``CommandGate`` lets a command repeat: a watched field moved by more than its
    tolerance, or ``keepalive_s`` passed (None: the gate's); never within ``min_interval_s``."""

    fields: tuple[tuple[str, float], ...]
    keepalive_s: float | None = None
    min_interval_s: float = 0.0
    compass_field: str | None = None  # compared around the circle (degrees)


class CommandGate:
    """Drops the commands that would repeat what the autopilot already has.

    ArduPlane's speed/heading commands are COMMAND_INTs, each costing a frame out and a
    COMMAND_ACK in on a busy link, ten times a second; the autopilot holds the last value
    anyway. A PX4 fixed wing's speed is a parameter, which PX4 writes to storage on change.
    A command goes out when its value changed by a tolerance (headings compared around the
    circle) or its keep-alive of autopilot time has passed since it last went out, and never
    more often than its minimum interval. Any other message passes. ``reset()`` (commanding
    stopped or resumed) makes the next command of each kind go out.
    """

    def __init__(self, keepalive_s: float = PLANE_KEEPALIVE_S) -> None:
        self.keepalive_s = keepalive_s
        self._sent: dict[int | str, tuple[tuple[float, ...], float]] = {}  # key -> (watched values, t_s)

    def reset(self) -> None:
        self._sent.clear()

    def admit(self, message: MAVLinkMessage, now_s: float) -> bool:
        """True if ``message`` should be sent now (and remembered as sent)."""
        key = _gate_key(message)
        rule = _RESEND.get(key) if key is not None else None
        if rule is None:
            return True
        watched = tuple(float(getattr(message, name)) for name, _ in rule.fields)
        last = self._sent.get(key)  # type: ignore[arg-type]
        if last is not None:
            elapsed_s = now_s - last[1]
            keepalive_s = self.keepalive_s if rule.keepalive_s is None else rule.keepalive_s
            if elapsed_s < rule.min_interval_s:
                return False
            if elapsed_s < keepalive_s and not self._moved(rule, watched, last[0]):
                return False
        self._sent[key] = (watched, now_s)  # type: ignore[index]
        return True

    @staticmethod
    def _moved(rule: _Resend, watched: tuple[float, ...], last: tuple[float, ...]) -> bool:
        for (name, tolerance), value, before in zip(rule.fields, watched, last):
            change = value - before
            if name == rule.compass_field:
                change = math.remainder(change, 360.0)
            if abs(change) > tolerance:
                return True
        return False


def _gate_key(message: MAVLinkMessage) -> int | str | None:
    kind = message.get_type()
    if kind == "COMMAND_INT":
        return int(message.command)
    if kind == "PARAM_SET":
        return param_name(message.param_id)
    return None


#: What ``CommandGate`` watches, by command id or parameter name.
_RESEND: dict[int | str, _Resend] = {
    mavlink.MAV_CMD_GUIDED_CHANGE_SPEED: _Resend((("param2", PLANE_SPEED_RESEND_M_S), ("param3", 0.0))),
    mavlink.MAV_CMD_GUIDED_CHANGE_HEADING: _Resend(
        (("param2", PLANE_HEADING_RESEND_DEG), ("param3", PLANE_LATERAL_ACCEL_RESEND_M_S2)), compass_field="param2"),
    mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE: _Resend((("z", PLANE_ALTITUDE_RESEND_M),)),
    PX4_FW_AIRSPEED_PARAM: _Resend((("param_value", PX4_FW_AIRSPEED_RESEND_M_S),),
                                   keepalive_s=PX4_FW_AIRSPEED_KEEPALIVE_S,
                                   min_interval_s=PX4_FW_AIRSPEED_MIN_INTERVAL_S),
}


def hold_setpoint(profile: AutopilotProfile, t_s: float) -> Setpoint | None:
    """What to stream while the machine has not spoken yet: stand still (multicopters only).

    A fixed-wing aircraft in GUIDED already circles its guided point; it gets nothing.
    """
    if profile.fixed_wing:
        return None
    return Setpoint(t_s=t_s, speed_m_s=0.0, yaw_rate_rad_s=0.0)


def _command_int(target_system: int, command: int, p1: float, p2: float, p3: float) -> MAVLinkMessage:
    return mavlink.MAVLink_command_int_message(
        target_system, AUTOPILOT_COMPONENT_ID, mavlink.MAV_FRAME_GLOBAL, command, 0, 0,
        p1, p2, p3, 0.0, 0, 0, math.nan,
    )
