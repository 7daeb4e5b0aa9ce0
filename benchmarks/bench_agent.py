"""Agent CPU per aircraft, as in the SITL demo: a 20 Hz autopilot, 10 Hz setpoints, 10 Hz radar.

Runs one agent against the simulator's autopilot (``tests/harness.py``: a ``SitlServer`` in
memory mode) as fast as the CPU allows and reports CPU milliseconds per simulated second,
split into the shell (decode, time map, view, encode) and the machine (observe + step). The
emulated ArduPilot streams position at the rate the agent asks for; the simulator's own cost
(and the harness's) is measured and left out. The radar sees ``CONTACTS`` neighbours: the
rest of a fleet scattered within radar range and kept at those offsets while the agent's
aircraft flies (``keep_formation``), so every scan carries them all. ``--machine scripted``
swaps in the scripted stand-in (the shell alone).

    python benchmarks/bench_agent.py [--seconds 120] [--machine real|scripted]
                                     [--profile arduplane|arducopter] [--setpoint-rate 10]
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ata_companion.agent import AgentConfig  # noqa: E402
from ata_companion.mission import load_mission  # noqa: E402
from sitl.world import FleetDynamics  # noqa: E402
from tests.harness import AgentHarness, ScriptedMachine  # noqa: E402
from tests.missions import COPTERS, MONTEREY  # noqa: E402

TICK_HZ = 20.0  # the simulator's step, as ``ata-companion --sitl`` runs it
CONTACTS = 32


class Meter:
    """Adds up the CPU spent in the wrapped callables (the agent's own work per message)."""

    def __init__(self) -> None:
        self.cpu_s = 0.0

    def wrap(self, fn):
        def timed(*args, **kwargs):
            t = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.cpu_s += time.process_time() - t

        return timed


class Timed:
    """Wraps a machine and adds up the CPU spent inside it."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.cpu_s = 0.0
        self.steps = 0
        self.observations = 0

    @property
    def phase(self) -> str:
        return self.inner.phase  # type: ignore[attr-defined]

    @property
    def done(self) -> bool:
        return self.inner.done  # type: ignore[attr-defined]

    scan_cpu_s = 0.0  # observe(Contacts) runs in the radar task, outside the link handlers

    def observe(self, item: object) -> None:
        t = time.process_time()
        self.inner.observe(item)  # type: ignore[attr-defined]
        spent = time.process_time() - t
        self.cpu_s += spent
        if type(item).__name__ == "Contacts":
            self.scan_cpu_s += spent
        self.observations += 1

    def reset(self) -> None:
        self.cpu_s = self.scan_cpu_s = 0.0
        self.steps = self.observations = 0

    def step(self, now_s: float) -> list:
        t = time.process_time()
        out = self.inner.step(now_s)  # type: ignore[attr-defined]
        self.cpu_s += time.process_time() - t
        self.steps += 1
        return out


def position_rate_hz(config: AgentConfig) -> float:
    """What the agent asks of the autopilot (older configs name it ``telemetry_rate_hz``)."""
    rate = getattr(config, "position_rate_hz", None)
    return float(rate if rate is not None else config.telemetry_rate_hz)


def within_radar_range(mission) -> dict[str, object]:
    """A scatter square whose diagonal fits the radar range, every aircraft at one altitude and
    as close as they come (a benchmark's fleet: no separation), so every neighbour is a contact."""
    half_m = 0.35 * mission.spec.sensors.radar_range_m
    square = [[-half_m, -half_m], [half_m, -half_m], [half_m, half_m], [-half_m, half_m]]
    return {"scatter": {"enu_m": square}, "min_separation_m": 0.0, "altitude_layer_m": 0.0}


def keep_formation(fleet: FleetDynamics) -> Callable[[], None]:
    """Pin the other aircraft at their first offsets from aircraft 1 (a benchmark's convenience:
    they have no agent to follow it), so its radar keeps seeing all of them."""
    dx_m = fleet.x_m[1:] - fleet.x_m[0]
    dy_m = fleet.y_m[1:] - fleet.y_m[0]

    def follow() -> None:
        fleet.x_m[1:] = fleet.x_m[0] + dx_m
        fleet.y_m[1:] = fleet.y_m[0] + dy_m

    return follow


async def bench(seconds: float, machine_kind: str, profile_name: str, setpoint_rate_hz: float) -> dict[str, float]:
    mission = load_mission(MONTEREY if profile_name == "arduplane" else COPTERS)
    timed: list[Timed] = []

    def factory(spec, t0_s):
        if machine_kind == "real":
            from ata_companion.core.machine import AtaMachine

            inner: object = AtaMachine(spec, t0_s)
        else:
            inner = ScriptedMachine(spec, t0_s)
        timed.append(Timed(inner))
        return timed[-1]

    config = AgentConfig(setpoint_rate_hz=setpoint_rate_hz)
    h = AgentHarness(mission, config=config, machine_factory=factory, tick_hz=TICK_HZ,
                     vehicles=CONTACTS + 1, simulation=within_radar_range(mission))
    follow = keep_formation(h.server.fleet)  # the scatter's offsets, before anyone has moved
    shell = Meter()
    conn = h.agent.conn
    conn._dispatch = shell.wrap(conn._dispatch)  # view, trigger, control tick (machine inside)
    conn.codec.decode = shell.wrap(conn.codec.decode)
    conn.codec.encode = shell.wrap(conn.codec.encode)
    radar = h.agent.radar
    radar._codec.decode = shell.wrap(radar._codec.decode)
    radar.assembler.feed = shell.wrap(radar.assembler.feed)
    h.start()
    await h.until_event("waiting_trigger")
    await h.events.wait("plans_prepared", timeout_s=300.0)  # its thread's CPU is not the control loop's
    h.send_trigger(0.5)
    await h.until_event("engaged")

    steps = round(seconds * TICK_HZ)
    sim_cpu = 0.0
    scan_bytes = 0
    radar_sent = h.radar_ap.send

    def radar_send(data: bytes) -> None:
        nonlocal scan_bytes
        scan_bytes = len(data)
        radar_sent(data)

    h.radar_ap.send = radar_send
    shell.cpu_s = 0.0
    timed[0].reset()
    t_total = time.process_time()
    wall = time.perf_counter()
    for _ in range(steps):
        t = time.process_time()
        h.step()
        follow()
        sim_cpu += time.process_time() - t
        await h.settle()
    total_cpu = time.process_time() - t_total
    wall = time.perf_counter() - wall
    sent = h.agent.setpoints_sent
    frames_out = h.link_agent.sent
    await h.finish()
    machine = timed[0]
    agent_cpu = shell.cpu_s + machine.scan_cpu_s  # the handlers include the tick's machine calls
    received = h.agent.conn.received
    return {
        "frames_in_per_sim_s": received / seconds,
        "frames_out_per_sim_s": frames_out / seconds,
        "position_hz": position_rate_hz(config),
        "loop_cpu_per_sim_s": (total_cpu - sim_cpu - agent_cpu) / seconds,
        "sim_cpu_per_sim_s": sim_cpu / seconds,
        "sim_s": seconds,
        "wall_s": wall,
        "agent_cpu_per_sim_s": agent_cpu / seconds,
        "machine_cpu_per_sim_s": machine.cpu_s / seconds,
        "shell_cpu_per_sim_s": (agent_cpu - machine.cpu_s) / seconds,
        "machine_step_us": 1e6 * machine.cpu_s / max(1, machine.steps + machine.observations),
        "setpoints_per_sim_s": sent / seconds,
        "scan_bytes": scan_bytes,
        "radar_hz": 1.0 / h.server.radar_interval_s,
        "phase": machine.phase,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds (default 120)")
    parser.add_argument("--machine", choices=("real", "scripted"), default="real")
    parser.add_argument("--profile", choices=("arduplane", "arducopter"), default="arduplane")
    parser.add_argument("--setpoint-rate", type=float, default=10.0, help="Hz (default 10)")
    args = parser.parse_args()
    result = asyncio.run(bench(args.seconds, args.machine, args.profile, args.setpoint_rate))
    print(f"{args.profile} agent, {args.setpoint_rate:g} Hz setpoints, position asked at {result['position_hz']:g} Hz, "
          f"{result['radar_hz']:g} Hz radar of {CONTACTS} contacts, {args.machine} machine, "
          f"{result['sim_s']:.0f} s simulated in {result['wall_s']:.1f} s wall (phase at end: {result['phase']})")
    print(f"  agent CPU per aircraft : {100 * result['agent_cpu_per_sim_s']:.1f} % of one core "
          f"({1e3 * result['agent_cpu_per_sim_s']:.1f} ms per simulated second)")
    print(f"    shell (MAVLink, time, view, radar) : {1e3 * result['shell_cpu_per_sim_s']:.1f} ms/s")
    print(f"    machine (observe + step)           : {1e3 * result['machine_cpu_per_sim_s']:.1f} ms/s "
          f"({result['machine_step_us']:.0f} us per call)")
    print(f"  event loop, not counted above : {1e3 * result['loop_cpu_per_sim_s']:.1f} ms/s "
          f"(the simulator and harness: {1e3 * result['sim_cpu_per_sim_s']:.1f} ms/s)")
    print(f"  setpoints sent         : {result['setpoints_per_sim_s']:.1f} per simulated second")
    print(f"  autopilot link frames  : {result['frames_in_per_sim_s']:.1f} in, "
          f"{result['frames_out_per_sim_s']:.1f} out per simulated second")
    print(f"  radar datagram         : {result['scan_bytes']} bytes per scan")
    print(f"  max speed-up one core could carry : {1 / result['agent_cpu_per_sim_s']:.0f}x per aircraft")


if __name__ == "__main__":
    main()
