"""Agent CPU per aircraft, as in the SITL demo: a 20 Hz autopilot, 10 Hz setpoints, 10 Hz radar.

Runs one agent against the scripted autopilot over memory links as fast as the CPU allows
and reports CPU milliseconds per simulated second, split into the shell (decode, time map,
view, encode) and the machine (observe + step). The scripted autopilot streams position at
the rate the agent asks for, as ArduPilot does; its own cost is measured and left out.
``--machine scripted`` swaps in the scripted stand-in (the shell alone).

    python benchmarks/bench_agent.py [--seconds 120] [--machine real|scripted]
                                     [--profile arduplane|arducopter] [--setpoint-rate 10]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import random
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ata_companion.agent import AgentConfig  # noqa: E402
from ata_companion.link.autopilot import ARDUCOPTER, ARDUPLANE  # noqa: E402
from ata_companion.link.testing import AgentHarness, ScriptedMachine  # noqa: E402
from ata_companion.mission import load_mission  # noqa: E402

TICK_HZ = 20.0  # the simulator's step, as ``ata-companion --sitl`` runs it
RADAR_HZ = 10.0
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


async def bench(seconds: float, machine_kind: str, profile_name: str, setpoint_rate_hz: float) -> dict[str, float]:
    mission = load_mission(ROOT / "mission_configs" / "copter_square.yaml")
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
    profile = ARDUPLANE if profile_name == "arduplane" else ARDUCOPTER
    h = AgentHarness(mission, config=config, machine_factory=factory, profile=profile,
                     telemetry_rate_hz=position_rate_hz(config), x_m=-50.0, y_m=20.0, speed_m_s=5.0)
    rng = random.Random(1)
    contacts = [(rng.uniform(-50, 50), rng.uniform(-50, 50)) for _ in range(CONTACTS)]
    shell = Meter()
    conn = h.agent.conn
    conn._dispatch = shell.wrap(conn._dispatch)  # view, trigger, control tick (machine inside)
    conn.codec.decode = shell.wrap(conn.codec.decode)
    conn.codec.encode = shell.wrap(conn.codec.encode)
    radar = h.agent.radar
    radar._codec.decode = shell.wrap(radar._codec.decode)
    radar.assembler.feed = shell.wrap(radar.assembler.feed)
    h.start()
    await h.fly(1.0)
    h.send_trigger(0.5)
    await h.until(lambda: "engaged" in h.events.names())

    dt_s = 1.0 / TICK_HZ
    scan_every = round(TICK_HZ / RADAR_HZ)
    steps = round(seconds / dt_s)
    fake_cpu = 0.0
    scan_frames: list[bytes] = []
    shell.cpu_s = 0.0
    timed[0].reset()
    t_total = time.process_time()
    wall = time.perf_counter()
    for i in range(steps):
        t = time.process_time()
        h.ap.advance(dt_s)
        if i % scan_every == 0:
            jitter = [(x + 0.3 * math.sin(i * 0.1), y) for x, y in contacts]
            scan_frames.append(h.ap.obstacle_scan(jitter))
            h.radar_ap.send(scan_frames[-1])
        fake_cpu += time.process_time() - t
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
        "loop_cpu_per_sim_s": (total_cpu - fake_cpu - agent_cpu) / seconds,
        "sim_s": seconds,
        "wall_s": wall,
        "agent_cpu_per_sim_s": agent_cpu / seconds,
        "machine_cpu_per_sim_s": machine.cpu_s / seconds,
        "shell_cpu_per_sim_s": (agent_cpu - machine.cpu_s) / seconds,
        "machine_step_us": 1e6 * machine.cpu_s / max(1, machine.steps + machine.observations),
        "setpoints_per_sim_s": sent / seconds,
        "scan_bytes": len(scan_frames[-1]),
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
          f"{RADAR_HZ:g} Hz radar of {CONTACTS} contacts, {args.machine} machine, "
          f"{result['sim_s']:.0f} s simulated in {result['wall_s']:.1f} s wall (phase at end: {result['phase']})")
    print(f"  agent CPU per aircraft : {100 * result['agent_cpu_per_sim_s']:.1f} % of one core "
          f"({1e3 * result['agent_cpu_per_sim_s']:.1f} ms per simulated second)")
    print(f"    shell (MAVLink, time, view, radar) : {1e3 * result['shell_cpu_per_sim_s']:.1f} ms/s")
    print(f"    machine (observe + step)           : {1e3 * result['machine_cpu_per_sim_s']:.1f} ms/s "
          f"({result['machine_step_us']:.0f} us per call)")
    print(f"  event loop and harness, not counted above : {1e3 * result['loop_cpu_per_sim_s']:.1f} ms/s")
    print(f"  setpoints sent         : {result['setpoints_per_sim_s']:.1f} per simulated second")
    print(f"  autopilot link frames  : {result['frames_in_per_sim_s']:.1f} in, "
          f"{result['frames_out_per_sim_s']:.1f} out per simulated second")
    print(f"  radar datagram         : {result['scan_bytes']} bytes per scan")
    print(f"  max speed-up one core could carry : {1 / result['agent_cpu_per_sim_s']:.0f}x per aircraft")


if __name__ == "__main__":
    main()
