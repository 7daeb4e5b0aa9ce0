"""Taking control at t0 never fights the pilot, and a failure on the way never leaves the
aircraft in the agent's mode."""

from __future__ import annotations

import asyncio
import logging

import pytest

from ata_companion.agent import EXIT_INTERNAL_ERROR, AgentConfig
from ata_companion.link.autopilot import ARDUCOPTER
from ata_companion.link.codec import mavlink
from ata_companion.mission import load_mission
from tests.harness import AgentHarness, ScriptedMachine
from tests.test_agent_failures import _triggered
from tests.missions import COPTERS, MONTEREY

SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
TAKEOFF_ALT_M = 30.0


@pytest.fixture(scope="module")
def mission():
    return load_mission(COPTERS)


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 60))


async def _engaged(h: AgentHarness) -> None:
    await _triggered(h)
    await h.until_event("engaged")


async def _taking_off(h: AgentHarness) -> None:
    await _triggered(h)
    await h.until_event("taking_off")
    await h.until(lambda: h.vehicle.alt_m >= 12.0)


@pytest.mark.parametrize(("autopilot", "parked_in", "taken_in"),
                         [("ardupilot", None, "LOITER"), ("ardupilot", "LOITER", "LOITER"),
                          ("px4", "POSCTL", "POSCTL"), ("px4", None, "HOLD")])
def test_a_pilot_who_takes_the_copter_during_its_take_off_keeps_it(mission, autopilot, parked_in, taken_in):
    """The pilot switches mode at 12 m of a 30 m take-off, then climbs on by hand: the agent
    reports ``released``, sends no setpoint and never asks for its mode again. Also when the
    mode is the one the copter was parked in at t0 (a pilot who arms in LOITER takes it back
    in LOITER), and PX4's HOLD below the take-off altitude (where its own take-off would end)."""

    async def go():
        h = AgentHarness(mission, autopilot=autopilot, config=AgentConfig(altitude_m=TAKEOFF_ALT_M), start="ground")
        if parked_in is not None:
            h.start()
            await h.until_event("waiting_trigger")
            await h.until_localised()
            h.pilot_set_mode(parked_in)
            await h.fly(2.0)
            h.start = lambda: None  # started already
        await _taking_off(h)
        commands = len(h.sent.commands())
        h.pilot_set_mode(taken_in)
        await h.until_event("released")
        setpoints = len(h.sent.setpoints())
        h.vehicle.alt_m = TAKEOFF_ALT_M  # the pilot's own climb: where the agent's take-off would end
        await h.fly(10.0)
        later = [m for m in h.sent.commands()[commands:] if m.command == SET_MODE]
        sent = len(h.sent.setpoints()) - setpoints
        mode = h.vehicle.mode_name
        await h.finish()
        return h, later, sent, mode

    h, later, sent, mode = run(go())
    assert h.events.values("released", "mode") == [{"HOLD": "AUTO_LOITER"}.get(taken_in, taken_in)]
    assert "engaged" not in h.events.names()
    assert later == [] and sent == 0 and mode == taken_in
    assert "handed_back" not in h.events.names()  # the pilot has it: no mode is chosen for them


def test_a_failsafe_during_the_take_off_is_a_takeover_too(mission):
    """The autopilot's own failsafe (LAND) while the agent climbs: released, not overridden."""

    async def go():
        h = AgentHarness(mission, config=AgentConfig(altitude_m=TAKEOFF_ALT_M), start="ground")
        await _taking_off(h)
        h.pilot_set_mode("LAND")
        await h.until_event("released")
        await h.fly(5.0)
        mode = h.vehicle.mode_name
        await h.finish()
        return h, mode

    h, mode = run(go())
    assert h.events.values("released", "mode") == ["LAND"] and mode == "LAND"


def test_guided_chosen_again_after_a_takeover_while_engaging_resumes_as_after_engaging(mission):
    async def go():
        h = AgentHarness(mission, config=AgentConfig(altitude_m=TAKEOFF_ALT_M), start="ground")
        await _taking_off(h)
        h.pilot_set_mode("LOITER")
        await h.until_event("released")
        h.pilot_set_mode("GUIDED")
        await h.until_event("resumed")
        setpoints = len(h.sent.setpoints())
        await h.fly(2.0)
        sent = len(h.sent.setpoints()) - setpoints
        await h.finish()
        return sent

    assert run(go()) >= 15


