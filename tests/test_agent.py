"""The agent against the simulator's autopilots over memory links: every timing is autopilot time."""

from __future__ import annotations

import asyncio
import logging
import math
from collections import Counter

import pytest
from shapely.geometry import Point, Polygon

from ata_companion.agent import AgentConfig
from ata_companion.core.types import Setpoint
from ata_companion.errors import LinkError
from ata_companion.link.autopilot import ARDUCOPTER, ARDUPLANE, PX4_FIXED_WING, PX4_MULTICOPTER
from ata_companion.link.codec import Codec, mavlink
from ata_companion.link.translate import LocalFrame
from ata_companion.mission import load_mission, parse_mission
from tests.harness import AgentHarness, FleetHarness, ScriptedMachine
from tests.missions import COPTERS, MONTEREY, small_plane_mission_document

SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
SET_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL


@pytest.fixture(scope="module")
def mission():
    return load_mission(COPTERS)


@pytest.fixture(scope="module")
def plane_mission():
    return load_mission(MONTEREY)


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 60))


async def to_the_end(h: AgentHarness):
    """Start the agent, trigger it once it waits for one, fly until it returns; its result."""
    h.start()
    await h.until_event("waiting_trigger")
    h.send_trigger(1.0)
    await h.until(lambda: h.task.done())
    return h.task.result()


async def engaged(h: AgentHarness, start_in_s: float = 1.0) -> None:
    """Start the agent, trigger it once it waits for one, fly until it has control."""
    h.start()
    await h.until_event("waiting_trigger")
    h.send_trigger(start_in_s)
    await h.until_event("engaged")


def test_full_run_reports_phases_and_assignment(mission):
    async def go():
        h = AgentHarness(mission, config=AgentConfig(exit_when_done=True))
        h.start()
        await h.fly(1.0)
        h.send_trigger(2.0)  # before GPS time: judged once the autopilot has it
        await h.until(lambda: h.task.done())
        return h, h.task.result()

    h, result = run(go())
    assert result.outcome == "assigned" and result.subtask_id == "perimeter_watch"
    assert result.exit_code == 0
    names = h.events.names()
    assert names.index("trigger") < names.index("engaged") < names.index("assigned")
    assert h.events.values("phase", "new") == ["transit", "on_station"]
    assigned = h.events.of("assigned")[0]
    assert assigned["subtask_id"] == "perimeter_watch" and assigned["time_s"] > 1.7e9
    assert assigned["t_s"] == pytest.approx(assigned["time_s"] - h.agent.trigger.t0_gps_s, abs=1e-3)
    assert h.events.vehicles() == {1}
    # Handed back to LOITER on exit, not left in GUIDED.
    assert h.vehicle.mode_name == "LOITER" and h.vehicle.custom_mode == ARDUCOPTER.safe_mode
    assert h.events.names()[-2:] == ["handed_back", "stopped"]


def test_identity_is_the_aircraft_system_id_and_component_191(mission):
    async def go():
        h = AgentHarness(mission, system_id=7)
        h.start()
        await h.fly(3.0)
        await h.finish()
        return h

    h = run(go())
    beats = h.sent.of("HEARTBEAT")
    assert beats, "the companion sent no HEARTBEAT"
    for beat in beats:
        assert beat.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
        assert beat.get_srcSystem() == 7 and beat.get_srcComponent() == 191
    assert {m.target_system for m in h.sent.commands()} == {7}


def test_configured_system_id_ignores_other_autopilots(mission):
    async def go():
        h = AgentHarness(mission, config=AgentConfig(system_id=3), system_id=4)
        h.start()
        await h.fly(2.0)
        await h.finish()
        return h

    h = run(go())
    assert h.agent.view.profile is None
    assert {m.get_srcSystem() for m in h.sent.of("HEARTBEAT")} == {3}
    assert not h.sent.commands() and not h.sent.setpoints()


def test_asks_for_streams_and_waits_for_gps_time(mission):
    """ArduPilot streams nothing until asked, and SYSTEM_TIME is 0 before GPS time."""
    async def go():
        h = AgentHarness(mission, gps_time_delay_s=5.0)
        h.start()
        await h.fly(1.0)
        asked = h.sent.commands(SET_INTERVAL)
        assert {int(m.param1) for m in asked} >= {mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                                                    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME}
        gps_times_us = [m.time_unix_usec for m in h.heard.of("SYSTEM_TIME")]
        assert gps_times_us and set(gps_times_us) == {0}  # streaming as asked, no GPS time yet
        h.send_trigger(10.0)  # before the autopilot has GPS time: held, not judged
        await h.fly(2.0)
        assert not h.agent.view.time.ready and h.agent.machine is None
        await h.until(lambda: h.agent.view.time.ready)
        assert h.now_s >= h.vehicle.timing.gps_time_ready_s
        await h.fly(0.5)
        assert h.agent.machine is not None and h.agent.trigger.trigger_id == 7
        await h.finish()

    run(go())


