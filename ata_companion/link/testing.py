"""Stand-ins for tests and benchmarks: a scripted autopilot, a scripted machine, a settle helper.

``FakeAutopilot`` speaks MAVLink over one end of a ``memory_pair`` with a clock the test
moves (``advance``), so every timing in a test is autopilot time and no test sleeps. It
emulates just what the agent relies on: HEARTBEAT with modes and arming, SYSTEM_TIME (0 until
"GPS time" is available), streams that start only when asked, COMMAND_ACKs with scripted
refusals, body-frame velocity setpoints with a setpoint timeout, and Dubins kinematics.

``ScriptedMachine`` has the ``AtaMachine`` interface and a fixed script: wait for t0, fly a
gentle turn, then report an assignment.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass, field

from ata_companion.core.config import MissionSpec
from ata_companion.core.types import Assigned, Contacts, Failed, Output, OwnState, PhaseChanged, Setpoint
from ata_companion.link import translate
from ata_companion.link.autopilot import ARDUCOPTER, ARDUPLANE, PX4_MULTICOPTER, AutopilotProfile
from ata_companion.link.codec import Codec, MAVLinkMessage, mavlink
from ata_companion.link.transport import MemoryTransport

__all__ = ["FakeAutopilot", "ScriptedMachine", "settle"]

GPS_EPOCH_UNIX_S = 1_767_225_600.0  # 2026-01-01: "GPS time" of the fake's boot


async def settle(*transports: MemoryTransport, rounds: int = 200) -> None:
    """Let the event loop run until every given transport has been drained for a while."""
    quiet = 0
    for _ in range(rounds):
        await asyncio.sleep(0)
        if all(t.pending() == 0 for t in transports):
            quiet += 1
            if quiet >= 5:
                return
        else:
            quiet = 0


@dataclass
class FakeAutopilot:
    """A scripted autopilot on ``transport`` (see the module docstring)."""

    transport: MemoryTransport
    frame: translate.LocalFrame
    profile: AutopilotProfile = ARDUCOPTER
    system_id: int = 1
    boot_ms: int = 20_000
    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0
    speed_m_s: float = 0.0
    relative_alt_m: float = 30.0
    armed: bool = True
    custom_mode: int = -1
    gps_time_from_boot_ms: int = 0  # SYSTEM_TIME.time_unix_usec is 0 before this
    streams_until_asked: bool = False
    telemetry_rate_hz: float = 20.0
    refuse_mode_changes: int = 0  # answer TEMPORARILY_REJECTED this many times first
    ignore_commands: bool = False
    setpoints: list[tuple[int, MAVLinkMessage]] = field(default_factory=list)
    commands: list[MAVLinkMessage] = field(default_factory=list)
    timeouts: int = 0
    heard_companion_heartbeats: list[MAVLinkMessage] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.codec = Codec(self.system_id, 1)
        if self.custom_mode < 0:
            self.custom_mode = 5 if self.profile is ARDUCOPTER else 12 if self.profile is ARDUPLANE else PX4_MULTICOPTER.safe_mode
        self._streaming = not self.streams_until_asked
        self._last_setpoint_ms: int | None = None
        self._yaw_rate_enu = 0.0
        self._target_speed = self.speed_m_s
        self._target_heading: float | None = None
        self._next_ms: dict[str, int] = {}

    # -- the test's handles ----------------------------------------------------------------

    def set_mode(self, custom_mode: int) -> None:
        """A pilot (or a failsafe) changes the mode; the next HEARTBEAT says so at once."""
        self.custom_mode = custom_mode
        self.send_heartbeat()

    @property
    def in_guided(self) -> bool:
        return self.profile.in_guided(self.custom_mode)

    @property
    def gps_s(self) -> float:
        return GPS_EPOCH_UNIX_S + self.boot_ms * 1e-3

    def send(self, message: MAVLinkMessage) -> None:
        self.transport.send(self.codec.encode(message))

    def send_heartbeat(self) -> None:
        mav_type = mavlink.MAV_TYPE_FIXED_WING if self.profile.fixed_wing else mavlink.MAV_TYPE_QUADROTOR
        autopilot = mavlink.MAV_AUTOPILOT_PX4 if self.profile.firmware == "px4" else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self.send(mavlink.MAVLink_heartbeat_message(mav_type, autopilot, base, self.custom_mode, mavlink.MAV_STATE_ACTIVE, 3))

    def advance(self, dt_s: float) -> None:
        """Handle what the companion sent, move the aircraft ``dt_s``, emit due telemetry."""
        self.pump()
        self.boot_ms += round(dt_s * 1e3)
        self._check_timeout()
        self._move(dt_s)
        self._emit_due()

    def pump(self) -> None:
        while (data := self.transport.recv_nowait()) is not None:
            for message in self.codec.decode(data):
                self._handle(message)

    # -- behaviour ----------------------------------------------------------------------------

    def _emit_due(self) -> None:
        schedule = {"HEARTBEAT": 1000}
        if self._streaming:
            period_ms = round(1000 / self.telemetry_rate_hz)
            schedule.update(GLOBAL_POSITION_INT=period_ms, SYSTEM_TIME=500, GPS_RAW_INT=500)
        for name, period_ms in schedule.items():
            due = self._next_ms.get(name, 0)
            if self.boot_ms >= due:
                self._next_ms[name] = self.boot_ms + period_ms
                self._emit(name)

    def _emit(self, name: str) -> None:
        if name == "HEARTBEAT":
            self.send_heartbeat()
        elif name == "SYSTEM_TIME":
            usec = round(self.gps_s * 1e6) if self.boot_ms >= self.gps_time_from_boot_ms else 0
            self.send(mavlink.MAVLink_system_time_message(usec, self.boot_ms))
        elif name == "GPS_RAW_INT":
            self.send(mavlink.MAVLink_gps_raw_int_message(self.boot_ms * 1000, 3, 0, 0, 0, 100, 100, 0, 0, 12))
        elif name == "GLOBAL_POSITION_INT":
            f = translate.global_position_fields(self.frame, self.x_m, self.y_m, self.relative_alt_m,
                                                 self.heading_rad, self.speed_m_s, self.relative_alt_m)
            self.send(mavlink.MAVLink_global_position_int_message(
                self.boot_ms, f["lat"], f["lon"], f["alt"], f["relative_alt"], f["vx"], f["vy"], 0, f["hdg"]))

    def _ack(self, command: int, result: int) -> None:
        self.send(mavlink.MAVLink_command_ack_message(command, result, 0, 0, 191, 191))

    def _handle(self, message: MAVLinkMessage) -> None:
        kind = message.get_type()
        if kind == "HEARTBEAT":
            self.heard_companion_heartbeats.append(message)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self.setpoints.append((self.boot_ms, message))
            if self.in_guided:
                self._last_setpoint_ms = self.boot_ms
                self._target_speed = message.vx
                self._yaw_rate_enu = -message.yaw_rate
        elif kind == "COMMAND_INT":
            self.setpoints.append((self.boot_ms, message))
            if self.in_guided:
                if message.command == mavlink.MAV_CMD_GUIDED_CHANGE_SPEED:
                    self._target_speed = message.param2
                elif message.command == mavlink.MAV_CMD_GUIDED_CHANGE_HEADING:
                    self._target_heading = math.pi / 2 - math.radians(message.param2)
            self._ack(message.command, mavlink.MAV_RESULT_ACCEPTED if self.in_guided else mavlink.MAV_RESULT_FAILED)
        elif kind == "COMMAND_LONG":
            self.commands.append(message)
            if not self.ignore_commands:
                self._command(message)

    def _command(self, message: MAVLinkMessage) -> None:
        command = message.command
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            if self.refuse_mode_changes > 0:
                self.refuse_mode_changes -= 1
                self._ack(command, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
                return
            if self.profile.firmware == "px4":
                mode = (int(message.param2) << 16) | (int(message.param3) << 24)
                if (mode >> 16) & 0xFF == 6 and (self._last_setpoint_ms is None and not self._streamed_recently()):
                    self._ack(command, mavlink.MAV_RESULT_DENIED)  # OFFBOARD needs a stream first
                    return
            else:
                mode = int(message.param2)
            self._ack(command, mavlink.MAV_RESULT_ACCEPTED)
            self.set_mode(mode)
        elif command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            self._ack(command, mavlink.MAV_RESULT_ACCEPTED)
            if int(message.param1) == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
                self._emit("SYSTEM_TIME")
        elif command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._streaming = True
            self._ack(command, mavlink.MAV_RESULT_ACCEPTED)
        elif command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = message.param1 == 1.0
            self._ack(command, mavlink.MAV_RESULT_ACCEPTED)
        elif command == mavlink.MAV_CMD_NAV_TAKEOFF:
            self.relative_alt_m = message.param7
            self._ack(command, mavlink.MAV_RESULT_ACCEPTED)
        else:
            self._ack(command, mavlink.MAV_RESULT_UNSUPPORTED)

    def _streamed_recently(self) -> bool:
        recent = [ms for ms, m in self.setpoints if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        return len(recent) >= 2 and self.boot_ms - recent[-1] < 500

    def _check_timeout(self) -> None:
        if not self.in_guided or self._last_setpoint_ms is None or self.profile.fixed_wing:
            return
        if self.boot_ms - self._last_setpoint_ms > self.profile.setpoint_timeout_s * 1e3:
            self.timeouts += 1
            self._last_setpoint_ms = None
            self._target_speed = 0.0
            self._yaw_rate_enu = 0.0
            if self.profile.firmware == "px4":
                self.set_mode(PX4_MULTICOPTER.safe_mode)  # COM_OBL_ACT: hold

    def _move(self, dt_s: float) -> None:
        if self.profile.fixed_wing and self._target_heading is not None:
            error = math.remainder(self._target_heading - self.heading_rad, 2 * math.pi)
            self._yaw_rate_enu = max(-0.3, min(0.3, error))
        self.speed_m_s = self._target_speed
        self.heading_rad = math.remainder(self.heading_rad + self._yaw_rate_enu * dt_s, 2 * math.pi)
        self.x_m += self.speed_m_s * math.cos(self.heading_rad) * dt_s
        self.y_m += self.speed_m_s * math.sin(self.heading_rad) * dt_s

    def obstacle_scan(self, offsets_enu_m: list[tuple[float, float]], codec: Codec | None = None) -> bytes:
        """One radar datagram (docs/wire.md) for ENU offsets, stamped with the boot clock now."""
        codec = codec or Codec(self.system_id, mavlink.MAV_COMP_ID_OBSTACLE_AVOIDANCE)
        frames = []
        for track_id, (dx_m, dy_m) in enumerate(offsets_enu_m):
            frames.append(codec.encode(mavlink.MAVLink_obstacle_distance_3d_message(
                self.boot_ms, mavlink.MAV_DISTANCE_SENSOR_RADAR, mavlink.MAV_FRAME_LOCAL_NED, track_id,
                dy_m, dx_m, 0.0, 0.0, 1000.0)))
        if not frames:
            frames.append(codec.encode(mavlink.MAVLink_obstacle_distance_3d_message(
                self.boot_ms, mavlink.MAV_DISTANCE_SENSOR_RADAR, mavlink.MAV_FRAME_LOCAL_NED, 65535,
                math.nan, math.nan, math.nan, 0.0, 1000.0)))
        return b"".join(frames)


class ScriptedMachine:
    """The ``AtaMachine`` interface with a fixed script (for shell tests and benchmarks)."""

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


class ListSink:
    """An event sink that keeps the records (for assertions)."""

    def __init__(self) -> None:
        self.records: list[dict[str, object]] = []

    def emit(self, record: dict[str, object]) -> None:
        self.records.append(record)

    def names(self) -> list[str]:
        return [str(r["event"]) for r in self.records]

    def of(self, name: str) -> list[dict[str, object]]:
        return [r for r in self.records if r["event"] == name]


class AgentHarness:
    """An agent wired to a ``FakeAutopilot`` and a radar feed over memory links.

    ``await h.fly(seconds, dt_s)`` moves the autopilot's clock in steps of ``dt_s`` and lets
    the agent react after each step (``burst`` steps at a time model a speed-up the agent
    sees as bunched datagrams). Everything is driven by the test; nothing waits on a clock.
    """

    def __init__(self, mission: object, *, config: object | None = None, machine_factory: object = ScriptedMachine,
                 signing_key: bytes | None = None, **autopilot: object) -> None:
        from ata_companion.agent import Agent, AgentConfig

        self.mission = mission
        self.link_agent, self.link_ap = memory_pair_()
        self.radar_agent, self.radar_ap = memory_pair_()
        origin = mission.origin  # type: ignore[attr-defined]
        frame = translate.LocalFrame(origin.lat_deg, origin.lon_deg, origin.alt_m)
        self.ap = FakeAutopilot(self.link_ap, frame, **autopilot)  # type: ignore[arg-type]
        self.events = ListSink()
        self.agent = Agent(mission, self.link_agent, self.radar_agent,  # type: ignore[arg-type]
                           config=config or AgentConfig(), events=self.events,  # type: ignore[arg-type]
                           signing_key=signing_key, machine_factory=machine_factory)  # type: ignore[arg-type]
        self.gcs = Codec(255, 190)
        self.task: asyncio.Task[object] | None = None

    def start(self) -> None:
        self.task = asyncio.create_task(self.agent.run())

    async def settle(self) -> None:
        await settle(self.link_agent, self.link_ap, self.radar_agent)

    async def fly(self, seconds: float, dt_s: float = 0.05, *, burst: int = 1,
                  radar: list[tuple[float, float]] | None = None) -> None:
        steps = round(seconds / dt_s)
        for i in range(steps):
            self.ap.advance(dt_s)
            if radar is not None and i % 2 == 0:
                self.radar_ap.send(self.ap.obstacle_scan(radar))
            if (i + 1) % burst == 0:
                await self.settle()
            if self.task is not None and self.task.done():
                return
        await self.settle()

    async def until(self, condition: object, *, seconds: float = 30.0, dt_s: float = 0.05) -> None:
        """Fly until ``condition()`` holds; fail loudly if it does not within ``seconds``."""
        for _ in range(round(seconds / dt_s)):
            if condition():  # type: ignore[operator]
                return
            await self.fly(dt_s, dt_s)
        raise AssertionError(f"condition not met within {seconds} s of autopilot time")

    def trigger_frame(self, start_in_s: float = 2.0, *, trigger_id: int = 7, mission_hash: bytes | None = None,
                      codec: Codec | None = None, t0_gps_s: float | None = None) -> bytes:
        from ata_companion.link.trigger import Trigger, trigger_message

        t0 = self.ap.gps_s + start_in_s if t0_gps_s is None else t0_gps_s
        trigger = Trigger(t0, trigger_id, self.mission.hash_bytes if mission_hash is None else mission_hash)  # type: ignore[attr-defined]
        return (codec or self.gcs).encode(trigger_message(trigger))

    def send_trigger(self, start_in_s: float = 2.0, **kwargs: object) -> None:
        self.link_ap.send(self.trigger_frame(start_in_s, **kwargs))  # type: ignore[arg-type]

    async def finish(self, timeout_s: float = 10.0) -> object:
        assert self.task is not None
        self.agent.stop()
        for _ in range(round(timeout_s / 0.05)):
            if self.task.done():
                break
            await self.fly(0.05)
        return await asyncio.wait_for(self.task, timeout_s)


def memory_pair_() -> tuple[MemoryTransport, MemoryTransport]:
    from ata_companion.link.transport import memory_pair

    return memory_pair()
