"""The agent flown against the simulator's autopilots over memory links, on a simulated clock.

``AgentHarness`` wires one ``ata_companion.agent.Agent`` to one aircraft of a ``SitlServer`` in
memory mode (``sitl.ports.MemoryPorts``): the same autopilot emulation the UDP simulator runs,
with no sockets and no real time. Each ``step()`` hands the simulator what the agent sent,
ticks it once and hands the agent what the fleet sent; ``fly``/``until`` then let the agent's
event loop drain (``settle``) before the next tick, so every timing a test checks is
simulated autopilot time and no test sleeps.

What the agent sent is decoded into ``sent`` (setpoints, commands, heartbeats, each with the
simulated time the autopilot received it) and what its autopilot told it into ``heard``.
Faults the simulator does not model as such are link filters here: ``cut_link()`` (the
companion hears nothing), ``degrade_fix(fix_type)`` (GPS_RAW_INT reports a worse fix while
the estimator keeps publishing its position).

Assertions on event records go through ``ListSink``'s helpers (``names``, ``of``,
``values``), so a renamed record field is followed in one place.

Outside the product package on purpose: ``sitl`` never imports the agent, the agent's
``link`` package never imports the agent, and only this test code joins the two.
"""

from __future__ import annotations

import asyncio
import copy
from collections.abc import Callable
from typing import Any

from ata_companion.agent import Agent, AgentConfig
from ata_companion.core.config import MissionSpec
from ata_companion.core.types import Assigned, Contacts, Failed, Output, OwnState, PhaseChanged, Setpoint
from ata_companion.link.codec import Codec, MAVLinkMessage, mavlink
from ata_companion.link.transport import MemoryTransport, memory_pair
from ata_companion.link.trigger import Trigger, trigger_message
from sitl.autopilots import TIME_EPS_S, Autopilot
from sitl.config import SitlMission, parse_mission
from sitl.ports import MemoryPorts
from sitl.faults import NO_FAULTS, Faults
from sitl.server import SitlOptions, SitlServer

GPS_EPOCH_US = 1_767_225_600_000_000  # 2026-01-01: the simulated GPS clock at t = 0
GCS_PEER = ("memory-gcs", 0)
QUIET_ROUNDS = 8
"""Event-loop rounds with nothing left to read before the agent counts as settled: its
reactions (a supervisor woken by an event, a command resumed by its ACK) take a few."""
SETPOINT_KINDS = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET", "COMMAND_INT")


async def settle(*transports: MemoryTransport, rounds: int = 200) -> None:
    """Let the event loop run until the given transports have stayed drained for a while."""
    quiet = 0
    for _ in range(rounds):
        await asyncio.sleep(0)
        if all(t.pending() == 0 for t in transports):
            quiet += 1
            if quiet >= QUIET_ROUNDS:
                return
        else:
            quiet = 0


class ListSink:
    """An event sink that keeps the records, with the few questions tests ask of them."""

    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []
        self._arrived = asyncio.Event()

    def emit(self, record: dict[str, Any]) -> None:
        self.records.append(record)
        self._arrived.set()

    def names(self) -> list[str]:
        return [str(r["event"]) for r in self.records]

    def of(self, name: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r["event"] == name]

    def values(self, name: str, field: str) -> list[Any]:
        """``field`` of every ``name`` record, in order."""
        return [r[field] for r in self.of(name)]

    def vehicles(self, *, besides: tuple[str, ...] = ("started",)) -> set[Any]:
        """The aircraft (system ids) the records name (``started`` precedes identification)."""
        return {r["vehicle"] for r in self.records if r["event"] not in besides}

    async def wait(self, name: str, timeout_s: float = 5.0) -> None:
        """Until a ``name`` record arrives, for what the agent times on the wall clock (its
        link watchdog); the simulated clock stands still meanwhile."""

        async def arrival() -> None:
            while name not in self.names():
                self._arrived.clear()
                await self._arrived.wait()

        await asyncio.wait_for(arrival(), timeout_s)