def test_guided_refused_until_the_estimator_is_ready_is_retried(mission):
    async def go():
        h = AgentHarness(mission, estimator_delay_s=6.0)  # GPS time first, then a wait
        await engaged(h)
        await h.finish()
        return h

    h = run(go())
    set_modes = h.sent.commands(SET_MODE)
    assert len(set_modes) >= 4
    assert [m.confirmation for m in set_modes[:4]] == [0, 1, 2, 3]
    guided_acks = [m.result for m in h.heard.of("COMMAND_ACK") if m.command == SET_MODE]
    assert guided_acks[0] == mavlink.MAV_RESULT_FAILED and mavlink.MAV_RESULT_ACCEPTED in guided_acks
    refusals = [m.text for m in h.heard.of("STATUSTEXT") if "requires position" in m.text]
    assert len(refusals) == guided_acks.index(mavlink.MAV_RESULT_ACCEPTED)


@pytest.mark.parametrize("burst", [1, 4, 8])
def test_setpoints_paced_in_autopilot_time_at_speed_up(mission, burst):
    """However bunched the telemetry arrives (speed-up), setpoints keep the autopilot-time rate."""
    async def go():
        h = AgentHarness(mission, config=AgentConfig(setpoint_rate_hz=10.0))
        await engaged(h)
        start = len(h.sent.times_s("SET_POSITION_TARGET_LOCAL_NED"))
        await h.fly(20.0, burst=burst)
        times = h.sent.times_s("SET_POSITION_TARGET_LOCAL_NED")[start:]
        await h.finish()
        return h, times

    h, times = run(go())
    assert 190 <= len(times) <= 201  # 10 Hz over 20 s of autopilot time
    assert h.timeouts == 0
    gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
    assert max(gaps) <= ARDUCOPTER.setpoint_timeout_s / 3


def test_setpoint_rate_is_configurable(mission):
    async def go():
        h = AgentHarness(mission, config=AgentConfig(setpoint_rate_hz=25.0), tick_hz=50.0)
        await engaged(h)
        start = len(h.sent.times_s("SET_POSITION_TARGET_LOCAL_NED"))
        await h.fly(4.0)
        count = len(h.sent.times_s("SET_POSITION_TARGET_LOCAL_NED")[start:])
        await h.finish()
        return count

    assert 95 <= run(go()) <= 101


def test_setpoint_is_body_velocity_with_yaw_rate(mission):
    async def go():
        h = AgentHarness(mission)
        await engaged(h)
        await h.fly(1.0)
        state = h.true_state()
        await h.finish()
        return h, state

    h, state = run(go())
    message = h.sent.of("SET_POSITION_TARGET_LOCAL_NED")[-1]
    assert message.coordinate_frame == mavlink.MAV_FRAME_BODY_NED and message.type_mask == 1479
    assert message.vx == pytest.approx(mission.spec.vehicle.cruise_speed_m_s)
    assert message.yaw_rate == pytest.approx(-0.05)  # ENU counter-clockwise = NED negative
    # ... and the emulated ArduCopter flies it.
    assert state["speed_m_s"] == pytest.approx(mission.spec.vehicle.cruise_speed_m_s)
    assert state["yaw_rate_rad_s"] == pytest.approx(0.05)


def test_pilot_override_stops_commanding_at_once_and_is_not_fought(mission):
    async def go():
        h = AgentHarness(mission)
        await engaged(h)
        await h.fly(2.0)
        h.pilot_set_mode("LOITER")
        flipped_at = len(h.sent.setpoints())
        await h.until_event("released")  # on the first HEARTBEAT that says LOITER
        count, commands = len(h.sent.setpoints()), len(h.sent.commands())
        await h.fly(10.0)
        sent_while_released = len(h.sent.setpoints()) - count
        mode_commands = [m for m in h.sent.commands()[commands:] if m.command == SET_MODE]
        h.pilot_set_mode("GUIDED")  # and hands back GUIDED
        await h.until_event("resumed")
        resumed_from = len(h.sent.setpoints())
        await h.fly(2.0)
        resumed = len(h.sent.setpoints()) - resumed_from
        result = await h.finish()
        return h, count - flipped_at, sent_while_released, mode_commands, resumed, result

    h, before_report, sent_while_released, mode_commands, resumed, result = run(go())
    assert before_report <= 11  # at most one HEARTBEAT period of setpoints before the report
    assert sent_while_released == 0 and not mode_commands
    assert h.events.values("released", "mode")[0] == "LOITER"
    assert resumed >= 15
    assert result.outcome in ("assigned", "stopped")