class _RaisingWhileClimbing(ScriptedMachine):
    """Raises in ``step`` three seconds after t0, while the agent still takes off."""

    def step(self, now_s: float):
        if now_s >= self.t0_s + 3.0:
            raise ZeroDivisionError("injected during the take-off")
        return super().step(now_s)


def test_an_internal_error_during_the_take_off_hands_the_copter_back(mission):
    """The agent put the copter in GUIDED and armed it: an error before it had engaged must
    not leave it armed in GUIDED on a setpoint stream that never starts."""

    async def go():
        h = AgentHarness(mission, config=AgentConfig(altitude_m=TAKEOFF_ALT_M), start="ground",
                         machine_factory=_RaisingWhileClimbing)
        await _triggered(h)
        await h.until(lambda: h.task.done())
        return h, h.task.result()

    h, result = run(go())
    assert result.outcome == "error" and result.exit_code == EXIT_INTERNAL_ERROR
    names = h.events.names()
    assert "armed" in names and "engaged" not in names
    assert names.index("failed") < names.index("handed_back") < names.index("stopped")
    assert h.vehicle.custom_mode == ARDUCOPTER.safe_mode


def test_px4s_own_take_off_modes_are_no_takeover(mission):
    """PX4 climbs in TAKEOFF and holds in LOITER before the agent asks for OFFBOARD: the
    firmware's sequence, not the pilot's."""

    async def go():
        h = AgentHarness(mission, autopilot="px4", config=AgentConfig(altitude_m=TAKEOFF_ALT_M), start="ground")
        await _triggered(h)
        await h.until_event("engaged", seconds=60.0)
        await h.finish()
        return h

    h = run(go())
    names = h.events.names()
    assert names.index("taking_off") < names.index("engaged") and "released" not in names


def test_one_glitched_gps_time_does_not_stop_the_setpoints(mission):
    """A single SYSTEM_TIME 30 s ahead while engaged: the stream goes on (it stopped for 30 s
    and let GUID_TIMEOUT stop the copter, the clock pinned ahead by the glitch)."""

    async def go():
        h = AgentHarness(mission)
        await _engaged(h)
        await h.fly(1.0)
        glitch = mavlink.MAVLink_system_time_message(round((h.gps_s + 30.0) * 1e6), h.vehicle.time_boot_ms(h.now_s))
        h.send_on_companion_link(h._rewriter.encode(glitch))
        sent = len(h.sent.setpoints())
        await h.fly(10.0)
        sent = len(h.sent.setpoints()) - sent
        timeouts = h.timeouts
        await h.finish()
        return sent, timeouts, h.agent.view.time.outliers

    sent, timeouts, outliers = run(go())
    assert sent >= 90 and timeouts == 0 and outliers == 1


def test_no_fresh_fix_for_three_seconds_stops_the_setpoints_until_fixes_return(mission):
    """GPS degraded to no fix while the position stream goes on (the ticks with it): the agent
    steered on from where the aircraft was. Now it stops commanding after 3 s, the autopilot's
    GUID_TIMEOUT stops the copter, and commanding starts again with the fixes."""

    async def go():
        h = AgentHarness(mission)
        await _engaged(h)
        await h.fly(2.0)
        h.degrade_fix(mavlink.GPS_FIX_TYPE_NO_FIX)
        await h.until_event("fix_lost")
        lost_at = len(h.sent.setpoints())
        await h.fly(5.0)
        blind = len(h.sent.setpoints()) - lost_at
        stopped = h.timeouts
        h.degrade_fix(None)
        await h.until_event("fix_restored")
        back_at = len(h.sent.setpoints())
        await h.fly(2.0)
        back = len(h.sent.setpoints()) - back_at
        await h.finish()
        return h, blind, stopped, back

    h, blind, stopped, back = run(go())
    assert h.events.values("fix_lost", "seconds")[0] == pytest.approx(3.0, abs=0.3)
    assert blind == 0 and stopped == 1 and back >= 15