class ScriptedMachine:
    """The ``AtaMachine`` interface with a fixed script: wait for t0, fly a gentle turn, then
    report an assignment ``assign_after_s`` later (for shell tests and benchmarks)."""

    assign_after_s = 5.0
    fail_reason: str | None = None

    def __init__(self, mission_spec: MissionSpec, t0_s: float) -> None:
        self.mission = mission_spec
        self.t0_s = t0_s
        self.phase = "waiting"
        self.states: list[OwnState] = []
        self.scans: list[Contacts] = []
        self.steps = 0

    @property
    def done(self) -> bool:
        return self.phase in ("on_station", "failed")

    def observe(self, item: OwnState | Contacts) -> None:
        if isinstance(item, OwnState):
            self.states.append(item)
        else:
            self.scans.append(item)

    def step(self, now_s: float) -> list[Output]:
        self.steps += 1
        out: list[Output] = []
        if self.phase == "waiting":
            if now_s < self.t0_s:
                return out
            out.append(self._to("transit", now_s, "t0 reached"))
        if self.phase == "transit" and now_s >= self.t0_s + self.assign_after_s:
            if self.fail_reason is not None:
                out.append(self._to("failed", now_s, self.fail_reason))
                out.append(Failed(now_s, 1, self.fail_reason))
            else:
                out.append(self._to("on_station", now_s, "slot taken"))
                out.append(Assigned(now_s, 1, self.mission.subtasks[0].id, 0, 1))
        out.append(Setpoint(now_s, self.mission.vehicle.cruise_speed_m_s, 0.05))
        return out

    def _to(self, new: str, now_s: float, reason: str) -> PhaseChanged:
        old, self.phase = self.phase, new
        return PhaseChanged(now_s, 1, old, new, reason)


class Traffic:
    """One direction of a MAVLink link, decoded, each message with the simulated time it crossed."""

    def __init__(self) -> None:
        self._codec = Codec()
        self.messages: list[tuple[float, MAVLinkMessage]] = []

    def record(self, t_s: float, data: bytes) -> None:
        for message in self._codec.decode(data, datagram=True):
            self.messages.append((t_s, message))

    def timed(self, *kinds: str) -> list[tuple[float, MAVLinkMessage]]:
        return [(t, m) for t, m in self.messages if m.get_type() in kinds]

    def of(self, *kinds: str) -> list[MAVLinkMessage]:
        return [m for t, m in self.messages if m.get_type() in kinds]

    def commands(self, *ids: int) -> list[MAVLinkMessage]:
        """COMMAND_LONGs, all or only those with the given command ids."""
        return [m for m in self.of("COMMAND_LONG") if not ids or m.command in ids]

    def setpoints(self) -> list[tuple[float, MAVLinkMessage]]:
        """Everything that commands motion: velocity, path and attitude targets, GUIDED_CHANGE_*."""
        return self.timed(*SETPOINT_KINDS)

    def times_s(self, kind: str) -> list[float]:
        return [t for t, _ in self.timed(kind)]


def sitl_mission(mission: Any, simulation: dict[str, Any] | None = None) -> SitlMission:
    """The simulator's reading of the agent's (resolved) mission document, with keys of its
    ``simulation`` block replaced (a scatter, a separation): the world the test needs, while
    the agent's mission, and so the trigger's hash, stays the file's."""
    document = copy.deepcopy(dict(mission.document))
    document.setdefault("simulation", {}).update(simulation or {})
    return parse_mission(document, mission.path)


class _SimulatedFlight:
    """What both harnesses share: a ``SitlServer`` as ``server`` and a ``fly(seconds)`` of their own."""

    server: SitlServer

    @property
    def now_s(self) -> float:
        """Simulated time since the simulator started."""
        return self.server.now_s

    async def until(self, condition: Callable[[], bool], *, seconds: float = 30.0) -> None:
        """Fly until ``condition()`` holds; fail loudly if it does not within ``seconds``."""
        for _ in range(round(seconds / self.server.tick_s)):
            if condition():
                return
            await self.fly(self.server.tick_s)
        raise AssertionError(f"condition not met within {seconds} s of simulated time")