def test_lost_autopilot_link_stops_setpoints_and_lets_the_autopilot_fail_safe(mission):
    async def go():
        h = AgentHarness(mission, config=AgentConfig(link_timeout_wall_s=0.2))
        await engaged(h)
        await h.fly(1.0)
        h.cut_link()  # the companion hears nothing any more
        sent = len(h.sent.setpoints())
        await h.fly(1.0)
        await h.events.wait("link_lost")  # the agent's watchdog runs on the wall clock
        await h.fly(4.0)
        assert len(h.sent.setpoints()) - sent <= 1
        assert h.timeouts == 1  # GUID_TIMEOUT did its job
        assert h.true_state()["speed_m_s"] == 0.0 and h.vehicle.mode_name == "GUIDED"
        h.restore_link()
        await h.until_event("link_restored")
        sent = len(h.sent.setpoints())
        await h.fly(2.0)
        assert len(h.sent.setpoints()) - sent >= 15
        await h.finish()

    run(go())


def test_stale_fix_is_not_fed_to_the_machine(mission):
    async def go():
        h = AgentHarness(mission)
        h.start()
        await h.until_event("waiting_trigger")
        await h.until_localised()  # before, the autopilot has no position to give
        h.send_trigger(5.0)
        await h.until(lambda: h.agent.machine is not None)
        await h.fly(1.0)
        machine = h.agent.machine
        assert len(machine.states) > 5
        h.degrade_fix(mavlink.GPS_FIX_TYPE_NO_FIX)
        await h.fly(2.0)
        lost = len(machine.states)
        await h.fly(2.0)
        assert len(machine.states) == lost  # nothing fed while the fix is degraded
        h.degrade_fix(None)
        await h.fly(1.0)
        assert len(machine.states) > lost
        await h.finish()

    run(go())


def test_own_state_and_radar_reach_the_machine_in_gps_time(mission):
    neighbours_m = [[-15.0, -15.0], [15.0, -15.0], [15.0, 15.0], [-15.0, 15.0]]  # all within radar range

    async def go():
        h = AgentHarness(mission, vehicles=3, simulation={"scatter": {"enu_m": neighbours_m}})
        h.start()
        await h.until_event("waiting_trigger")
        await h.until_localised()
        h.send_trigger(10.0)
        await h.fly(2.0)
        machine = h.agent.machine
        states = [h.server.true_state(k) for k in (1, 2, 3)]
        gps_s = h.gps_s
        await h.finish()
        return machine, states, gps_s

    machine, (own, *others), gps_s = run(go())
    state = machine.states[-1]  # hovering in LOITER: the true state has not moved since
    assert state.x_m == pytest.approx(own["x_m"], abs=0.05) and state.y_m == pytest.approx(own["y_m"], abs=0.05)
    assert math.remainder(state.heading_rad - own["heading_rad"], math.tau) == pytest.approx(0.0, abs=0.01)
    assert abs(state.t_s - gps_s) < 1.0
    scan = machine.scans[-1]
    seen = sorted((c.dx_m, c.dy_m) for c in scan.contacts)
    expected = sorted((o["x_m"] - own["x_m"], o["y_m"] - own["y_m"]) for o in others)
    assert seen == [pytest.approx(e, abs=1e-3) for e in expected]
    assert abs(scan.t_s - gps_s) < 1.0


def test_no_fix_reaches_the_machine_before_the_autopilot_has_a_position(mission):
    """ArduPilot sends GLOBAL_POSITION_INT with lat = lon = 0 until its estimator has a position
    (GPS_RAW_INT may already say 3D): that is no fix, not a position 1,000 km away."""
    async def go():
        h = AgentHarness(mission, estimator_delay_s=8.0)  # GPS time at ~3 s, a position at ~8 s
        h.start()
        await h.until_event("waiting_trigger")
        h.send_trigger(10.0)
        await h.until(lambda: h.agent.machine is not None)
        await h.fly(1.0)
        assert not h.vehicle.estimator_ready(h.now_s)
        states = list(h.agent.machine.states)
        true = h.true_state()
        await h.finish()
        return states, true

    states, true = run(go())
    assert all(abs(s.x_m - true["x_m"]) < 100.0 and abs(s.y_m - true["y_m"]) < 100.0 for s in states)