def test_a_link_that_ends_for_good_ends_the_agent_non_zero(mission):
    """A TCP peer that hung up or a failed serial port: the agent stayed alive and deaf, and a
    supervisor's restart-on-failure never came. Now it says why and exits 1."""

    async def go():
        h = AgentHarness(mission)
        await _engaged(h)
        await h.fly(1.0)
        h.link_ap.close()
        await h.until(lambda: h.task.done(), seconds=10.0)
        return h, h.task.result()

    h, result = run(go())
    assert result.outcome == "failed" and result.exit_code == 1 and "link closed" in result.reason
    assert h.events.names()[-3:] == ["failed", "hand_back_failed", "stopped"]


def test_a_px4_plane_released_gets_its_trim_back_even_if_the_first_param_set_is_lost():
    """The release's PARAM_SET lost on the way (a lossy link): the agent confirms it by the
    autopilot's echo and sends it again, so the pilot's HOLD flies the operator's trim."""
    plane_mission = load_mission(MONTEREY)
    from tests.test_agent import _FastTurn

    async def go():
        h = AgentHarness(plane_mission, autopilot="px4", machine_factory=_FastTurn)
        await _engaged(h)
        await h.fly(3.0)
        dropped = []

        def first_trim_set(data: bytes) -> bool:
            message = h._rewriter.decode(data, datagram=True)
            if len(dropped) < 2 and any(m.get_type() == "PARAM_SET" and m.param_value == 18.0 for m in message):
                dropped.append(data)  # the release's own and the confirmation's first
                return True
            return False

        h.lose_sent(first_trim_set)
        h.pilot_set_mode("HOLD")
        await h.until_event("released")
        # an echo of the agent's own last speed, still on its way: it confirms nothing
        echo = mavlink.MAVLink_param_value_message(b"FW_AIRSPD_TRIM", 24.0, mavlink.MAV_PARAM_TYPE_REAL32, 1, 0)
        h.send_on_companion_link(h._rewriter.encode(echo))
        await h.fly(3.0)
        trim_m_s = h.vehicle.params["FW_AIRSPD_TRIM"][0]
        await h.finish()
        return dropped, trim_m_s

    dropped, trim_m_s = run(go())
    assert len(dropped) == 2 and trim_m_s == 18.0


def _heartbeat_of(system_id: int) -> bytes:
    from ata_companion.link.codec import Codec

    return Codec(system_id, mavlink.MAV_COMP_ID_AUTOPILOT1).encode(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0x81, 4, mavlink.MAV_STATE_ACTIVE, 3))


@pytest.mark.parametrize("configured", [None, 1])
def test_without_a_system_id_the_agent_does_not_take_control_among_several_autopilots(mission, configured):
    """A neighbour's HEARTBEAT forwarded onto this link (a shared radio network): on a
    first-come guess the agent could command the neighbour through its own autopilot. Without
    ``--system-id`` it refuses, saying how to fix it; with it, it flies its own."""

    async def go():
        h = AgentHarness(mission, config=AgentConfig(system_id=configured))
        h.start()
        await h.until_event("waiting_trigger")
        await h.until_localised()
        h.send_on_companion_link(_heartbeat_of(7))
        await h.fly(1.0)
        h.send_trigger(1.0)
        await h.until(lambda: "failed" in h.events.names() or "engaged" in h.events.names())
        await h.fly(2.0)
        await h.finish()
        return h

    h = run(go())
    assert h.agent.view.autopilots_heard == {1, 7}
    if configured is None:
        assert "--system-id" in h.events.values("failed", "reason")[0] and "engaged" not in h.events.names()
        assert not [m for m in h.sent.commands() if m.command == SET_MODE] and not h.sent.setpoints()
    else:
        assert "engaged" in h.events.names() and "failed" not in h.events.names()


