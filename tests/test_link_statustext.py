"""The operator's STATUSTEXT lines: rate-limited, the severe ones kept, the last ones sent."""

from __future__ import annotations

import asyncio

from ata_companion.link.statustext import ERROR, INFO, WARNING, StatusText
from ata_companion.mission import load_mission
from tests.harness import AgentHarness
from tests.missions import COPTERS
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
