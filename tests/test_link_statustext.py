"""The operator's STATUSTEXT lines: rate-limited, the severe ones kept, the last ones sent."""

from __future__ import annotations

import asyncio
import re

from ata_companion import agent as agent_module, lockstep
from ata_companion.link.codec import Codec
from ata_companion.link.statustext import ERROR, INFO, WARNING, StatusText, status_lines
from ata_companion.mission import load_mission
from sitl.faults import parse_faults
from tests.harness import AgentHarness
from tests.missions import COPTERS, TINY
from tests.test_agent_failures import RaisingMachine, _triggered


def test_lines_go_out_one_per_interval():
    status = StatusText(min_interval_s=0.5)
    for k in range(3):
        status.say(INFO, f"line {k}")
    sent = [m.text for t in (0.0, 0.1, 0.5, 0.9, 1.0) for m in status.due(t)]
    assert sent == ["line 0", "line 1", "line 2"]


def test_an_overflowing_queue_drops_the_least_severe_lines_first_never_a_warning():
    status = StatusText(max_queue=4)
    status.say(ERROR, "error 0")
    status.say(INFO, "info 0")
    for k in range(4):
        status.say(WARNING, f"warning {k}")
    kept = [m.text for m in status.flush()]
    assert kept == ["error 0", "warning 0", "warning 1", "warning 2", "warning 3"]  # info gone, warnings kept
    assert status.dropped == 1 and status.flush() == []


def test_only_warnings_are_kept_up_to_twice_the_queue():
    status = StatusText(max_queue=3)
    for k in range(10):
        status.say(WARNING, f"warning {k}")
    assert [m.text for m in status.flush()] == [f"warning {k}" for k in range(4, 10)]


def test_the_agents_last_lines_reach_the_ground_station():
    """An internal error: "failed" and "handed back" come within milliseconds of each other
    and of the agent's exit; queued behind the rate limit they were never sent."""
    mission = load_mission(COPTERS)

    async def go():
        h = AgentHarness(mission, machine_factory=RaisingMachine)
        await _triggered(h)
        await h.until(lambda: h.task.done(), seconds=30.0)
        h.step()  # what the agent sent as it exited, on to the autopilot
        return [m.text for m in h.sent.of("STATUSTEXT")]

    texts = asyncio.run(asyncio.wait_for(go(), 60))
    assert any("FAILED" in t for t in texts) and any("handed back" in t for t in texts), texts


def test_a_flight_gives_the_operator_a_short_line_for_each_step_and_each_loss():
    """Every record an operator must see has its line, prefixed by the aircraft and short
    enough for STATUSTEXT's 50 characters: the records of a whole lockstep flight that loses a
    member on station (``lost@station``: the other member of its train reports it)."""
    run = lockstep.simulate(load_mission(TINY), 4, 1, faults=parse_faults("lost@station"))
    lines = [(rec["event"], severity, text) for rec in run.events for severity, text in status_lines(rec.get("vehicle"), rec)]
    kinds = {kind for kind, _, _ in lines}
    assert {"phase", "decision", "assigned", "member_lost"} <= kinds, kinds
    assert all(re.match(r"^ATA [1-4] ", text) and len(text) <= 50 for _, _, text in lines), lines
    (lost,) = [(severity, text) for kind, severity, text in lines if kind == "member_lost"]
    assert lost[0] == WARNING and re.match(r"^ATA \d member lost: north short 1$", lost[1]), lost
    assert any(re.match(r"^ATA \d k0 n=4 slot \d \w+$", text) for kind, _, text in lines if kind == "decision")


def test_the_ground_station_hears_each_companions_progress_through_its_autopilot(monkeypatch):
    """The lines go to the autopilot, which forwards them to the ground station (ata-sitl's
    GCS socket, as ArduPilot and PX4 do): the phase, the assignment, the pilot's takeover.
    Two lines a wall second: the harness flies far faster than the wall clock, so here the
    agent's wall clock is the simulated one."""
    mission = load_mission(COPTERS)

    async def go():
        h = AgentHarness(mission, system_id=3)
        monkeypatch.setattr(agent_module, "_wall_s", lambda: h.now_s)
        station = h.ground_station()
        await _triggered(h)
        await h.until_event("assigned")
        h.pilot_set_mode("LOITER")
        await h.until_event("released")
        await h.fly(3.0)  # two lines a second: the queue drains
        codec = Codec()
        heard = [m for data in iter(station.recv_nowait, None) for m in codec.decode(data, datagram=True)]
        return [(m.get_srcSystem(), m.text) for m in heard if m.get_type() == "STATUSTEXT"]

    texts = asyncio.run(asyncio.wait_for(go(), 60))
    ours = [text for system, text in texts if text.startswith("ATA 3 ")]
    assert all(system == 3 for system, text in texts if text.startswith("ATA ")), texts
    assert "ATA 3 k1 transit" in ours, ours  # the scripted machine counts its one iteration from 1
    assert any(re.match(r"^ATA 3 assigned \w+ 1/1$", text) for text in ours), ours
    assert "ATA 3 released (LOITER)" in ours, ours
