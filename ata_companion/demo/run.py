"""Fly a whole simulated fleet over MAVLink on this machine: ``ata-sitl`` plus one agent per aircraft.

The laptop demo of ``ata-companion --sitl``. Each aircraft's companion is its own
``ata-companion run`` process talking MAVLink over UDP to the simulator, exactly as on a real
airframe; the demo only starts the processes, sends the one trigger (``ata-companion
trigger``), watches from the ground-station socket, and writes the same report as
``simulate`` (``summary.json`` with ``mode: "sitl"``, ``events.jsonl``, tracks, plots).

Processes and ports for N aircraft and a base port P (chosen free unless ``--base-port``):

    ata-sitl                  ground-station socket 127.0.0.1:P
    ata-companion run  x N    aircraft i (system id i+1) on udpin 127.0.0.1:P+1+i,
                              its radar on udpin 127.0.0.1:P+1+N+i
    ata-companion trigger     once, udpout 127.0.0.1:P
    this process              udpout 127.0.0.1:P (tracks at 1 Hz of simulated time; under
                              ``--speedup auto`` also the simulator's rate, SIM_SPEEDUP)

Exit status: 0 allocated, 1 not allocated (or a child failed), 2 a usage error.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import signal
import socket
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ata_companion import lockstep, report
from ata_companion.commands.common import (
    FAULTS_HELP, FLEET_SIZE_HINT_HELP, check_number, create_report_dir, faults_from_arg, load_with_overrides,
    say_mission_faults, with_document_value,
)
from ata_companion.commands.export import inline_yaml
from ata_companion.commands.run import SETPOINT_RATE_HZ
from ata_companion.commands.trigger import MAX_START_IN_S
from ata_companion.summary import summarise
from sitl.config import TICK_HZ_RANGE
from sitl.build import World, noise_summary
from sitl.faults import parse_faults
from ata_companion.demo import pace
from ata_companion.errors import AtaError, ConfigError
from ata_companion.link import autopilot as ap
from ata_companion.link.translate import LocalFrame
from ata_companion.mission import Mission
from ata_companion.demo.events import EventFile, FleetRecord, agent_log_phase_walls
from ata_companion.demo.gcs import GcsTracker
from ata_companion.demo.procs import Child, ProcessGroup
from ata_companion.demo.progress import ProgressLine, Schedule

__all__ = ["DemoOptions", "add_arguments", "run"]

MAX_PORT = 65535
PORT_SEARCH_START = 15400
POLL_WALL_S = 0.05


class RunError(AtaError):
    """The run could not go on (a child died, a step timed out); not the user's mistake."""


@dataclass(frozen=True, slots=True)
class DemoOptions:
    """One demo run, validated."""

    mission: Mission
    vehicles: int
    seed: int
    speedup: float  # math.inf = as fast as the simulator can; the starting rate if adaptive
    report_dir: Path
    autopilot: str
    base_port: int
    tick_hz: float
    setpoint_rate_hz: float
    start_in_s: float
    noise: bool
    timeout_wall_s: float | None
    adaptive: bool = False  # --speedup auto: the pace follows the machine's CPU load
    faults: str | None = None  # --faults, as given: ata-sitl parses it the same way

    @property
    def gcs_port(self) -> int:
        return self.base_port

    def companion_port(self, i: int) -> int:
        return self.base_port + 1 + i

    def radar_port(self, i: int) -> int:
        return self.base_port + 1 + self.vehicles + i

    @property
    def ports_used(self) -> int:
        return 1 + 2 * self.vehicles


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", default=None, help="mission file (default: the built-in Monterey Bay mission)")
    parser.add_argument("--fleet-size-hint", metavar="N|none", default=None, help=FLEET_SIZE_HINT_HELP)
    parser.add_argument("--vehicles", metavar="N", type=int, default=32, help="fleet size (default 32)")
    parser.add_argument("--seed", metavar="S", type=int, default=1, help="seeds the simulator's scatter and noise (default 1)")
    parser.add_argument("--speedup", metavar="X", default="auto",
                        help="simulated s per wall s, 'max', or 'auto' (default: as fast as this machine's CPUs carry N agents, "
                        "adjusted to the load as the fleet flies)")
    parser.add_argument("--report", metavar="DIR", default=None, help="report directory (default reports/sitl-<mission>-n<N>-s<seed>)")
    parser.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot", help="simulated firmware (default ardupilot)")
    parser.add_argument("--base-port", metavar="P", type=int, default=None,
                        help="ground-station socket P, aircraft P+1.., radars P+1+N.. (default: a free range)")
    parser.add_argument("--tick-hz", metavar="HZ", type=float, default=None,
                        help="simulator steps per simulated second (default: the mission's simulation.tick_hz)")
    parser.add_argument("--setpoint-rate", metavar="HZ", type=float, default=10.0, help="agents' setpoint rate, autopilot time (default 10)")
    parser.add_argument("--start-in", metavar="S", type=float, default=10.0, help="t0 = GPS time at the trigger + S simulated seconds (default 10)")
    parser.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                        help="simulate sensor noise (default: the mission's simulation.noise)")
    parser.add_argument("--faults", metavar="NAME[,NAME...]", default=None, help=FAULTS_HELP)
    parser.add_argument("--timeout", metavar="S", type=float, default=None, help="give up after S wall seconds (default: none)")