class AgentHarness(_SimulatedFlight):
    """An agent on aircraft ``system_id`` of a simulated fleet (see the module docstring).

    ``autopilot``/``frame``/``start`` pick the simulator's firmware, airframe and start (air:
    armed, holding at altitude; ground: parked, disarmed); ``vehicles`` defaults to
    ``system_id`` (the others fly without an agent); ``simulation`` replaces keys of the
    mission's ``simulation`` block for the simulator only (``sitl_mission``). Boot delays are the simulator's own
    (GPS time after ``gps_time_delay_s``, estimator after ``estimator_delay_s``, each plus a
    seeded spread), so the agent meets the same refusals it meets on real firmware.
    """

    def __init__(
        self,
        mission: Any,
        *,
        autopilot: str = "ardupilot",
        frame: str | None = None,
        start: str = "air",
        system_id: int = 1,
        vehicles: int | None = None,
        tick_hz: float = 20.0,
        seed: int = 0,
        gps_time_delay_s: float = 2.5,
        estimator_delay_s: float = 4.0,
        simulation: dict[str, Any] | None = None,
        config: AgentConfig | None = None,
        machine_factory: Callable[[MissionSpec, float], Any] = ScriptedMachine,
        signing_key: bytes | None = None,
        faults: Faults = NO_FAULTS,
    ) -> None:
        self.mission = mission
        self.system_id = system_id
        self.ports = MemoryPorts()
        options = SitlOptions(
            vehicles=vehicles or system_id, seed=seed, autopilot=autopilot, frame=frame, start=start,
            tick_hz=tick_hz, gps_epoch_us=GPS_EPOCH_US, gps_time_delay_s=gps_time_delay_s,
            estimator_delay_s=estimator_delay_s, faults=faults,
        )
        self.server = SitlServer(sitl_mission(mission, simulation), options, ports=self.ports)
        self.link_agent, self.link_ap = memory_pair()
        self.radar_agent, self.radar_ap = memory_pair()
        self.events = ListSink()
        self.agent = Agent(mission, self.link_agent, self.radar_agent, config=config or AgentConfig(),
                           events=self.events, signing_key=signing_key, machine_factory=machine_factory)
        self.sent = Traffic()
        self.heard = Traffic()
        self.timeouts = 0
        self.task: asyncio.Task[Any] | None = None
        self._cut = False
        self._drop_sent: Callable[[bytes], bool] | None = None
        self._fix_type: int | None = None
        self._rewriter = Codec(system_id, mavlink.MAV_COMP_ID_AUTOPILOT1)
        self._gcs = Codec(255, 190)
        self._gcs_link: MemoryTransport | None = None  # the simulator's end, once a GCS exists

    # -- the aircraft -------------------------------------------------------------------------

    @property
    def vehicle(self) -> Autopilot:
        return self.server.vehicles[self.system_id - 1]

    @property
    def gps_s(self) -> float:
        """The simulated GPS clock now (what a ground station's trigger counts from)."""
        return self.vehicle.gps_time_us(self.server.now_s) * 1e-6

    def sim_s(self, gps_s: float) -> float:
        """A GPS time of this aircraft (a record's ``time_s``) as simulated time."""
        return gps_s - (self.gps_s - self.server.now_s)

    def true_state(self) -> dict[str, Any]:
        return self.server.true_state(self.system_id)

    def pilot_set_mode(self, mode_name: str) -> None:
        """The pilot's mode switch; the autopilot reports it in its next HEARTBEAT."""
        self.server.pilot_set_mode(self.system_id, mode_name)

    # -- link filters -------------------------------------------------------------------------

    def cut_link(self) -> None:
        """From now on the companion hears nothing from its autopilot (which still hears it)."""
        self._cut = True

    def restore_link(self) -> None:
        self._cut = False

    def lose_sent(self, drop: Callable[[bytes], bool] | None) -> None:
        """Datagrams from the companion for which ``drop`` says True never reach the autopilot."""
        self._drop_sent = drop

    def degrade_fix(self, fix_type: int | None) -> None:
        """GPS_RAW_INT reports ``fix_type`` (None: what the GPS really has)."""
        self._fix_type = fix_type

    def _to_agent(self, data: bytes) -> None:
        if self._cut:
            return
        if self._fix_type is not None:
            data = self._with_fix_type(data)
        self.heard.record(self.server.now_s, data)
        self.link_ap.send(data)

    def _with_fix_type(self, data: bytes) -> bytes:
        messages = self._rewriter.decode(data, datagram=True)
        if not any(m.get_type() == "GPS_RAW_INT" for m in messages):
            return data
        for message in messages:
            if message.get_type() == "GPS_RAW_INT":
                message.fix_type = self._fix_type
        return b"".join(self._rewriter.encode(m) for m in messages)

    # -- the ground station -----------------------------------------------------------------

    def ground_station(self) -> MemoryTransport:
        """A ground station's end of the simulator's GCS link; ``step()`` carries it from now on
        (until then whatever the fleet says to a ground station is dropped)."""
        station, self._gcs_link = memory_pair()
        return station

    def trigger_frame(self, start_in_s: float = 2.0, *, trigger_id: int = 7, mission_hash: bytes | None = None,
                      codec: Codec | None = None, t0_gps_s: float | None = None) -> bytes:
        t0 = self.gps_s + start_in_s if t0_gps_s is None else t0_gps_s
        trigger = Trigger(t0, trigger_id, self.mission.hash_bytes if mission_hash is None else mission_hash)
        return (codec or self._gcs).encode(trigger_message(trigger))

    def send_trigger(self, start_in_s: float = 2.0, **kwargs: Any) -> None:
        """Broadcast a trigger from the ground station: the simulator forwards it to every
        companion link, bytes unchanged, as ArduPilot's routing does."""
        self.server.from_gcs(self.trigger_frame(start_in_s, **kwargs), GCS_PEER)

    def send_on_companion_link(self, frame: bytes) -> None:
        """Bytes the companion receives as if its autopilot had forwarded them."""
        self.link_ap.send(frame)

    # -- the clock ----------------------------------------------------------------------------

    def step(self) -> None:
        """One tick: the agent's bytes into the simulator, the world on, the fleet's bytes out."""
        server = self.server
        i = self.system_id - 1
        while (data := self.link_ap.recv_nowait()) is not None:
            self.sent.record(server.now_s, data)
            if self._drop_sent is not None and self._drop_sent(data):
                continue  # lost on the way to the autopilot
            server.from_companion(i, data)
        gcs = self._gcs_link
        while gcs is not None and (data := gcs.recv_nowait()) is not None:
            server.from_gcs(data, GCS_PEER)
        deadline_s = self.vehicle.setpoint_deadline_s()
        start_s = server.now_s
        server.tick()
        if start_s <= deadline_s + TIME_EPS_S < server.now_s:
            self.timeouts += 1  # the autopilot's own setpoint timeout acted inside this tick
        for k in range(server.n):
            for data in self.ports.take_companion(k):
                if k == i:
                    self._to_agent(data)
            for data in self.ports.take_radar(k):
                if k == i:
                    self.radar_ap.send(data)
        for data in self.ports.take_gcs(GCS_PEER):
            if gcs is not None:
                gcs.send(data)

    async def settle(self) -> None:
        await settle(self.link_agent, self.radar_agent)

    def start(self) -> None:
        self.task = asyncio.create_task(self.agent.run())

    async def fly(self, seconds: float, *, burst: int = 1) -> None:
        """``seconds`` of simulated time; the agent reacts after every ``burst`` ticks (more than
        one models a speed-up the agent sees as bunched datagrams)."""
        steps = round(seconds / self.server.tick_s)
        for k in range(steps):
            self.step()
            if (k + 1) % burst == 0:
                await self.settle()
            if self.task is not None and self.task.done():
                return
        await self.settle()

    async def until_localised(self, *, seconds: float = 30.0) -> None:
        """Fly until the autopilot's estimator has a position. The simulator starts at boot;
        an aircraft already flying when its companion is triggered has long had one."""
        await self.until(lambda: self.vehicle.estimator_ready(self.now_s), seconds=seconds)

    async def until_event(self, name: str, *, seconds: float = 30.0) -> None:
        await self.until(lambda: name in self.events.names(), seconds=seconds)

    async def finish(self, timeout_s: float = 30.0) -> Any:
        """Stop the agent (Ctrl-C), flying on while it hands the aircraft back."""
        assert self.task is not None
        self.agent.stop()
        await self.until(self.task.done, seconds=timeout_s)
        return self.task.result()


