"""The agent against the simulator's autopilots over memory links: every timing is autopilot time."""

from __future__ import annotations

import asyncio
import math

import pytest

from ata_companion.agent import AgentConfig
from ata_companion.link.autopilot import ARDUCOPTER, ARDUPLANE, PX4_MULTICOPTER
from ata_companion.link.codec import Codec, mavlink
from ata_companion.mission import load_mission
from tests.harness import AgentHarness, ScriptedMachine
from tests.missions import COPTERS, MONTEREY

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
        h.start()
        await h.until_event("waiting_trigger")
        h.send_trigger(1.0)
        await h.until(lambda: h.task.done())
        return h, h.task.result()

    h, result = run(go())
    assert result.outcome == "failed" and "altitude" in result.reason
    assert h.events.of("failed")
    assert not h.vehicle.armed


def test_failed_allocation_is_the_final_event(mission):
    class Failing(ScriptedMachine):
        fail_reason = "no admissible curve"

    async def go():
        h = AgentHarness(mission, config=AgentConfig(exit_when_done=True), machine_factory=Failing)
        h.start()
        await h.until_event("waiting_trigger")
        h.send_trigger(1.0)
        await h.until(lambda: h.task.done())
        return h, h.task.result()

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