def run(args: argparse.Namespace) -> int:
    """``ata-companion --sitl``: 0 allocated, 1 not; usage errors raise ``ConfigError``."""
    options = options_from_args(args)
    started_wall_s = time.monotonic()
    try:
        return asyncio.run(_Demo(options, started_wall_s).fly())
    except RunError as exc:
        print(f"ata-companion: {exc}", file=sys.stderr)
        return 1
    except asyncio.CancelledError:  # SIGTERM: every child has been stopped on the way out
        print("ata-companion: stopped (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM


def options_from_args(args: argparse.Namespace) -> DemoOptions:
    if args.vehicles < 1:
        raise ConfigError("--vehicles", "must be at least 1", args.vehicles)
    if args.vehicles > MAX_SYSTEM_ID:
        raise ConfigError("--vehicles", f"MAVLink system ids stop at {MAX_SYSTEM_ID}", args.vehicles)
    if args.seed < 0:
        raise ConfigError("--seed", "must be a whole number >= 0", args.seed)
    if args.tick_hz is not None:
        check_number("--tick-hz", args.tick_hz, *TICK_HZ_RANGE, " Hz")  # ata-sitl's range, checked here first
    check_number("--setpoint-rate", args.setpoint_rate, *SETPOINT_RATE_HZ, " Hz")
    mission = _for_firmware(load_with_overrides(args.config, args.fleet_size_hint), args.autopilot)
    world = lockstep.world_mission(mission)
    tick_hz = world.simulation.tick_hz if args.tick_hz is None else args.tick_hz
    if args.setpoint_rate > tick_hz:
        raise ConfigError("--setpoint-rate", f"cannot exceed the simulator's {tick_hz:g} Hz tick (ticks ride on telemetry)",
                          args.setpoint_rate)
    check_number("--start-in", args.start_in, 0.0, MAX_START_IN_S, " s")
    if args.timeout is not None and not args.timeout > 0.0:
        raise ConfigError("--timeout", "must be > 0", args.timeout)
    noise = world.simulation.noise if args.noise is None else bool(args.noise)
    faults_from_arg(args.faults)  # a bad profile is the user's mistake, before any process starts
    say_mission_faults("ata-companion --sitl", args.faults, parse_faults(world.simulation.faults))
    speedup = _speedup(args.speedup, args.vehicles)
    name = f"sitl-{mission.spec.name}-n{args.vehicles}-s{args.seed}"
    report_dir = create_report_dir(Path(args.report) if args.report else Path("reports") / name, "logs")
    ports = 1 + 2 * args.vehicles
    if args.base_port is None:
        base_port = _free_port_range(ports)
    else:
        if not 1024 <= args.base_port <= MAX_PORT - ports + 1:
            raise ConfigError("--base-port", f"needs {ports} ports from 1024 up to {MAX_PORT}", args.base_port)
        busy = _busy_port(args.base_port, ports)
        if busy is not None:
            raise ConfigError("--base-port", f"port {busy} is in use (the run needs {args.base_port}..{args.base_port + ports - 1})",
                              args.base_port)
        base_port = args.base_port
    return DemoOptions(
        mission=mission, vehicles=args.vehicles, seed=args.seed, speedup=speedup, report_dir=report_dir,
        autopilot=args.autopilot, base_port=base_port, tick_hz=tick_hz, setpoint_rate_hz=args.setpoint_rate,
        start_in_s=args.start_in, noise=noise, timeout_wall_s=args.timeout, adaptive=args.speedup == "auto",
        faults=args.faults,
    )


def _for_firmware(mission: Mission, autopilot: str) -> Mission:
    """The mission as the chosen firmware flies it: PX4 fixed wings slew their airspeed setpoint
    at 1 m/s^2, which the mission must say (``vehicle.speed_slew_m_s2``, the airspeed the machine
    takes its autopilot to fly);
    a mission that says nothing, or faster, gets PX4's rate for this run, and the user is told."""
    if autopilot != "px4" or not mission.spec.vehicle.fixed_wing:
        return mission
    slew = ap.unplanned_speed_slew_m_s2(ap.PX4_FIXED_WING, mission.spec.vehicle)
    if slew is None:
        return mission
    print(f"ata-companion --sitl: PX4 fixed wings slew their airspeed setpoint at {slew:g} m/s^2: "
          f"vehicle.speed_slew_m_s2 = {slew:g} for this run", file=sys.stderr)
    return with_document_value(mission, "vehicle", "speed_slew_m_s2", slew)


def _speedup(text: str, vehicles: int) -> float:
    if text == "auto":
        return pace.initial_speedup(vehicles)
    if text in ("max", "inf"):
        return math.inf
    try:
        value = float(text)
    except ValueError:
        raise ConfigError("--speedup", "must be a number, 'max' or 'auto'", text) from None
    if not value > 0.0 or math.isnan(value):
        raise ConfigError("--speedup", "must be > 0", text)
    return value


def _busy_port(base: int, count: int) -> int | None:
    """The first port of base..base+count-1 that cannot be bound on 127.0.0.1 (UDP), if any."""
    for port in range(base, base + count):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                return port
    return None


def _free_port_range(count: int) -> int:
    step = max(100, (count + 99) // 100 * 100)
    for base in range(PORT_SEARCH_START, MAX_PORT - count, step):
        if _busy_port(base, count) is None:
            return base
    raise ConfigError("--base-port", f"no {count} free UDP ports found; pass one explicitly")


class _Demo:
    """One run: the children, the watchers, and the report at the end."""

    def __init__(self, options: DemoOptions, started_wall_s: float) -> None:
        self.o = options
        self.started_wall_s = started_wall_s
        self.spec = options.mission.spec
        self.log_dir = options.report_dir / "logs"
        self.exited_in_flight: dict[str, int] = {}  # agents whose process ended on its own, and how
        self.mission_file = self.log_dir / "mission.inline.yaml"
        # The world ata-sitl builds from the same mission, seed and faults: which aircraft a loss takes.
        self.world = lockstep.make_world(options.mission, options.vehicles, options.seed, noise=options.noise,
                                         faults=faults_from_arg(options.faults))
        lost = self.world.lost
        self.fleet = FleetRecord(options.vehicles, None if lost is None else lost.index + 1,
                                 () if lost is None else tuple(lost.phases))
        self.files = [EventFile(self.log_dir / f"{agent_name(i + 1)}.events.jsonl", i + 1) for i in range(options.vehicles)]
        origin = options.mission.origin
        self.tracker = GcsTracker(LocalFrame(origin.lat_deg, origin.lon_deg, origin.alt_m), options.vehicles)
        self.schedule = Schedule(self.spec)
        self.progress = ProgressLine()
        self.group = ProcessGroup(self.log_dir)
        self.sitl: Child | None = None
        self.agents: list[Child] = []
        self.wall: dict[str, float] = {}
        self._next_cpu_sample_s = 0.0
        self._pace = pace.PaceController(options.speedup) if options.adaptive and math.isfinite(options.speedup) else None
        self._cpu: pace.CpuMeter | None = None  # started with the flight, not the start-up
        self._next_pace_s = 0.0
        self.speedups: list[tuple[float, float]] = [] if self._pace is None else [(0.0, options.speedup)]  # (wall s, rate)

    # -- the run ---------------------------------------------------------------------------

    async def fly(self) -> int:
        for stale in files_of_an_earlier_run(self.log_dir):
            stale.unlink()  # agents append to their event files
        loop = asyncio.get_running_loop()
        task = asyncio.current_task()
        assert task is not None
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(signal.SIGTERM, task.cancel)
        tracker_task: asyncio.Task[None] | None = None
        outcome: str | None = None
        stopped: str | None = None
        try:
            self._start_agents()
            await self._until(lambda: self.fleet.count("started") == self.o.vehicles, 30.0 + 2.0 * self.o.vehicles,
                              "every agent listening")
            self.wall["agents_ready"] = self._elapsed()
            self._start_sitl()
            await self.tracker.open(self.o.gcs_port)
            tracker_task = asyncio.create_task(self.tracker.run())
            await self._until(lambda: self.fleet.count("waiting_trigger") == self.o.vehicles, 60.0 + self.o.vehicles,
                              "every agent hearing its autopilot's GPS time")
            self.wall["autopilots_ready"] = self._elapsed()
            # A trigger while agents still build their curve plans lets that thread starve their
            # control loops (PX4 fixed wings at x10 fell to their offboard failsafe): a fleet is
            # started long before its trigger, and the demo waits as an operator would.
            await self._until(lambda: self.fleet.count("plans_ready") == self.o.vehicles, 60.0 + 10.0 * self.o.vehicles,
                              "every agent preparing its curve plans")
            self.wall["plans_ready"] = self._elapsed()
            trigger = self._start_trigger()
            await self._until(lambda: self.fleet.count("t0_gps_s") == self.o.vehicles, 30.0,
                              "every agent accepting the trigger", also=[trigger])
            self.tracker.t0_gps_s = self.fleet.t0_gps_s()
            self.wall["triggered"] = self._elapsed()
            outcome = await self._watch_flight()
            self.wall["flown"] = self._elapsed()
        except asyncio.CancelledError:
            stopped = "stopped by the user"
            raise
        finally:
            self.progress.done()
            try:
                await self._stop_tracker(tracker_task)
            finally:
                self.group.close()
                self._read_events()
                if stopped is not None and self.tracker.t0_gps_s is not None:
                    self._finish_stopped(stopped)
        return self._finish(outcome)

    async def _stop_tracker(self, task: asyncio.Task[None] | None) -> None:
        self.tracker.close()  # its reader ends on the closed link
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, TimeoutError):
                await asyncio.wait_for(task, 5.0)

    def _write_mission(self) -> str:
        """The mission every child reads: resolved, so the simulator (which reads inline missions
        only), the agents and the trigger fly one document, command-line overrides included."""
        self.mission_file.write_text(inline_yaml(self.o.mission), encoding="utf-8")
        return str(self.mission_file)

    def _start_agents(self) -> None:
        mission_path = self._write_mission()
        for i in range(self.o.vehicles):
            argv = [
                sys.executable, "-m", "ata_companion", "run",
                "--connect", f"udpin:127.0.0.1:{self.o.companion_port(i)}",
                "--radar", f"udpin:127.0.0.1:{self.o.radar_port(i)}",
                "--config", mission_path,
                "--events", str(self.files[i].path),
                "--tlog", str(self.log_dir / f"{agent_name(i + 1)}.tlog"),  # the autopilot link, for MAVExplorer
                "--setpoint-rate", f"{self.o.setpoint_rate_hz:g}",
            ]  # no --exit-when-done: an aircraft keeps its slot until the whole fleet is done
            self.agents.append(self.group.start(agent_name(i + 1), argv))

    def _start_sitl(self) -> None:
        o = self.o
        argv = [
            sys.executable, "-m", "sitl",
            "--config", str(self.mission_file),
            "--vehicles", str(o.vehicles),
            "--seed", str(o.seed),
            "--speedup", "max" if math.isinf(o.speedup) else f"{o.speedup:g}",
            "--autopilot", o.autopilot,
            "--frame", o.mission.frame,
            "--start", "air",
            "--base-port", str(o.companion_port(0)),
            "--radar-base-port", str(o.radar_port(0)),
            "--gcs-port", str(o.gcs_port),
            "--tick-hz", f"{o.tick_hz:g}",
            "--noise" if o.noise else "--no-noise",
            *(["--faults", o.faults] if o.faults is not None else []),
        ]
        self.sitl = self.group.start("sitl", argv, stop_last=True)

    def _start_trigger(self) -> Child:
        argv = [
            sys.executable, "-m", "ata_companion", "trigger",
            "--connect", f"udpout:127.0.0.1:{self.o.gcs_port}",
            "--config", str(self.mission_file),
            "--start-in", f"{self.o.start_in_s:g}",
        ]
        return self.group.start("trigger", argv)

    async def _watch_flight(self) -> str:
        """Until every aircraft is on station or failed, every agent has exited, or time is up."""
        t0 = self.tracker.t0_gps_s
        assert t0 is not None
        limit_s = self.schedule.time_limit_s()
        while True:
            self._read_events()
            self._check_sitl()
            self._note_exited_agents()
            now_gps = self.tracker.gps_now_s
            t_s = None if now_gps is None else now_gps - t0
            self.progress.show(self._status(t_s))
            if self.fleet.all_done(now_gps):
                return "done"
            if all(a.exit_code() is not None for a in self.agents):
                return "agents exited"
            if t_s is not None and t_s > limit_s:
                return "time limit"
            if self.o.timeout_wall_s is not None and self._elapsed() > self.o.timeout_wall_s:
                return "wall-clock timeout"
            if time.monotonic() >= self._next_cpu_sample_s:
                self._next_cpu_sample_s = time.monotonic() + 1.0
                self.group.sample_cpu()
            self._adjust_pace()
            await asyncio.sleep(POLL_WALL_S)

    def _note_exited_agents(self) -> None:
        """An agent runs until the demo stops it (no --exit-when-done): one that ended on its own
        in flight crashed or was killed, and one killed outright writes no record saying so."""
        for system_id, agent in enumerate(self.agents, start=1):
            code = agent.exit_code()
            if code is not None and agent.name not in self.exited_in_flight:
                self.exited_in_flight[agent.name] = code
                self.fleet.exited(system_id)
                print(f"ata-companion: {agent.name} exited ({code}) during the flight; logs in {self.log_dir}",
                      file=sys.stderr)

    def _adjust_pace(self) -> None:
        """Under ``--speedup auto``, a new rate for the simulator every ``PACE_PERIOD_WALL_S``."""
        if self._pace is None:
            return
        now = time.monotonic()
        if self._cpu is None:
            self._cpu = pace.CpuMeter()
            self._next_pace_s = now + pace.PACE_PERIOD_WALL_S
            return
        if not self._cpu.available or now < self._next_pace_s:
            return
        self._next_pace_s = now + pace.PACE_PERIOD_WALL_S
        busy = self._cpu.busy_fraction()
        if busy is None:
            return
        wanted = self._pace.update(busy)
        if wanted is not None:
            self.tracker.set_speedup(wanted)
            self.speedups.append((round(self._elapsed(), 1), round(wanted, 2)))

    def _status(self, t_s: float | None) -> str:
        for k, length_m in self.fleet.next_lengths.items():
            self.schedule.note_length(k, length_m)
        return ProgressLine.format(t_s=t_s, speedup=self.tracker.speedup(), iteration=self.fleet.iteration(),
                                   phases=self.fleet.phases(), schedule=self.schedule)

    async def _until(self, condition: Any, timeout_wall_s: float, what: str, also: list[Child] | None = None) -> None:
        deadline = time.monotonic() + timeout_wall_s
        while True:
            self._read_events()
            if condition():
                return
            self._check_sitl()
            for child in [*self.agents, *(also or [])]:
                code = child.exit_code()
                if code is not None and (child not in (also or []) or code != 0):
                    raise RunError(f"{child.name} exited ({code}) before {what}: {_last_line(child.log_path)}")
            if time.monotonic() > deadline:
                raise RunError(f"timed out after {timeout_wall_s:.0f} s waiting for {what}; logs in {self.log_dir}")
            await asyncio.sleep(POLL_WALL_S)

    def _check_sitl(self) -> None:
        if self.sitl is not None and self.sitl.exit_code() is not None:
            raise RunError(f"the simulator exited ({self.sitl.exit_code()}): {_last_line(self.sitl.log_path)}")

    def _read_events(self) -> None:
        for file in self.files:
            for record in file.read_new():
                self.fleet.add(file.system_id, record)

    def _elapsed(self) -> float:
        return time.monotonic() - self.started_wall_s

    # -- the end ---------------------------------------------------------------------------

    def _finish_stopped(self, stopped: str) -> None:
        """The partial report of a run stopped in flight: what was flown is not lost."""
        try:
            self._finish(stopped, stopped=stopped)
        except Exception as exc:  # noqa: BLE001 - the user asked to stop; say why there is no report
            print(f"ata-companion: no partial report: {exc}", file=sys.stderr)

    def _finish(self, ended: str | None, stopped: str | None = None) -> int:
        o = self.o
        wall_s = self._elapsed()
        t0 = self.tracker.t0_gps_s
        t_end_s = 0.0 if t0 is None or self.tracker.gps_now_s is None else self.tracker.gps_now_s - t0
        events = self.fleet.events()
        summary = summarise(
            o.mission, events, vehicles=o.vehicles, seed=o.seed, world=noise_summary(self.world),
            t_end_s=t_end_s, wall_s=wall_s, mode="sitl", stopped=stopped, lost=_lost(self.world, events),
        )
        logged = {c: agent_log_phase_walls(a.log_path) for c, a in enumerate(self.agents, start=1)}
        lags = self.fleet.lags(self.tracker.sim_at_wall, logged)
        run_info = {
            "ended": ended,
            "speedup_requested": "auto" if o.adaptive else (None if math.isinf(o.speedup) else o.speedup),
            "speedup_changes": self.speedups,  # (wall s, rate asked), under auto
            "speedup_achieved": round(t_end_s / (self.wall["flown"] - self.wall["triggered"]), 2)
            if "flown" in self.wall and self.wall["flown"] > self.wall["triggered"] else None,
            "wall_s": {k: round(v, 2) for k, v in self.wall.items()} | {"total": round(wall_s, 2)},
            "agent_lag_s": _lag_stats(lags),
            "ports": {"gcs": o.gcs_port, "autopilot": [o.companion_port(0), o.companion_port(o.vehicles - 1)],
                      "radar": [o.radar_port(0), o.radar_port(o.vehicles - 1)]},
            "autopilot": o.autopilot, "tick_hz": o.tick_hz, "setpoint_rate_hz": o.setpoint_rate_hz,
            "exit_codes": {c.name: c.exit_code() for c in self.group.children},
            "agents_exited_in_flight": self.exited_in_flight,
            "cpu_s": _cpu_summary(self.group.cpu_s),
        }
        (o.report_dir / "sitl.json").write_text(json.dumps(run_info, indent=2) + "\n", encoding="utf-8")  # linked by report.html
        t_s, xy_m = self.tracker.tracks()
        out = report.write_report(o.report_dir, o.mission, summary, events, t_s, xy_m, None, None)
        print(json.dumps({k: summary[k] for k in ("outcome", "reason", "allocation", "expected", "iterations",
                                                  "t_allocated_s", "t_on_station_s", "bound_s", "wall_s")}))
        allocation = "/".join(str(v) for v in summary["allocation"].values())
        achieved = run_info["speedup_achieved"]
        print(f"{stopped or summary['outcome']}: {allocation} after {summary['iterations']} iteration(s), "
              f"{t_end_s:.0f} s simulated in {wall_s:.0f} s wall"
              + (f" (x{achieved:g} in flight)" if achieved else "")
              + (f", agents' lag max {run_info['agent_lag_s']['max']:.2f} s" if lags else ""), file=sys.stderr)
        print(f"report: {out.resolve()}", file=sys.stderr)
        return 0 if summary["outcome"] == "allocated" and not self.exited_in_flight else 1


def _lost(world: World, events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The aircraft ``lost@PHASE`` took: the same world as ata-sitl's says which; its agent's
    ``link_lost`` says when (its autopilot went silent), its last phase record in what phase."""
    if world.lost is None:
        return []
    vehicle = world.lost.index + 1
    mine = [e for e in events if e.get("vehicle") == vehicle]
    silent = next((e for e in mine if e.get("event") == "link_lost"), None)
    if silent is None:
        return []
    phases = [e for e in mine if e.get("event") == "phase" and (e.get("t_s") or 0.0) <= (silent.get("t_s") or 0.0)]
    return [{"vehicle": vehicle, "t_s": silent.get("t_s"), "time_s": silent.get("time_s"),
             "phase": phases[-1]["new"] if phases else None}]


def files_of_an_earlier_run(log_dir: Path) -> list[Path]:
    """What a run before this one wrote in ``logs/``: the children's logs, the agents' event
    files and telemetry logs. Only those: everything in it went, whatever a user kept there."""
    names = {f"{name}.log" for name in ("sitl", "trigger")}
    for i in range(1, MAX_SYSTEM_ID + 1):
        agent = agent_name(i)
        names |= {f"{agent}.log", f"{agent}.events.jsonl", f"{agent}.tlog"}
    return [path for path in log_dir.glob("*") if path.name in names and path.is_file()]


MAX_SYSTEM_ID = 254
"""Aircraft system ids 1..254 (255 is the ground station's)."""


def agent_name(system_id: int) -> str:
    """The name of aircraft ``system_id``'s agent: its process, and its files in ``logs/``."""
    return f"agent-{system_id:03d}"


def _cpu_summary(cpu_s: dict[str, float]) -> dict[str, float]:
    agents = [v for k, v in cpu_s.items() if k.startswith("agent-")]
    out = {"sitl": cpu_s.get("sitl"), "trigger": cpu_s.get("trigger"),
           "agents_total": sum(agents), "agent_max": max(agents, default=None),
           "this_process": time.process_time()}
    return {k: None if v is None else round(v, 2) for k, v in out.items()}


def _lag_stats(lags: list[tuple[str, float]]) -> dict[str, Any] | None:
    """Median, 95th percentile and maximum of the agents' lag, overall and per phase change."""
    if not lags:
        return None

    def stats(values: list[float]) -> dict[str, float]:
        ordered = sorted(values)
        return {"median": round(statistics.median(ordered), 3), "p95": round(ordered[int(0.95 * (len(ordered) - 1))], 3),
                "max": round(ordered[-1], 3), "samples": len(ordered)}

    by_change: dict[str, list[float]] = {}
    for change, lag_s in lags:
        by_change.setdefault(change, []).append(lag_s)
    return stats([lag_s for _, lag_s in lags]) | {"by_phase_change": {k: stats(v) for k, v in by_change.items()}}


def _last_line(path: Path) -> str:
    try:
        lines = [line for line in path.read_text(encoding="utf-8", errors="replace").splitlines() if line.strip()]
    except OSError:
        return "(no log)"
    return lines[-1][-300:] if lines else "(empty log)"