def test_a_lost_ack_of_guided_is_not_resent_over_the_pilots_mode(mission):
    """GUIDED accepted but its ACK lost, and the pilot chooses RTL before the ACK's timeout:
    the resend used to switch the copter out of RTL and the agent then took it as resumed."""

    async def go():
        h = AgentHarness(mission)
        hear = h._to_agent
        dropped = []

        def without_the_first_mode_ack(data: bytes) -> None:
            messages = h._rewriter.decode(data, datagram=True)
            if not dropped and any(m.get_type() == "COMMAND_ACK" and m.command == SET_MODE for m in messages):
                dropped.append(h.now_s)
                return
            hear(data)

        h._to_agent = without_the_first_mode_ack
        await _triggered(h)
        await h.until(lambda: h.vehicle.mode_name == "GUIDED")
        h.pilot_set_mode("RTL")
        # the ACK timeout is wall time: give it its second while the simulation flies on
        for _ in range(40):
            await h.fly(0.1)
            await asyncio.sleep(0.05)
        mode_commands = [m for m in h.sent.commands() if m.command == SET_MODE]
        mode = h.vehicle.mode_name
        await h.finish()
        return h, dropped, mode_commands, mode

    h, dropped, mode_commands, mode = run(go())
    assert dropped and len(mode_commands) == 1 and mode == "RTL"
    assert h.events.values("released", "mode") == ["RTL"]
    assert "resumed" not in h.events.names() and "engaged" not in h.events.names()


def test_an_agent_that_hears_no_autopilot_says_so(mission, monkeypatch, caplog):
    """Pointed at the radar's port (--connect and --radar swapped) the agent waited without a
    word, even at DEBUG. Now it says what it hears, once."""
    import ata_companion.agent as agent_module
    from ata_companion.agent import Agent
    from ata_companion.link.codec import Codec
    from ata_companion.link.transport import memory_pair
    from tests.harness import ListSink

    monkeypatch.setattr(agent_module, "SILENT_AUTOPILOT_WALL_S", 0.2)

    async def go():
        link, far = memory_pair()
        radar, _ = memory_pair()
        agent = Agent(mission, link, radar, events=ListSink())
        task = asyncio.create_task(agent.run())
        radar_codec = Codec(1, mavlink.MAV_COMP_ID_OBSTACLE_AVOIDANCE)
        for _ in range(5):
            far.send(radar_codec.encode(mavlink.MAVLink_obstacle_distance_3d_message(
                0, mavlink.MAV_DISTANCE_SENSOR_RADAR, mavlink.MAV_FRAME_BODY_FRD, 1, 50.0, 0.0, 0.0, 1.0, 150.0)))
        deadline_s = asyncio.get_running_loop().time() + 5.0  # the warning's timer is wall time
        while not any("no autopilot heard" in r.message for r in caplog.records):
            assert asyncio.get_running_loop().time() < deadline_s, "never said"
            await asyncio.sleep(0.05)
        agent.stop()
        await asyncio.wait_for(task, 10)

    with caplog.at_level(logging.WARNING, logger="ata_companion.agent"):
        run(go())
    said = [r.message for r in caplog.records if "no autopilot heard" in r.message]
    assert len(said) == 1 and "5 frames, none an autopilot's HEARTBEAT" in said[0]


class _AssignsAfter(ScriptedMachine):
    assign_after_s = 8.0


def test_a_re_trigger_while_the_pilot_has_the_aircraft_is_ignored(mission):
    """A new run after a release flew in the machine's head only (no setpoints) and reported an
    assignment nobody flies; the summary counted the aircraft as allocated."""

    async def go():
        h = AgentHarness(mission, machine_factory=_AssignsAfter)
        await _engaged(h)
        await h.fly(2.0)
        h.pilot_set_mode("LOITER")
        await h.until_event("released")
        h.send_trigger(3.0, trigger_id=8)
        await h.fly(20.0)
        await h.finish()
        return h

    h = run(go())
    assert h.events.values("trigger_ignored", "reason") == ["released: the pilot has the aircraft"]
    assert h.events.names().count("trigger") == 1 and h.vehicle.mode_name == "LOITER"


def test_with_exit_when_done_a_re_trigger_is_flown_not_dropped(mission):
    """The old run reached its station before the new t0: the agent handed back and exited on
    the old, muted run's outcome, and the re-trigger never flew."""

    async def go():
        h = AgentHarness(mission, machine_factory=_AssignsAfter, config=AgentConfig(exit_when_done=True))
        await _engaged(h)
        await h.fly(1.0)
        h.send_trigger(20.0, trigger_id=8)
        await h.until(lambda: h.task.done(), seconds=60.0)
        return h, h.task.result()

    h, result = run(go())
    assert result.outcome == "assigned"
    names = h.events.names()
    assert names.count("trigger") == 2 and names.index("assigned") > [i for i, n in enumerate(names) if n == "trigger"][1]