def test_malformed_packets_do_not_crash_the_agent(mission):
    async def go():
        h = AgentHarness(mission)
        h.start()
        await h.fly(1.0)
        for junk in (b"\xfd\x09\x00\x00", b"\x00" * 300, b"\xfe\xff" + bytes(range(200)), bytes(600)):
            h.link_agent.inject(junk)
            h.radar_agent.inject(junk)
        await h.until_event("waiting_trigger")
        h.send_trigger(1.0)
        await h.until_event("engaged")
        assert not h.task.done()
        await h.finish()

    run(go())


def test_ctrl_c_hands_px4_back_to_hold(mission):
    async def go():
        h = AgentHarness(mission, autopilot="px4")
        await engaged(h)
        await h.fly(2.0)
        assert h.vehicle.mode_name == "OFFBOARD"
        result = await h.finish()
        return h, result

    h, result = run(go())
    assert result.outcome == "stopped" and result.exit_code == 0
    assert h.vehicle.mode_name == "HOLD" and h.vehicle.custom_mode == PX4_MULTICOPTER.safe_mode
    assert h.events.values("handed_back", "mode")[0] == "AUTO_LOITER"


def test_px4_streams_setpoints_before_asking_for_offboard(mission):
    async def go():
        h = AgentHarness(mission, autopilot="px4")
        h.start()
        await h.until_localised()  # PX4 sends no position, so no setpoint can go out, before
        await h.until_event("waiting_trigger")
        h.send_trigger(1.0)
        await h.until_event("engaged")
        await h.fly(3.0)
        await h.finish()
        return h

    h = run(go())
    offboard = [(t, m) for t, m in h.sent.timed("COMMAND_LONG") if m.command == SET_MODE and int(m.param2) == 6]
    assert offboard
    streamed = [t for t in h.sent.times_s("SET_POSITION_TARGET_LOCAL_NED") if t <= offboard[0][0]]
    assert len(streamed) >= 5  # a stream (PX4 wants > 2 Hz), not one setpoint, before the switch
    # PX4 refuses OFFBOARD without a fresh stream; it never had a reason to here.
    assert not [m for m in h.heard.of("STATUSTEXT") if "Offboard is currently not available" in m.text]
    assert h.timeouts == 0


def test_arduplane_flies_with_guided_speed_and_heading_commands(plane_mission):
    async def go():
        h = AgentHarness(plane_mission)
        await engaged(h)
        await h.fly(3.0)
        await h.finish()
        return h

    h = run(go())
    commands = [m for _, m in h.sent.setpoints() if m.get_type() == "COMMAND_INT"]
    kinds = {m.command for m in commands}
    assert kinds == {mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, mavlink.MAV_CMD_GUIDED_CHANGE_HEADING,
                     mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE}
    # Height from the mission's altitude plan: the scripted machine is in transit, so its layer.
    layer_m = plane_mission.spec.altitude.target_m(1, "transit")
    assert {m.z for m in commands if m.command == mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE} == {layer_m}
    acks = [m.result for m in h.heard.of("COMMAND_ACK") if m.command in kinds]
    assert acks and set(acks) == {mavlink.MAV_RESULT_ACCEPTED}  # taken, in GUIDED
    assert not h.sent.of("SET_POSITION_TARGET_LOCAL_NED")
    assert h.vehicle.mode_name == "LOITER" and h.vehicle.custom_mode == ARDUPLANE.safe_mode


def test_copter_on_the_ground_arms_and_takes_off_to_its_layer(mission):
    async def go():
        h = AgentHarness(mission, config=AgentConfig(altitude_m=23.0), start="ground")
        await engaged(h)
        altitude_m = h.vehicle.alt_m
        await h.finish()
        return h, altitude_m

    h, altitude_m = run(go())
    commands = [m.command for m in h.sent.commands() if m.command != SET_INTERVAL]
    steps = [c for k, c in enumerate(commands) if k == 0 or c != commands[k - 1]]  # retries folded
    assert steps[:3] == [SET_MODE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF]
    takeoff = h.sent.commands(mavlink.MAV_CMD_NAV_TAKEOFF)[0]
    assert takeoff.param7 == 23.0
    assert altitude_m >= 0.9 * 23.0


def test_grounded_without_an_altitude_fails_clearly(mission):
    async def go():
        h = AgentHarness(mission, start="ground")
        return h, await to_the_end(h)

    h, result = run(go())
    assert result.outcome == "failed" and "altitude" in result.reason
    assert h.events.of("failed")
    assert not h.vehicle.armed


def test_failed_allocation_is_the_final_event(mission):
    class Failing(ScriptedMachine):
        fail_reason = "no admissible curve"

    async def go():
        h = AgentHarness(mission, config=AgentConfig(exit_when_done=True), machine_factory=Failing)
        return h, await to_the_end(h)

    h, result = run(go())
    assert result.outcome == "failed" and result.exit_code == 1
    assert h.events.values("failed", "reason")[-1] == "no admissible curve"


