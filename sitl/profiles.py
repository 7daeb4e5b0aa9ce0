"""What differs between the autopilots the simulator impersonates: mode numbers, timeouts, streams.

The numbers are the real firmwares' (ArduCopter/ArduPlane ``mode.h`` custom modes; PX4's
``px4_custom_mode.h`` main mode in bits 16-23, sub mode in bits 24-31), so a client that works
against the simulator has used the same numbers it will use in flight.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import all as mavlink

AUTOPILOTS = ("ardupilot", "px4")


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


ARDUCOPTER_MODES = {
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
    "CIRCLE": 7, "LAND": 9, "POSHOLD": 16, "BRAKE": 17,
}
ARDUPLANE_MODES = {
    "MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "FBWA": 5, "FBWB": 6, "CRUISE": 7, "AUTO": 10,
    "RTL": 11, "LOITER": 12, "TAKEOFF": 13, "GUIDED": 15,
}
PX4_MODES = {
    "MANUAL": px4_mode(1), "ALTCTL": px4_mode(2), "POSCTL": px4_mode(3),
    "TAKEOFF": px4_mode(4, 2), "HOLD": px4_mode(4, 3), "MISSION": px4_mode(4, 4),
    "RTL": px4_mode(4, 5), "LAND": px4_mode(4, 6), "ACRO": px4_mode(5), "OFFBOARD": px4_mode(6),
    "STABILIZED": px4_mode(7),
}

# What the aircraft does in a mode. "pilot" modes are stick modes: with the sticks centred a
# multirotor hovers and a fixed wing flies wings-level.
BEHAVIOUR = {
    "GUIDED": "guided", "OFFBOARD": "guided",
    "LOITER": "hold", "HOLD": "hold", "CIRCLE": "hold", "BRAKE": "hold", "POSHOLD": "hold",
    "RTL": "rtl", "LAND": "land", "TAKEOFF": "takeoff", "AUTO": "mission", "MISSION": "mission",
}


@dataclass(frozen=True, slots=True)
class Profile:
    """One autopilot firmware on one airframe type."""

    autopilot: str
    frame: str
    mav_type: int
    mav_autopilot: int
    modes: dict[str, int]
    guided_mode: str
    hold_mode: str
    air_start_mode: str
    ground_start_mode: str
    streams_unasked: bool
    setpoint_timeout_s: float
    timeout_action: str  # "stop" (stay in mode, zero velocity), "loiter" (stay, circle), "hold" (switch)
    reject_result: int  # what a refused command answers with
    param_encoding_capability: int
    flight_sw_version: int
    default_params: dict[str, tuple[float, int]] = field(default_factory=dict)

    @property
    def fixed_wing(self) -> bool:
        return self.frame == "plane"

    @property
    def mode_names(self) -> dict[int, str]:
        return {number: name for name, number in self.modes.items()}

    def behaviour(self, mode_name: str) -> str:
        return BEHAVIOUR.get(mode_name, "pilot")


_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
_INT32 = mavlink.MAV_PARAM_TYPE_INT32
_INT8 = mavlink.MAV_PARAM_TYPE_INT8


def make_profile(autopilot: str, frame: str) -> Profile:
    if autopilot not in AUTOPILOTS:
        raise ValueError(f"autopilot must be one of {AUTOPILOTS}, got {autopilot!r}")
    if frame not in ("plane", "copter"):
        raise ValueError(f"frame must be plane or copter, got {frame!r}")
    plane = frame == "plane"
    mav_type = mavlink.MAV_TYPE_FIXED_WING if plane else mavlink.MAV_TYPE_QUADROTOR
    if autopilot == "ardupilot":
        params = {
            "SYSID_THISMAV": (1.0, _INT8),
            "SYSID_MYGCS": (255.0, _INT8),
            "DISARM_DELAY": (10.0, _INT8),
            "WP_LOITER_RAD": (60.0, _INT32),
            "GUID_TIMEOUT": (3.0, _REAL32),
            "TKOFF_ALT": (50.0, _INT32),
            "AIRSPEED_CRUISE": (18.0, _REAL32),
            "FRAME_CLASS": (1.0, _INT8),
            "WPNAV_SPEED_UP": (250.0, _REAL32),
            "SR0_POSITION": (0.0, _INT8),
            "SR1_POSITION": (0.0, _INT8),
        }
        if plane:
            for key in ("DISARM_DELAY", "FRAME_CLASS", "WPNAV_SPEED_UP"):
                params.pop(key)
        else:
            for key in ("WP_LOITER_RAD", "GUID_TIMEOUT", "TKOFF_ALT", "AIRSPEED_CRUISE"):
                params.pop(key)
        return Profile(
            autopilot="ardupilot",
            frame=frame,
            mav_type=mav_type,
            mav_autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            modes=ARDUPLANE_MODES if plane else ARDUCOPTER_MODES,
            guided_mode="GUIDED",
            hold_mode="LOITER",
            air_start_mode="LOITER",
            ground_start_mode="MANUAL" if plane else "STABILIZE",
            streams_unasked=False,
            setpoint_timeout_s=3.0,
            timeout_action="loiter" if plane else "stop",
            reject_result=mavlink.MAV_RESULT_FAILED,
            param_encoding_capability=mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
            flight_sw_version=(4 << 24) | (5 << 16) | (7 << 8) | 255,
            default_params=params,
        )
    params = {
        "MAV_SYS_ID": (1.0, _INT32),
        "SYS_AUTOSTART": (4001.0 if not plane else 4003.0, _INT32),
        "COM_OF_LOSS_T": (1.0, _REAL32),
        "COM_DISARM_PRFLT": (10.0, _REAL32),
        "MIS_TAKEOFF_ALT": (2.5 if not plane else 40.0, _REAL32),
        "NAV_LOITER_RAD": (80.0, _REAL32),
        "MPC_XY_VEL_MAX": (12.0, _REAL32),
        "FW_AIRSPD_TRIM": (18.0, _REAL32),
    }
    return Profile(
        autopilot="px4",
        frame=frame,
        mav_type=mav_type,
        mav_autopilot=mavlink.MAV_AUTOPILOT_PX4,
        modes=PX4_MODES,
        guided_mode="OFFBOARD",
        hold_mode="HOLD",
        air_start_mode="HOLD",
        ground_start_mode="HOLD",
        streams_unasked=True,
        setpoint_timeout_s=1.0,
        timeout_action="hold",
        reject_result=mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
        param_encoding_capability=mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
        flight_sw_version=(1 << 24) | (14 << 16) | (3 << 8) | 255,
        default_params=params,
    )