class FleetHarness(_SimulatedFlight):
    """A whole fleet, each aircraft with its own agent (the real ``AtaMachine`` by default),
    against one ``SitlServer`` in memory: the ``--sitl`` demo without processes or sockets.

    Each agent has its own companion and radar links and its own ``ListSink`` (``events[k]``
    for system id k + 1) and ``Traffic`` of what it sent (``sent[k]``); ``track[k]`` holds where
    the aircraft truly was at every tick, ``(t_s, x_m, y_m)``. ``step``/``fly``/``until`` work as
    ``AgentHarness``'s, on the fleet's one simulated clock, and ``send_trigger`` broadcasts one
    trigger to every companion link.
    """

    def __init__(
        self,
        mission: Any,
        vehicles: int,
        *,
        autopilot: str = "ardupilot",
        frame: str | None = None,
        tick_hz: float = 20.0,
        seed: int = 0,
        simulation: dict[str, Any] | None = None,
        config: AgentConfig | None = None,
        machine_factory: Callable[[MissionSpec, float], Any] | None = None,
    ) -> None:
        self.mission = mission
        self.ports = MemoryPorts()
        options = SitlOptions(vehicles=vehicles, seed=seed, autopilot=autopilot, frame=frame, start="air",
                              tick_hz=tick_hz, gps_epoch_us=GPS_EPOCH_US, gps_time_delay_s=2.5,
                              estimator_delay_s=4.0)
        self.server = SitlServer(sitl_mission(mission, simulation), options, ports=self.ports)
        self.links = [memory_pair() for _ in range(vehicles)]
        self.radars = [memory_pair() for _ in range(vehicles)]
        self.events = [ListSink() for _ in range(vehicles)]
        self.sent = [Traffic() for _ in range(vehicles)]
        self.track: list[list[tuple[float, float, float]]] = [[] for _ in range(vehicles)]
        extra = {} if machine_factory is None else {"machine_factory": machine_factory}
        self.agents = [
            Agent(mission, link[0], radar[0], config=config or AgentConfig(exit_when_done=True), events=sink, **extra)
            for link, radar, sink in zip(self.links, self.radars, self.events)
        ]
        self.tasks: list[asyncio.Task[Any]] = []
        self._gcs = Codec(255, 190)

    @property
    def n(self) -> int:
        return self.server.n

    @property
    def gps_s(self) -> float:
        return self.server.vehicles[0].gps_time_us(self.server.now_s) * 1e-6

    def send_trigger(self, start_in_s: float = 2.0, *, trigger_id: int = 7) -> None:
        trigger = Trigger(self.gps_s + start_in_s, trigger_id, self.mission.hash_bytes)
        self.server.from_gcs(self._gcs.encode(trigger_message(trigger)), GCS_PEER)

    def step(self) -> None:
        server = self.server
        for k, (_, link_ap) in enumerate(self.links):
            while (data := link_ap.recv_nowait()) is not None:
                self.sent[k].record(server.now_s, data)
                server.from_companion(k, data)
        server.tick()
        xs, ys = server.fleet.x_m.tolist(), server.fleet.y_m.tolist()
        for k in range(server.n):
            self.track[k].append((server.now_s, xs[k], ys[k]))
            for data in self.ports.take_companion(k):
                self.links[k][1].send(data)
            for data in self.ports.take_radar(k):
                self.radars[k][1].send(data)
        self.ports.take_gcs(GCS_PEER)

    async def settle(self) -> None:
        await settle(*(link for link, _ in self.links), *(radar for radar, _ in self.radars))

    def start(self) -> None:
        self.tasks = [asyncio.create_task(agent.run()) for agent in self.agents]

    @property
    def done(self) -> bool:
        return bool(self.tasks) and all(task.done() for task in self.tasks)

    async def fly(self, seconds: float) -> None:
        for _ in range(round(seconds / self.server.tick_s)):
            self.step()
            await self.settle()
            if self.done:
                return

    async def until_all(self, name: str, *, seconds: float = 30.0) -> None:
        """Until every agent has emitted a ``name`` record."""
        await self.until(lambda: all(name in sink.names() for sink in self.events), seconds=seconds)

    async def finish(self, timeout_s: float = 30.0) -> list[Any]:
        """Stop every agent still running and fly on while they hand back; their results."""
        for agent, task in zip(self.agents, self.tasks):
            if not task.done():
                agent.stop()
        await self.until(lambda: self.done, seconds=timeout_s)
        return [task.result() for task in self.tasks]
