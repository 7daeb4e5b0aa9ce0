"""Profiles picked from the HEARTBEAT, and how each spells a setpoint."""

from __future__ import annotations

import math

import pytest

from ata_companion.core.types import Setpoint
from ata_companion.link import autopilot as ap
from ata_companion.link.codec import Codec, mavlink


def heartbeat(mav_type, autopilot, custom_mode=0, src=(1, 1)):
    message = mavlink.MAVLink_heartbeat_message(mav_type, autopilot, 0, custom_mode, 4, 3)
    frame = Codec(*src).encode(message)
    return Codec().decode(frame)[0]


@pytest.mark.parametrize(("mav_type", "autopilot", "expected"), [
    (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, ap.ARDUCOPTER),
    (mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, ap.ARDUCOPTER),
    (mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, ap.ARDUPLANE),
    (mavlink.MAV_TYPE_VTOL_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, ap.ARDUPLANE),
    (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, ap.PX4_MULTICOPTER),
    (mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_PX4, None),
    (mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, None),
])
def test_profile_from_heartbeat(mav_type, autopilot, expected):
    assert ap.detect_profile(heartbeat(mav_type, autopilot)) is expected


def test_gcs_and_companion_heartbeats_are_not_autopilots():
    assert not ap.is_autopilot_heartbeat(heartbeat(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID))
    assert not ap.is_autopilot_heartbeat(heartbeat(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID))
    assert ap.is_autopilot_heartbeat(heartbeat(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4))


def test_modes():
    assert ap.ARDUCOPTER.in_guided(4) and not ap.ARDUCOPTER.in_guided(5)
    assert ap.ARDUPLANE.in_guided(15) and ap.ARDUPLANE.mode_name(12) == "LOITER"
    px4 = ap.PX4_MULTICOPTER
    assert px4.guided_mode == 6 << 16
    assert px4.in_guided((6 << 16) | (1 << 24))  # OFFBOARD whatever the sub mode
    assert not px4.in_guided(ap.px4_custom_mode(4, 3))
    assert px4.mode_name(px4.safe_mode) == "AUTO_LOITER"
    assert ap.set_mode_command(px4, px4.guided_mode) == (mavlink.MAV_CMD_DO_SET_MODE, (1.0, 6.0, 0.0))
    assert ap.set_mode_command(ap.ARDUCOPTER, 4) == (mavlink.MAV_CMD_DO_SET_MODE, (1.0, 4.0, 0.0))


@pytest.mark.parametrize("profile", [ap.ARDUCOPTER, ap.PX4_MULTICOPTER])
def test_multicopter_setpoint_is_body_velocity_and_yaw_rate(profile):
    (message,) = ap.setpoint_messages(profile, 3, Setpoint(0.0, 4.0, 0.3), time_boot_ms=1234,
                                      heading_rad=0.0, climb_m_s=0.5)
    assert message.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert (message.target_system, message.target_component) == (3, 1)
    assert message.coordinate_frame == mavlink.MAV_FRAME_BODY_NED == 8
    assert message.type_mask == 1479
    assert (message.vx, message.vy, message.vz, message.yaw_rate) == (4.0, 0.0, -0.5, -0.3)
    Codec(3).encode(message)  # packs


def test_arduplane_setpoint_is_speed_and_heading_commands():
    messages = ap.setpoint_messages(ap.ARDUPLANE, 2, Setpoint(0.0, 20.0, 0.1), time_boot_ms=0,
                                    heading_rad=0.0)
    speed, heading = messages
    assert all(m.get_type() == "COMMAND_INT" for m in messages)  # ArduPlane ignores them as COMMAND_LONG
    assert speed.command == 43000 and speed.param1 == mavlink.SPEED_TYPE_AIRSPEED and speed.param2 == 20.0
    assert heading.command == 43002
    assert heading.param2 == pytest.approx(90.0 - math.degrees(0.1 * ap.PLANE_HEADING_LOOKAHEAD_S))
    assert heading.param3 == pytest.approx(2.0)  # v * w: the centripetal acceleration of that turn


def test_hold_setpoint():
    assert ap.hold_setpoint(ap.ARDUCOPTER, 1.0) == Setpoint(1.0, 0.0, 0.0)
    assert ap.hold_setpoint(ap.ARDUPLANE, 1.0) is None


def _plane_commands(speed_m_s, yaw_rate_rad_s, heading_rad=0.0):
    return ap.setpoint_messages(ap.ARDUPLANE, 2, Setpoint(0.0, speed_m_s, yaw_rate_rad_s), time_boot_ms=0,
                                heading_rad=heading_rad)


def test_command_gate_sends_plane_commands_on_change_or_keepalive():
    gate = ap.CommandGate(keepalive_s=1.0)
    assert [gate.admit(m, 0.0) for m in _plane_commands(20.0, 0.0)] == [True, True]
    assert [gate.admit(m, 0.1) for m in _plane_commands(20.1, 0.0, math.radians(0.3))] == [False, False]
    assert [gate.admit(m, 0.2) for m in _plane_commands(20.3, 0.0, math.radians(0.6))] == [True, True]
    assert [gate.admit(m, 0.3) for m in _plane_commands(20.3, 0.1, math.radians(0.6) - 0.2)] == [False, True]
    assert [gate.admit(m, 1.25) for m in _plane_commands(20.3, 0.1, math.radians(0.6) - 0.2)] == [True, False]
    assert [gate.admit(m, 1.3) for m in _plane_commands(20.3, 0.1, math.radians(0.6) - 0.2)] == [False, True]
    gate.reset()
    assert [gate.admit(m, 1.4) for m in _plane_commands(20.3, 0.1, math.radians(0.6) - 0.2)] == [True, True]


def test_command_gate_compares_headings_around_the_circle():
    gate = ap.CommandGate()
    near_north = [m for m in _plane_commands(20.0, 0.0, math.radians(90.2)) if m.command == 43002]
    other_side = [m for m in _plane_commands(20.0, 0.0, math.radians(89.9)) if m.command == 43002]
    assert gate.admit(near_north[0], 0.0)  # compass 359.8 deg
    assert not gate.admit(other_side[0], 0.1)  # compass 0.1 deg: 0.3 deg away, not 359.7


def test_command_gate_passes_every_multicopter_setpoint():
    gate = ap.CommandGate()
    message = ap.setpoint_messages(ap.ARDUCOPTER, 2, Setpoint(0.0, 1.0, 0.0), time_boot_ms=0, heading_rad=0.0)[0]
    assert all(gate.admit(message, 0.01 * i) for i in range(5))