def test_position_is_asked_at_the_setpoint_rate_and_time_at_1_hz(mission):
    """Decoding is most of the agent's CPU: one fix per control tick, nothing nobody reads."""
    async def go():
        h = AgentHarness(mission, config=AgentConfig(setpoint_rate_hz=10.0))
        h.start()
        await h.fly(1.0)
        await h.finish()
        return h

    h = run(go())
    asked = {int(m.param1): 1e6 / m.param2 for m in h.sent.commands(SET_INTERVAL)}
    assert asked[mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == pytest.approx(10.0)
    assert asked[mavlink.MAVLINK_MSG_ID_SYSTEM_TIME] == pytest.approx(1.0)
    assert set(asked) == {mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_ATTITUDE,
                          mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
                          mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE}


def test_arduplane_commands_repeat_only_on_change_or_as_keepalive(plane_mission):
    """A steady setpoint is re-sent once per second of autopilot time, far inside GUID_TIMEOUT."""
    class Steady(ScriptedMachine):
        def step(self, now_s):
            return [o if o.__class__.__name__ != "Setpoint" else o.__class__(now_s, 15.0, 0.0)
                    for o in super().step(now_s)]

    async def go():
        h = AgentHarness(plane_mission, machine_factory=Steady)
        await engaged(h)
        await h.fly(2.0)  # the first heading command ends the loiter; from then on it flies straight
        start = len(h.sent.messages)
        await h.fly(10.0)
        sent = [(t, m) for t, m in h.sent.messages[start:] if m.get_type() == "COMMAND_INT"]
        await h.finish()
        return h, sent

    h, sent = run(go())
    for command in (mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, mavlink.MAV_CMD_GUIDED_CHANGE_HEADING):
        times_s = [t for t, m in sent if m.command == command]
        assert 9 <= len(times_s) <= 12  # not 100: the value holds, so once a second
        gaps_s = [b - a for a, b in zip(times_s, times_s[1:], strict=False)]
        assert max(gaps_s) <= ARDUPLANE.setpoint_timeout_s / 2
    assert h.agent.setpoints_sent >= 95  # every tick still commanded what it had to
    assert h.timeouts == 0


class _FastTurn(ScriptedMachine):
    """Asks for 24 m/s (the plane's trim is 18) and a 0.1 rad/s left turn, for a minute."""

    assign_after_s = 60.0

    def step(self, now_s):
        return [Setpoint(now_s, 24.0, 0.1) if isinstance(o, Setpoint) else o for o in super().step(now_s)]


def _param_sets(h, name="FW_AIRSPD_TRIM"):
    return [(t, m.param_value) for t, m in h.sent.timed("PARAM_SET") if m.param_id == name]


def test_px4_fixed_wing_flies_offboard_paths_at_the_trim_airspeed_it_sets(plane_mission):
    async def go():
        h = AgentHarness(plane_mission, autopilot="px4", machine_factory=_FastTurn)
        await engaged(h)
        assert h.vehicle.mode_name == "OFFBOARD"
        await h.fly(12.0)  # 18 -> 24 m/s at PX4's 1 m/s^2 takes 6 s
        before = h.true_state()
        await h.fly(5.0)
        after = h.true_state()
        trim_in_flight_m_s = h.vehicle.params["FW_AIRSPD_TRIM"][0]
        await h.finish()
        return h, before, after, trim_in_flight_m_s

    h, before, after, trim_in_flight_m_s = run(go())
    assert h.events.values("identified", "profile") == [PX4_FIXED_WING.name]
    offboard_at_s = min(t for t, m in h.sent.timed("COMMAND_LONG") if m.command == SET_MODE and int(m.param2) == 6)
    paths = h.sent.timed("SET_POSITION_TARGET_GLOBAL_INT")
    assert len([t for t, _ in paths if t <= offboard_at_s]) >= 5  # a stream before the switch, as PX4 wants
    assert not h.sent.of("SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET", "COMMAND_INT")
    layer_m = plane_mission.spec.altitude.target_m(1, "transit")
    home_amsl_m = h.vehicle.home.alt_msl_m
    assert {(m.coordinate_frame, m.type_mask, round(m.alt - home_amsl_m, 3)) for _, m in paths} == {(5, 3520, layer_m)}
    # The speed: FW_AIRSPD_TRIM, read first, written only in OFFBOARD, put back on the way out.
    reads = [m.param_id for m in h.sent.of("PARAM_REQUEST_READ")]
    assert reads[:3] == ["FW_AIRSPD_TRIM", "NPFG_PERIOD", "NPFG_DAMPING"]
    sets = _param_sets(h)
    assert sets[0][0] >= offboard_at_s and {v for _, v in sets[:-1]} == {24.0}
    assert trim_in_flight_m_s == 24.0
    assert sets[-1][1] == 18.0 and h.vehicle.params["FW_AIRSPD_TRIM"][0] == 18.0
    assert len(sets) <= 2 + 17 / 1.0 + 1  # one write, keep-alives every second, the restore: not one per tick
    # What it flew: the commanded speed, and the commanded turn within a few per cent.
    assert after["speed_m_s"] == pytest.approx(24.0)
    turned_rad = math.remainder(after["heading_rad"] - before["heading_rad"], 2.0 * math.pi)
    assert turned_rad / (after["t_s"] - before["t_s"]) == pytest.approx(0.1, rel=0.03)
    assert abs(h.vehicle.alt_m - layer_m) < 1.0
    assert h.vehicle.mode_name == "HOLD" and h.events.values("handed_back", "mode") == ["AUTO_LOITER"]
    assert h.timeouts == 0


class _Accelerating(ScriptedMachine):
    """Asks for 1 m/s more every 0.3 s from t0 + 3 s: 18, 19, ... 22 m/s."""

    assign_after_s = 30.0

    def speed_m_s(self, now_s):
        return 18.0 + min(4, max(0, int((now_s - self.t0_s - 3.0) / 0.3) + 1)) if now_s >= self.t0_s + 3.0 else 18.0

    def step(self, now_s):
        return [Setpoint(now_s, self.speed_m_s(now_s), 0.0) if isinstance(o, Setpoint) else o for o in super().step(now_s)]


def test_px4_fixed_wing_speed_changes_reach_the_trim_airspeed_at_once(plane_mission):
    """The spacing law cannot wait: each new speed is in FW_AIRSPD_TRIM within one setpoint
    period (holding values for a second spoilt the formation's equal spacing)."""
    async def go():
        h = AgentHarness(plane_mission, autopilot="px4", machine_factory=_Accelerating)
        await engaged(h)
        await h.fly(8.0)
        await h.finish()
        return h

    h = run(go())
    sets = [(t, m.param_value) for t, m in h.sent.timed("PARAM_SET")]
    first_at = {}
    for t, value in sets:
        first_at.setdefault(value, t)
    assert [v for v in (19.0, 20.0, 21.0, 22.0) if v in first_at] == [19.0, 20.0, 21.0, 22.0]
    steps = [first_at[v] for v in (19.0, 20.0, 21.0, 22.0)]
    assert [b - a for a, b in zip(steps, steps[1:])] == [pytest.approx(0.3, abs=0.11)] * 3


def test_px4_fixed_wing_released_by_the_pilot_gets_its_trim_airspeed_back_at_once(plane_mission):
    async def go():
        h = AgentHarness(plane_mission, autopilot="px4", machine_factory=_FastTurn)
        await engaged(h)
        await h.fly(3.0)
        assert h.vehicle.params["FW_AIRSPD_TRIM"][0] == 24.0
        h.pilot_set_mode("HOLD")
        await h.until_event("released")
        await h.fly(1.0)
        trim_m_s = h.vehicle.params["FW_AIRSPD_TRIM"][0]
        count = len(h.sent.setpoints())
        await h.fly(3.0)
        sent_while_released = len(h.sent.setpoints()) - count
        await h.finish()
        return h, trim_m_s, sent_while_released

    h, trim_m_s, sent_while_released = run(go())
    assert trim_m_s == 18.0  # the HOLD the pilot chose flies the operator's trim, not the spacing law's
    assert sent_while_released == 0
    assert h.vehicle.mode_name == "HOLD"


@pytest.mark.slow
def test_a_small_px4_plane_fleet_allocates_on_offboard_paths_inside_the_area():
    """Four PX4 fixed wings, each with its own agent and the real machine, in one simulated world:
    the fleet splits 2/2 flying only global path setpoints, every one of them inside the mission
    area, at trim airspeeds each agent sets and puts back before it hands its aircraft back."""
    mission = parse_mission(small_plane_mission_document())
    frame = LocalFrame(mission.origin.lat_deg, mission.origin.lon_deg, mission.origin.alt_m)
    area = Polygon(mission.spec.area_m)

    async def go():
        h = FleetHarness(mission, 4, autopilot="px4")
        h.start()
        await h.until_all("waiting_trigger")
        h.send_trigger(5.0)
        t0_s = h.now_s + 5.0
        await h.until(lambda: h.done, seconds=900.0)
        return h, t0_s

    h, t0_s = asyncio.run(asyncio.wait_for(go(), 300))
    results = [task.result() for task in h.tasks]
    assert [r.outcome for r in results] == ["assigned"] * 4
    assert Counter(r.subtask_id for r in results) == {"east": 2, "west": 2}
    for k in range(h.n):
        events, sent, vehicle = h.events[k], h.sent[k], h.server.vehicles[k]
        assert events.values("identified", "profile") == [PX4_FIXED_WING.name]
        assert "released" not in events.names()  # OFFBOARD held all the way: no failsafe took over
        assert [abs(n - 4.0) < 0.05 for n in events.values("decision", "n_estimate_raw")] == [True]  # equal spacing
        assert not sent.of("SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET", "COMMAND_INT")
        paths = sent.timed("SET_POSITION_TARGET_GLOBAL_INT")
        assert len(paths) > 1000 and {(m.coordinate_frame, m.type_mask) for _, m in paths} == {(5, 3520)}
        # Every position sent is where the aircraft was (the line through it): never a place beyond
        # it, so outside the area only while the aircraft itself was (its first turn back from HOLD).
        where = {round(t, 6): (x, y) for t, x, y in h.track[k]}
        for t_s, m in paths:
            east_m, north_m, _ = frame.to_enu_m(m.lat_int * 1e-7, m.lon_int * 1e-7, 0.0)
            x_m, y_m = where[round(t_s, 6)]
            assert math.hypot(east_m - x_m, north_m - y_m) < 4.0
            point, aircraft = Point(east_m, north_m), Point(x_m, y_m)
            assert area.contains(point) or area.exterior.distance(point) < area.exterior.distance(aircraft) + 4.0
            if t_s > t0_s + 60.0:  # after the first minute, inside
                assert area.contains(point)
        offboard_at_s = min(t for t, m in sent.timed("COMMAND_LONG") if m.command == SET_MODE and int(m.param2) == 6)
        sets = sent.timed("PARAM_SET")
        assert {m.param_id for _, m in sets} == {"FW_AIRSPD_TRIM"} and sets[0][0] >= offboard_at_s
        speeds = [m.param_value for _, m in sets[:-1]]
        assert len(set(speeds)) > 3  # the spacing law's speeds, not one
        limits = mission.spec.vehicle
        assert limits.min_speed_m_s <= min(speeds) and max(speeds) <= limits.max_speed_m_s
        assert sets[-1][1].param_value == 13.0 == vehicle.params["FW_AIRSPD_TRIM"][0]  # the original, put back
        assert vehicle.mode_name == "HOLD"


def test_px4_fixed_wing_before_1_15_is_not_engaged(plane_mission):
    """PX4 1.14 has no offboard path following on a fixed wing: the agent reads AUTOPILOT_VERSION
    and hands back untouched (no parameter read or written, never OFFBOARD)."""
    async def go():
        h = AgentHarness(plane_mission, autopilot="px4")
        h.vehicle.FLIGHT_SW_VERSION = (1 << 24) | (14 << 16) | (3 << 8) | 255  # 1.14.3 official
        return h, await to_the_end(h)

    h, result = run(go())
    assert result.outcome == "failed" and "1.14.3 is too old" in result.reason and "1.15" in result.reason
    assert h.sent.commands(mavlink.MAV_CMD_REQUEST_MESSAGE)
    assert not h.sent.of("PARAM_SET", "PARAM_REQUEST_READ")
    assert not [m for m in h.sent.commands(SET_MODE) if int(m.param2) == 6]
    assert h.vehicle.mode_name == "HOLD"


def test_px4_fixed_wing_is_not_engaged_without_a_trim_airspeed_to_put_back(plane_mission):
    async def go():
        h = AgentHarness(plane_mission, autopilot="px4")
        read = h.agent.conn.param

        async def no_trim(target, name, value=None, **kwargs):
            if name == "FW_AIRSPD_TRIM":
                raise LinkError("parameter FW_AIRSPD_TRIM not answered after 5 tries")
            return await read(target, name, value, **kwargs)

        h.agent.conn.param = no_trim
        return h, await to_the_end(h)

    h, result = run(go())
    assert result.outcome == "failed" and "FW_AIRSPD_TRIM" in result.reason
    assert h.vehicle.mode_name == "HOLD" and not h.sent.of("PARAM_SET")
    assert not [m for m in h.sent.commands(SET_MODE) if int(m.param2) == 6]  # never asked for OFFBOARD
def test_a_lost_stream_request_is_asked_again_on_the_autopilots_clock(mission):
    """One lost SET_MESSAGE_INTERVAL for SYSTEM_TIME must not leave the agent without GPS time."""
    decoder = Codec(0)
    dropped: list[int] = []

    def first_time_request(data: bytes) -> bool:
        for message in decoder.decode(data, datagram=True):
            if (message.get_type() == "COMMAND_LONG" and message.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
                    and int(message.param1) == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME and not dropped):
                dropped.append(1)
                return True
        return False

    async def go():
        h = AgentHarness(mission)
        h.lose_sent(first_time_request)
        h.start()
        await h.until_event("waiting_trigger", seconds=20.0)
        await h.finish()
        return h

    h = run(go())
    assert dropped == [1]
    requests = [m for m in h.sent.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
                if int(m.param1) == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME]
    assert len(requests) >= 2 and h.heard.of("SYSTEM_TIME")


@pytest.mark.parametrize(("declared", "warned"), [(None, True), (1.0, False)])
def test_a_px4_fixed_wing_on_a_mission_without_its_speed_slew_is_told_to_the_operator(plane_mission, caplog, declared, warned):
    """PX4 slews its airspeed setpoint at 1 m/s^2; the polish gain comes from the mission (the
    same on every aircraft), so an agent that finds PX4 under a mission that does not say so warns."""
    from ata_companion.commands.common import with_document_value

    mission = plane_mission if declared is None else with_document_value(plane_mission, "vehicle", "speed_slew_m_s2", declared)

    async def go():
        h = AgentHarness(mission, autopilot="px4")
        h.start()
        await h.until_event("identified")
        await h.finish()

    with caplog.at_level(logging.WARNING, logger="ata_companion.agent"):
        run(go())
    said = [r.getMessage() for r in caplog.records if "speed_slew_m_s2" in r.getMessage()]
    assert bool(said) == warned, said
    if warned:
        assert "px4-fixed-wing" in said[0] and "speed_slew_m_s2: 1" in said[0]


def test_every_curve_is_planned_off_the_control_loop_as_the_agent_starts(plane_mission):
    """No control tick stops to compute a curve: they are planned at start, in a worker thread."""
    from ata_companion.core import plan

    spec = plane_mission.spec
    for cache in (plan.curve_for, plan.grown_for, plan.inner_for, plan.farthest_start_m, plan.turn_round_m):
        cache.cache_clear()

    async def go():
        h = AgentHarness(plane_mission, autopilot="px4")
        h.start()
        for _ in range(600):  # wall time: the planner is a thread, not the simulated clock
            if h.agent.plans_prepared is not None:
                break
            await asyncio.sleep(0.05)
        h.agent.stop()
        await h.until(lambda: h.task.done())
        return h.agent.plans_prepared, h.events.of("plans_prepared")

    made, records = run(go())
    assert made is not None and made >= len(plan.reachable_lengths_m(spec))
    assert [r["curves"] for r in records] == [made] and records[0]["wall_s"] > 0.0  # what --sitl triggers on
    misses = plan.curve_for.cache_info().misses, plan.farthest_start_m.cache_info().misses
    for length_m in plan.reachable_lengths_m(spec):
        plan.plan_iteration(spec, 0, length_m, 0.0)
    assert (plan.curve_for.cache_info().misses, plan.farthest_start_m.cache_info().misses) == misses


@pytest.mark.parametrize("planner", ["busy", "broken"])
def test_a_trigger_before_the_curve_plans_tells_the_operator_why_the_loop_may_stall(mission, monkeypatch, caplog, planner):
    """Still building the plans, or given up on them: each warning says which, never the other's."""
    import threading

    import ata_companion.agent as agent_module

    release = threading.Event()

    def prepare(spec):
        if planner == "broken":
            raise MemoryError("no room for the plans")
        release.wait(30.0)
        return 0

    monkeypatch.setattr(agent_module, "prepare_every_curve", prepare)

    async def go():
        h = AgentHarness(mission)
        h.start()
        if planner == "broken":
            await h.until_event("plans_not_prepared")
        await h.until_event("waiting_trigger")
        h.send_trigger(5.0)
        await h.until_event("trigger")
        release.set()
        await h.finish()
        return h.events.of("plans_not_prepared")

    with caplog.at_level(logging.WARNING, logger="ata_companion.agent"):
        not_prepared = run(go())
    said = [r.getMessage() for r in caplog.records if "trigger accepted w" in r.getMessage()]
    assert len(said) == 1, said
    if planner == "broken":
        assert [r["reason"] for r in not_prepared] == ["no room for the plans"]
        assert "without the curve plans prepared ahead (no room for the plans)" in said[0]
    else:
        assert not_prepared == [] and "still being prepared" in said[0]
