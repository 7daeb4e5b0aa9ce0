"""One aircraft: the ATA machine driven over MAVLink, with the autopilot always in charge.

The agent is a thin shell (in the manner of aioquic's asyncio wrapper): every decision about
the allocation is the machine's, every decision about safety stays the autopilot's. Tasks:

- link reader: decodes the autopilot link, folds it into an ``AutopilotView``, and on every
  advance of the autopilot's clock runs one control tick (feed the fix, step the machine when
  the pacer says so, send the setpoint). Ticks ride on telemetry stamped in autopilot time,
  so pacing holds at any SITL speed-up and stops by itself when the link goes quiet, letting
  the autopilot's own setpoint timeout (GUID_TIMEOUT, COM_OF_LOSS_T) take over;
- radar reader: hands each scan to the machine;
- supervisor: identity, stream requests, GPS time, the trigger, engaging (arm, take off,
  GUIDED/OFFBOARD, each retried while the autopilot says "not yet"), the link watchdog, and
  the hand-back on exit;
- heartbeat: the companion's own HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER, component 191);
- planner: once, at start, every curve's plan in a worker thread (``prepare_every_curve``), so no
  control tick of the flight stops to compute one (a stalled setpoint stream is PX4's
  offboard failsafe after COM_OF_LOSS_T).

The agent never fights the pilot: once the autopilot leaves GUIDED/OFFBOARD (a pilot, a
failsafe) it stops commanding on that very message, reports it, and only resumes if the mode
is selected again by someone else.
"""

from __future__ import annotations

import asyncio
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import IO, Any, Protocol

from ata_companion.core.altitude import climb_rate_m_s
from ata_companion.core.config import MissionSpec
from ata_companion.core.machine import prepare_every_curve
from ata_companion.core.types import Assigned, Contacts, Failed, Setpoint
from ata_companion.driver import CoreFailure, Driver, MachineLike, Pacer
from ata_companion.errors import CommandRejected, LinkError
from ata_companion.link import autopilot as ap
from ata_companion.link import fw_path, translate
from ata_companion.link.codec import COMPANION_COMPONENT_ID, Codec, MAVLinkMessage, mavlink, param_set_message
from ata_companion.link.connection import MavConnection
from ata_companion.link.logs import system_logger
from ata_companion.link.radar import MavlinkRadar, RadarPort
from ata_companion.link.statustext import StatusText, status_lines
from ata_companion.link.streams import StreamKeeper
from ata_companion.link.telemetry import AutopilotView, ClockAdvanced, Identified, ModeChanged, Rebooted, Unsupported
from ata_companion.link.transport import Transport
from ata_companion.link.trigger import Trigger, TriggerFilter, parse_trigger
from ata_companion.records import record

__all__ = ["Agent", "AgentConfig", "AgentResult", "JsonLinesSink", "MissionLike"]

STREAM_BEFORE_SWITCH_S = 1.0
STREAM_BEFORE_SWITCH_SETPOINTS = 5
"""PX4 needs a > 2 Hz setpoint stream before OFFBOARD: this long, and this many sent."""

HAND_BACK_ACK_TIMEOUT_S = 0.5
HAND_BACK_RETRY_S = 4.0
"""The hand-back's mode change is resent for this long (ACKs every half second): on a link that
loses 30 % each way, eight round trips all fail once in two hundred hand-backs, and a stopped
agent still exits within the 5 s a supervisor (the --sitl demo, systemd's default is longer)
gives it after SIGTERM. If all are lost the autopilot's own GUIDED timeout takes over."""

PATH_LEAD_PERIODS = 0.5
"""A PX4 fixed wing's path is drawn this many setpoint periods ahead of the fix: each line holds
until the next replaces it (measured against the emulator: -1 % of the commanded turn rate
without the lead, +1 % with it, the fix's own way to the agent and back included)."""

BLIND_LIMIT_S = 3.0
"""No fresh fix for this long (autopilot time) and the agent stops commanding (``fix_lost``):
its setpoints would be steered from where the aircraft was, so the autopilot's own timeout
(GUID_TIMEOUT, COM_OF_LOSS_T) and its own GPS failsafes take over until fixes return
(``fix_restored``). Longer than the 2 s outages of the ``sensors`` profile, flown through."""

RESTORE_ATTEMPTS = 4
"""How many echoes of FW_AIRSPD_TRIM the agent waits for the operator's value in (each set
itself resent until answered): an echo of its own last speed can arrive first."""

SILENT_AUTOPILOT_WALL_S = 10.0
"""No autopilot HEARTBEAT for this long after the start and the agent says so once (a link to
the wrong port, --connect and --radar swapped): it waited without a word."""

EXIT_INTERNAL_ERROR = 3
"""Exit status when the agent's own code failed (it handed the aircraft back first)."""


class MissionLike(Protocol):
    spec: MissionSpec
    origin: Any  # .lat_deg, .lon_deg, .alt_m
    hash_bytes: bytes


class EventSink(Protocol):
    def emit(self, record: dict[str, Any]) -> None: ...


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """How one agent runs. Rates and ages count in autopilot time unless named ``_wall_s``."""

    setpoint_rate_hz: float = 10.0
    # Position rate asked of the autopilot; None = the setpoint rate. Ticks ride on telemetry,
    # so it must not be slower; every fix beyond one per tick is decoded for nothing.
    telemetry_rate_hz: float | None = None
    system_id: int | None = None  # None = learn it from the autopilot's HEARTBEAT
    altitude_m: float | None = None  # above home; None = hold the altitude found at engagement
    max_trigger_late_s: float = 5.0
    exit_when_done: bool = False
    link_timeout_wall_s: float = 3.0
    command_retry_wall_s: float = 60.0  # GUIDED / arming refused while the estimator settles, or ACKs lost

    @property
    def position_rate_hz(self) -> float:
        return self.setpoint_rate_hz if self.telemetry_rate_hz is None else self.telemetry_rate_hz

    def __post_init__(self) -> None:
        if self.setpoint_rate_hz < 4.0:
            raise ValueError("setpoint_rate_hz must be at least 4 Hz (PX4 needs > 2 Hz with margin)")
        if self.system_id is not None and not 0 < self.system_id < 255:
            raise ValueError(f"system id must be 1..254, not {self.system_id}")


@dataclass(frozen=True, slots=True)
class AgentResult:
    outcome: str  # assigned, failed, stopped, released, error (an internal error)
    subtask_id: str | None = None
    reason: str = ""

    @property
    def exit_code(self) -> int:
        if self.outcome == "error":
            return EXIT_INTERNAL_ERROR
        return 0 if self.outcome in ("assigned", "stopped") else 1


class JsonLinesSink:
    """Events as JSON lines on a text stream (flushed per line: ``tail -f`` must see them)."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        self._stream = stream if stream is not None else sys.stdout

    def emit(self, rec: dict[str, Any]) -> None:
        self._stream.write(json.dumps(rec, default=_json_default) + "\n")
        self._stream.flush()


class Agent:
    """One aircraft's companion (see the module docstring)."""

    def __init__(
        self,
        mission: MissionLike,
        link: Transport,
        radar: Transport | RadarPort | None,
        *,
        config: AgentConfig = AgentConfig(),
        events: EventSink | None = None,
        signing_key: bytes | None = None,
        machine_factory: Callable[[MissionSpec, float], MachineLike] | None = None,
    ) -> None:
        if machine_factory is None:
            from ata_companion.core.machine import AtaMachine

            machine_factory = AtaMachine
        self.mission = mission
        self.config = config
        self._events = events or JsonLinesSink()
        self._machine_factory = machine_factory
        origin = mission.origin
        self.view = AutopilotView(translate.LocalFrame(origin.lat_deg, origin.lon_deg, origin.alt_m),
                                  system_id=config.system_id)
        self.log = system_logger("ata_companion.agent", lambda: self.view.system_id)
        self.conn = MavConnection(link, Codec(config.system_id or 0, COMPANION_COMPONENT_ID), self.log)
        if radar is None or isinstance(radar, MavlinkRadar) or not hasattr(radar, "recv"):
            self.radar: RadarPort | None = radar  # type: ignore[assignment]
        else:
            self.radar = MavlinkRadar(radar, self.view.time, lambda: self.view.system_id, self.log)  # type: ignore[arg-type]
        self._triggers = TriggerFilter(mission.hash_bytes, signing_key=signing_key,
                                       max_late_s=config.max_trigger_late_s)
        self._pacer = Pacer(1.0 / config.setpoint_rate_hz)  # setpoints out; the driver paces the machine
        self._gate = ap.CommandGate()
        self.driver: Driver | None = None
        self._successor: Driver | None = None  # a re-trigger's run, waiting for its t0
        self.trigger: Trigger | None = None
        self._pending_trigger: MAVLinkMessage | None = None
        self._setpoint: Setpoint | None = None
        self._hold_alt_m: float | None = None
        self._fed_fix_ms: int | None = None
        self._streaming = False  # PX4: setpoints flow before OFFBOARD is asked for
        self._autopilot_params: dict[str, float] = {}  # the profile's engage_params, as read
        self._path_gain_1_s = fw_path.gain_from_params({})
        self._path_lead_s = PATH_LEAD_PERIODS / config.setpoint_rate_hz
        self._airspeed_written = False  # PX4 fixed wing: FW_AIRSPD_TRIM is ours until put back
        self._restore_task: asyncio.Future[None] | None = None  # confirming it after a release
        self._engaged = False
        self._released = False
        self._claimed = False  # the agent itself armed the aircraft or asked for its guided mode
        self._engaging = False  # between t0's first setpoint and engaged: a mode change may be a takeover
        self._takeoff_alt_m: float | None = None  # the take-off asked for while engaging, if any
        self._taken_over: str | None = None  # the mode someone else chose while the agent was engaging
        self._result: AgentResult | None = None
        self._internal_error: str | None = None  # set once: the agent hands back and exits
        self._status = StatusText()  # the operator's lines, through the autopilot
        self._bad_input: dict[str, int] = {}  # messages the view could not take, by type
        self._autopilots_logged = 0  # how many autopilot system ids the log has named
        self._time_steps = 0  # the time map's steps and dropped samples, as last logged
        self._time_outliers = 0
        self._wake = asyncio.Event()
        self._wake_on_tick = True  # False while the supervisor waits on nothing the clock moves
        self._stop = asyncio.Event()
        self._last_heard_wall_s: float | None = None
        self._last_fix_wall_s: float | None = None
        self._streams = StreamKeeper(self._stream_rates_hz())  # which streams to ask for again
        self._link_lost = False
        self._started_wall_s = 0.0  # wall time ``run`` began
        self._silence_reported = False  # the "no autopilot heard" warning, said once
        self._link_closed: str | None = None  # why the autopilot link ended for good (the agent then exits non-zero)
        self._fix_fed_s: float | None = None  # autopilot time of the last fresh fix fed to the machine
        self._blind = False  # no fresh fix for BLIND_LIMIT_S: not commanding
        self.setpoints_sent = 0
        self.plans_prepared: int | None = None  # how many curve plans ``_prepare_plans`` made, once done
        self._plans_not_prepared: str | None = None  # why ``_prepare_plans`` gave up, if it did

    # -- public ----------------------------------------------------------------------------

    @property
    def machine(self) -> MachineLike | None:
        return None if self.driver is None else self.driver.machine

    def stop(self) -> None:
        """Ask the agent to hand the aircraft back to its autopilot and return (Ctrl-C)."""
        self._stop.set()
        self._wake.set()

    async def run(self) -> AgentResult:
        self._started_wall_s = _wall_s()
        tasks: list[asyncio.Task[None]] = []
        self._emit("started", mission=self.mission.spec.name)
        try:
            async with asyncio.TaskGroup() as group:
                tasks.append(group.create_task(self._read_link()))
                tasks.append(group.create_task(self._read_radar()))
                tasks.append(group.create_task(self._heartbeat()))
                tasks.append(group.create_task(self._prepare_plans()))
                group.create_task(self._supervise(tasks))
        finally:
            if self.view.system_id is not None:
                for message in self._status.flush():  # the last lines (failed, handed back) were still queued
                    self.conn.send(message)
            self.conn.close()
            if hasattr(self.radar, "close"):
                self.radar.close()  # type: ignore[union-attr]
        assert self._result is not None
        return self._result

    # -- events ------------------------------------------------------------------------------

    def _emit(self, event: str, **fields: Any) -> None:
        """One record (``ata_companion.records``) of the agent's own, stamped with its clock."""
        t0_s = None if self.trigger is None else self.trigger.t0_gps_s
        self._write(record(event, self.view.system_id, self.view.time.now_s, t0_s, **fields))

    def _on_record(self, rec: dict[str, Any]) -> None:
        """A record of the machine's, from the driver."""
        kind = rec["event"]
        if kind == "phase":
            self.log.info("phase %s -> %s (%s)", rec["old"], rec["new"], rec["reason"])
        elif kind == "assigned":
            self.log.info("assigned to %s", rec["subtask_id"])
        elif kind == "failed":
            self.log.warning("allocation failed: %s", rec["reason"])
        self._write(rec)

    def _write(self, rec: dict[str, Any]) -> None:
        try:
            self._events.emit(rec)
        except Exception:
            self.log.exception("writing an event failed; carrying on")
        for severity, text in status_lines(self.view.system_id, rec):
            self._status.say(severity, text)
        self._send_status()

    def _send_status(self) -> None:
        """Due STATUSTEXT lines to the autopilot, which forwards them to the ground station."""
        if self.view.system_id is None:
            return
        for message in self._status.due(_wall_s()):
            self.conn.send(message)

    # -- internal errors ---------------------------------------------------------------------

    def _fail_internal(self, exc: BaseException) -> None:
        """A bug in the machine or in the agent itself: stop commanding, say so, hand back.

        Setpoints stop at once (the autopilot's own timeout would only take over seconds
        later); the supervisor then puts the autopilot in its safe mode and the agent exits
        non-zero. Never silent, never carried on past.
        """
        if self._internal_error is not None:
            return
        reason = str(exc) if isinstance(exc, CoreFailure) else f"internal error: {type(exc).__name__}: {exc}"
        if not reason.startswith("internal error"):
            reason = f"internal error: {reason}"
        self._internal_error = reason
        self._gate.reset()
        self.log.error("%s; handing the aircraft back", reason, exc_info=exc)
        iteration = getattr(self.machine, "iteration", None)
        self._emit("failed", iteration=iteration if isinstance(iteration, int) else None, reason=reason)
        self._wake.set()

    # -- link reader and the control tick --------------------------------------------------

    async def _read_link(self) -> None:
        try:
            await self.conn.run(self._on_message)
        except LinkError as exc:
            # A TCP peer that hung up, a serial port that failed: nothing reopens it here, and an
            # agent left running deaf would never be restarted. Exit non-zero instead (systemd's
            # Restart=on-failure starts it again on a fresh link; a re-trigger recovers the flight).
            self.log.error("autopilot link closed: %s", exc)
            self._link_closed = str(exc) or type(exc).__name__
            self._wake.set()

    def _on_message(self, message: MAVLinkMessage) -> None:
        """Every autopilot message. Input the view cannot take is counted and logged once per
        type (a malformed packet is an event, not a crash); anything that fails after that is
        the agent's own bug and ends the flight loudly (``_fail_internal``)."""
        if self._internal_error is not None:
            return
        kind = message.get_type()
        if kind == "TUNNEL":
            self._guarded(self._on_tunnel, message)
            return
        try:
            events = self.view.feed(message)
        except Exception:
            count = self._bad_input.get(kind, 0)
            self._bad_input[kind] = count + 1
            if count == 0:
                self.log.exception("could not read %s from the autopilot (logged once per type)", kind)
            return
        self._guarded(self._on_view_events, message, events)

    def _note_time_samples(self) -> None:
        """Log each GPS time step the time map took, and the first time sample it dropped
        (``TimeMap``: a SYSTEM_TIME or a message's boot stamp that jumped and was not confirmed)."""
        time = self.view.time
        if time.steps != self._time_steps:
            self._time_steps = time.steps
            self.log.warning("GPS time stepped (two SYSTEM_TIME samples agreeing): offset now %.3f s", time.offset_s or 0.0)
        if time.outliers and not self._time_outliers:
            self.log.warning("a time sample that jumped and was not confirmed by the next: dropped "
                             "(logged once; %d so far)", time.outliers)
        self._time_outliers = time.outliers

    def _guarded(self, handler: Callable[..., None], *args: Any) -> None:
        try:
            handler(*args)
        except Exception as exc:
            self._fail_internal(exc)

    def _on_view_events(self, message: MAVLinkMessage, events: list[Any]) -> None:
        if self.view.is_from_autopilot(message):
            self._last_heard_wall_s = _wall_s()
            self._keep_streams(message)
            if self._link_lost:
                self._wake.set()  # the watchdog reports the link back at once
            if message.get_type() == "GLOBAL_POSITION_INT":
                self._last_fix_wall_s = self._last_heard_wall_s
            self._note_time_samples()
        if message.get_type() == "HEARTBEAT" and len(self.view.autopilots_heard) > self._autopilots_logged:
            self._autopilots_logged = len(self.view.autopilots_heard)
            if self._autopilots_logged > 1 and self.config.system_id is None:
                self.log.warning("autopilots %s heard on this link: without --system-id the agent will not take control",
                                 ", ".join(map(str, sorted(self.view.autopilots_heard))))
        for event in events:
            if isinstance(event, Identified):
                self.conn.codec.system_id = event.system_id
                self.log.info("autopilot found: %s", event.profile.name)
                self._emit("identified", profile=event.profile.name)
                self._check_speed_slew(event.profile)
                self._request_streams()
                self._wake.set()
            elif isinstance(event, Unsupported):
                self.log.error("unsupported autopilot %d / type %d", event.autopilot, event.mav_type)
                self._emit("unsupported", autopilot=event.autopilot, mav_type=event.mav_type)
            elif isinstance(event, ModeChanged):
                self._on_mode_changed(event)
            elif isinstance(event, Rebooted):
                self.log.warning("autopilot rebooted; waiting for GPS time again")
                self._emit("autopilot_rebooted")
                self._streams.forget()
                self._request_streams()
            elif isinstance(event, ClockAdvanced):
                self._tick(event.now_s)

    def _on_mode_changed(self, event: ModeChanged) -> None:
        profile = self.view.profile
        assert profile is not None
        name = profile.mode_name(event.new_custom_mode)
        self.log.info("mode %s", name)
        left = event.old_custom_mode is not None and profile.in_guided(event.old_custom_mode)
        if self._engaging and not self._engage_mode_expected(profile, event.new_custom_mode):
            self._taken_over = name  # ``_until`` ends the engagement: the pilot or a failsafe has the aircraft
        elif left and not profile.in_guided(event.new_custom_mode) and self._engaged:
            self._engaged = False
            self._streaming = False
            self._released = True
            self.log.warning("autopilot left %s for %s: not commanding any more",
                             profile.mode_name(profile.guided_mode), name)
            self._emit("released", mode=name)
            self._put_back_airspeed()
        elif profile.in_guided(event.new_custom_mode) and self._released:
            if self._restore_task is not None:
                self._restore_task.cancel()  # the agent's speed is the one to fly again
            self._released = False
            self._engaged = True
            self._emit("resumed", mode=name)
        self._wake.set()

    def _tick(self, now_s: float) -> None:
        if self._wake_on_tick:
            self._wake.set()
        if self._pending_trigger is not None:
            message, self._pending_trigger = self._pending_trigger, None
            self._on_tunnel(message)
        successor = self._successor
        if successor is not None and now_s >= successor.t0_s:
            self.driver, self._successor = successor, None
        driver = self.driver
        if driver is None:
            return
        fix_ms = self.view.position_boot_ms
        if fix_ms is not None and fix_ms != self._fed_fix_ms:
            state = self.view.own_state()
            if state is not None:
                self._fed_fix_ms = fix_ms
                self._fix_fed_s = now_s
                for listener in self._listeners():
                    listener.feed(state)
                if self._blind:
                    self._blind = False
                    self.log.info("fresh fixes again")
                    self._emit("fix_restored")
        was_done = driver.done
        if driver.tick(now_s) is not None and self._setpoint is None:
            self._wake.set()  # the supervisor engages on the first setpoint
        self._setpoint = driver.setpoint
        if driver.done and not was_done:
            self._wake.set()
        if self._pacer.due(now_s):
            self._command(now_s)
        self._send_status()

    def _commanding(self) -> bool:
        profile = self.view.profile
        if profile is None or self._released or self._internal_error is not None:
            return False
        if self._engaged:
            return self.view.in_guided
        return self._streaming and profile.stream_before_switch

    def _command(self, now_s: float) -> None:
        profile = self.view.profile
        if profile is None or not self._commanding():
            self._gate.reset()  # whoever commands next starts from a full command
            return
        if self._fix_fed_s is not None and now_s - self._fix_fed_s > BLIND_LIMIT_S:
            if not self._blind:
                self._blind = True
                self._gate.reset()
                self.log.error("no fresh position fix for %.1f s: not commanding until one comes", now_s - self._fix_fed_s)
                self._emit("fix_lost", seconds=round(now_s - self._fix_fed_s, 3))
            return
        setpoint = self._setpoint or ap.hold_setpoint(profile, now_s)
        heading_rad = self._track_rad()
        boot_ms = self.view.time.latest_boot_ms
        if setpoint is None or heading_rad is None or boot_ms is None or self.view.system_id is None:
            return
        for message in ap.setpoint_messages(profile, self.view.system_id, setpoint, time_boot_ms=boot_ms,
                                            heading_rad=heading_rad, climb_m_s=self._climb_m_s(),
                                            altitude_m=self._altitude_target_m(), fix=self.view.global_fix,
                                            home_amsl_m=self.view.home_amsl_m, path_gain_1_s=self._path_gain_1_s,
                                            path_lead_s=self._path_lead_s):
            if self._gate.admit(message, now_s):
                self.conn.send(message)
        if self._engaged:  # a PX4 fixed wing's speed is a parameter its own modes fly too: ours only in OFFBOARD
            speed = ap.airspeed_message(profile, self.view.system_id, setpoint.speed_m_s)
            if speed is not None and self._gate.admit(speed, now_s):
                self.conn.send(speed)
                self._airspeed_written = True
        self.setpoints_sent += 1

    def _put_back_airspeed(self) -> None:
        """The operator's FW_AIRSPD_TRIM back at once (the mode flying now uses it), then confirmed
        by the autopilot's echo in the background: one lost PARAM_SET on a lossy link left RTL or
        the pilot's mode flying the spacing law's last speed until the agent exited, and by
        default it does not. Taking control again cancels the confirmation."""
        restore = self._airspeed_to_restore()
        if restore is None:
            return
        self.conn.send(param_set_message(*restore))
        if self._restore_task is None or self._restore_task.done():
            self._restore_task = asyncio.ensure_future(self._restore_airspeed())
            self._restore_task.add_done_callback(self._restore_done)

    def _restore_done(self, task: asyncio.Future[None]) -> None:
        if not task.cancelled() and task.exception() is not None:
            self._fail_internal(task.exception())  # type: ignore[arg-type]

    def _airspeed_to_restore(self) -> tuple[int, str, float] | None:
        """(system id, parameter, the operator's value) while the agent's airspeed is in the autopilot, else None."""
        profile, system_id = self.view.profile, self.view.system_id
        if not self._airspeed_written or profile is None or profile.airspeed_param is None or system_id is None:
            return None
        original = self._autopilot_params.get(profile.airspeed_param)
        return None if original is None else (system_id, profile.airspeed_param, original)

    def _track_rad(self) -> float | None:
        """Where the aircraft is going: its course over ground when moving, else its heading.

        ArduPlane's heading command is a course over ground; built on the nose's heading it
        would be off by the crab angle in a crosswind.
        """
        state = self.view.own_state()
        if state is not None and state.course_rad is not None:
            return state.course_rad
        return self.view.heading_rad

    def _altitude_target_m(self) -> float | None:
        """Where to fly in height, above home: the mission's altitude plan for this phase
        (``core.altitude``: a layer where paths cross, the band on the curves), else the
        altitude held since engagement."""
        plan = self.mission.spec.altitude
        machine = self.machine
        if plan is not None and machine is not None and self.view.system_id is not None:
            target_m = plan.target_m(self.view.system_id, machine.phase, bool(getattr(machine, "following_curve", False)))
            if target_m is not None:
                return target_m
        return self._hold_alt_m

    def _climb_m_s(self) -> float:
        """The climb rate a multirotor is sent, by the same law the lockstep harness flies."""
        if self.view.relative_alt_m is None:
            return 0.0
        return climb_rate_m_s(self._altitude_target_m(), self.view.relative_alt_m)

    def _check_speed_slew(self, profile: ap.AutopilotProfile) -> None:
        """Warn when the firmware slews its speed setpoint slower than the mission says.

        The machine takes the airspeed its autopilot flies from the mission
        (``vehicle.speed_slew_m_s2``), and the plan's polish gain and windows follow from it
        (``plan.polish_gain_1_s``), the same on every aircraft, so the agent cannot adapt them
        to its own autopilot alone: it tells the operator, whose mission then needs the key.
        """
        slew = ap.unplanned_speed_slew_m_s2(profile, self.mission.spec.vehicle)
        if slew is None:
            return
        declared = self.mission.spec.vehicle.speed_slew_m_s2
        said = "unset (at once)" if declared is None else f"{declared:g} m/s^2"
        self.log.warning("%s moves its speed setpoint at %g m/s^2 but the mission's vehicle.speed_slew_m_s2 is %s: "
                         "its slews read as wind, the spacing law chases them and the fleet may fly "
                         "curve after curve; set "
                         "vehicle.speed_slew_m_s2: %g in every aircraft's mission", profile.name, slew, said, slew)

    # -- the trigger ---------------------------------------------------------------------------

    def _on_tunnel(self, message: MAVLinkMessage) -> None:
        if not self.view.time.ready:
            self._pending_trigger = message  # judged once GPS time is known
            return
        verdict = self._triggers.check(message, self.view.time.now_s)
        if verdict is None:
            return
        if verdict.trigger is None:
            copy = parse_trigger(message)
            if self.trigger is not None and copy is not None and copy.trigger_id == self.trigger.trigger_id:
                # the sender's repeat copies of the trigger this agent took: expected, not news
                self.log.debug("trigger %08x: a repeat copy (%s)", copy.trigger_id, verdict.reason)
                return
            self.log.warning("trigger ignored: %s", verdict.reason)
            self._emit("trigger_ignored", reason=verdict.reason)
            return
        trigger = verdict.trigger
        if self._released:
            # The pilot (or a failsafe) has the aircraft: a new run would fly in the machine's head
            # only, and report an assignment nobody flies. GUIDED/OFFBOARD handed back first, then
            # a re-trigger, is the recovery.
            self.log.warning("trigger %08x ignored: released, the pilot has the aircraft", trigger.trigger_id)
            self._emit("trigger_ignored", reason="released: the pilot has the aircraft")
            return
        if self.trigger is not None and trigger.t0_gps_s <= self.trigger.t0_gps_s:
            self.log.warning("trigger %08x ignored: it starts before the run it would replace", trigger.trigger_id)
            self._emit("trigger_ignored", reason="starts no later than the run in progress")
            return
        restart = self.trigger is not None
        machine = self._machine_factory(self.mission.spec, trigger.t0_gps_s)
        driver = Driver(machine, vehicle=self.view.system_id or 0, t0_s=trigger.t0_gps_s,
                        control_period_s=self.mission.spec.ata.control_period_s,
                        limits=self.mission.spec.vehicle, emit=self._on_record)
        self.trigger = trigger
        if restart:
            self._successor = driver  # the run in progress steers until the new t0 (``_tick``)
            assert self.driver is not None
            self.driver.mute()  # ... but it has nothing more to say
        else:
            self.driver = driver
        self.log.info("trigger %08x accepted: t0 = %.3f%s", trigger.trigger_id, trigger.t0_gps_s,
                      " (a new run from where the aircraft is)" if restart else "")
        if self._plans_not_prepared is not None:
            self.log.warning("trigger accepted without the curve plans prepared ahead (%s): the machine builds "
                             "each on the control loop when the fleet moves to it, and a stall there of "
                             "COM_OF_LOSS_T or GUID_TIMEOUT drops the aircraft into its failsafe",
                             self._plans_not_prepared)
        elif self.plans_prepared is None:
            self.log.warning("trigger accepted while the curve plans are still being prepared: the thread "
                             "building them holds the interpreter away from the control loop at times, and "
                             "a stall of COM_OF_LOSS_T or GUID_TIMEOUT drops the aircraft into its failsafe; "
                             "start the agent well before the trigger (the 'plans_prepared' record says when)")
        self._emit("trigger", trigger_id=trigger.trigger_id, t0_s=trigger.t0_gps_s)
        self._wake.set()

    # -- radar ------------------------------------------------------------------------------

    async def _read_radar(self) -> None:
        if self.radar is None:
            return
        try:
            if isinstance(self.radar, MavlinkRadar):
                await self.radar.run(self._on_scan)
            else:
                async for scan in self.radar:
                    self._on_scan(scan)
        except LinkError as exc:
            self.log.error("radar link closed: %s", exc)
        except Exception as exc:
            self._fail_internal(exc)

    def _on_scan(self, scan: Contacts) -> None:
        if self._internal_error is None:
            for listener in self._listeners():
                self._guarded(listener.feed, scan)

    def _listeners(self) -> list[Driver]:
        """The run in progress and a re-trigger's, which must know where the aircraft is at its t0."""
        return [d for d in (self.driver, self._successor) if d is not None]

    # -- heartbeat and streams -----------------------------------------------------------

    async def _prepare_plans(self) -> None:
        """Every curve's plan, in a worker thread, before the machine needs it (``prepare_every_curve``).

        Off the event loop, the link, the radar and the setpoints go on meanwhile; if t0 comes
        first, the machine computes what it needs itself, as it would without this.
        """
        started_s = time.perf_counter()
        try:
            made = await asyncio.to_thread(prepare_every_curve, self.mission.spec)
        except Exception as exc:  # noqa: BLE001 - a plan that fails here fails in the machine too, and is reported there
            self.log.warning("curve plans not prepared ahead (%s): each is computed when the fleet moves to it", exc)
            self._plans_not_prepared = str(exc) or type(exc).__name__
            self._emit("plans_not_prepared", reason=self._plans_not_prepared)
            return
        wall_s = time.perf_counter() - started_s
        self.plans_prepared = made
        self.log.info("%d curve plans prepared ahead in %.2f s", made, wall_s)
        self._emit("plans_prepared", curves=made, wall_s=round(wall_s, 3))

    async def _heartbeat(self) -> None:
        try:
            await self._beat()
        except Exception as exc:
            self._fail_internal(exc)

    async def _beat(self) -> None:
        while True:
            if self.view.system_id is not None:
                self.conn.send(mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                    mavlink.MAV_STATE_ACTIVE, 3))
                if self.view.profile is not None and self.view.time.latest_boot_ms is None:
                    self._request_streams()  # ArduPilot streams nothing until asked
                self._send_status()  # also when no telemetry ticks (the lines queued then)
            await asyncio.sleep(1.0)

    def _keep_streams(self, message: MAVLinkMessage) -> None:
        """Note the stream heard; ask again for any the link lost (``link.streams``)."""
        boot_ms = self.view.time.latest_boot_ms
        if boot_ms is None:
            return
        self._streams.heard(message.get_msgId(), boot_ms)
        for msg_id in self._streams.due(boot_ms):
            self._request_stream(msg_id)

    def _request_streams(self) -> None:
        """Ask for every stream the view reads (after identification, after a reboot)."""
        if self.view.system_id is None:
            return
        boot_ms = self.view.time.latest_boot_ms
        for msg_id in self._streams.rates_hz:
            self._request_stream(msg_id)
            if boot_ms is not None:
                self._streams.asked(msg_id, boot_ms)

    def _request_stream(self, msg_id: int) -> None:
        target = self.view.system_id
        if target is None:
            return
        self.conn.send(mavlink.MAVLink_command_long_message(
            target, mavlink.MAV_COMP_ID_AUTOPILOT1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
            float(msg_id), 1e6 / self._streams.rates_hz[msg_id], 0, 0, 0, 0, 0))

    def _stream_rates_hz(self) -> dict[int, float]:
        """Only what the view reads, at the rate it needs: each frame costs a wake and a decode.

        Position drives the ticks (one per setpoint); ATTITUDE only stands in for an unknown
        ``hdg``; GPS_RAW_INT withholds a degraded fix within half a second; SYSTEM_TIME feeds a
        smoothed offset between two clocks that do not drift apart in a second.
        """
        return {
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.config.position_rate_hz,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: 2.0,
            mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
        }

    # -- supervisor ------------------------------------------------------------------------

    async def _supervise(self, others: list[asyncio.Task[None]]) -> None:
        try:
            try:
                self._result = await self._fly()
            except _InternalError:
                self._result = await self._hand_back(AgentResult("error", reason=self._internal_error or ""))
            except _LinkClosed:
                reason = f"autopilot link closed: {self._link_closed}"
                final = None if self.driver is None else self.driver.final
                if isinstance(final, Assigned):
                    reason += f" (after the assignment to {final.subtask_id})"
                self._emit("failed", iteration=None, reason=reason)
                self._result = await self._hand_back(AgentResult("failed", reason=reason))
            except Exception as exc:  # a bug in the supervisor itself: the same loud hand-back
                self._fail_internal(exc)
                self._result = await self._hand_back(AgentResult("error", reason=self._internal_error or ""))
        finally:
            for task in others:
                task.cancel()

    async def _fly(self) -> AgentResult:
        if not await self._until(lambda: self.view.profile is not None):
            return AgentResult("stopped", reason="stopped before an autopilot was heard")
        if not await self._until(lambda: self.view.time.ready):
            return AgentResult("stopped", reason="stopped before GPS time")
        self._emit("waiting_trigger")
        if not await self._until(lambda: self.driver is not None):
            return AgentResult("stopped", reason="stopped before the trigger")
        try:
            if not await self._engage():
                return await self._hand_back(AgentResult("stopped", reason="stopped while engaging"))
        except _TakenOver:
            self._let_go_of_engagement()
        except _Stopped:
            return await self._hand_back(AgentResult("stopped", reason="stopped while engaging"))
        except CommandRejected as exc:
            self._emit("failed", iteration=None, reason=f"could not take control: {exc}")
            return await self._hand_back(AgentResult("failed", reason=str(exc)))
        except _EngageFailed as exc:
            self._emit("failed", iteration=None, reason=str(exc))
            return await self._hand_back(AgentResult("failed", reason=str(exc)))
        stopped = not await self._until(
            lambda: self.config.exit_when_done and self.driver is not None and self.driver.done and self._successor is None,
            on_tick=False,
        )
        final = None if self.driver is None else self.driver.final
        if isinstance(final, Assigned):
            result = AgentResult("assigned", final.subtask_id)
        elif isinstance(final, Failed):
            result = AgentResult("failed", reason=final.reason)
        else:
            result = AgentResult("stopped" if stopped else "released", reason="stopped before an outcome")
        return await self._hand_back(result)

    async def _until(self, condition: Callable[[], bool], *, on_tick: bool = True) -> bool:
        """Wait for ``condition`` (re-checked on every wake); False if stopped first.

        Also the link watchdog: no autopilot message for ``link_timeout_wall_s`` is reported
        once as ``link_lost`` (commanding has already stopped: ticks need telemetry).
        ``on_tick=False`` is for a condition the clock alone cannot make true (the flight's
        end, set off by its own wake): then only events and a 2 Hz wall timer wake it, not
        every control tick.
        """
        self._wake_on_tick = on_tick
        try:
            while True:
                if self._taken_over is not None and self._engaging:
                    raise _TakenOver  # before the condition: a mode reached after a takeover is not ours
                if condition():
                    return True
                if self._internal_error is not None:
                    raise _InternalError
                if self._link_closed is not None:
                    raise _LinkClosed
                if self._stop.is_set():
                    return False
                self._wake.clear()
                try:
                    await asyncio.wait_for(self._wake.wait(), 0.5)
                except TimeoutError:
                    pass
                self._watch_link()
                self._watch_identification()
        finally:
            self._wake_on_tick = True

    def _watch_identification(self) -> None:
        """Say once if no autopilot has been heard ``SILENT_AUTOPILOT_WALL_S`` after the start."""
        if self.view.profile is not None or self._silence_reported or _wall_s() - self._started_wall_s < SILENT_AUTOPILOT_WALL_S:
            return
        self._silence_reported = True
        heard = self.conn.received
        hint = ("nothing at all: is the autopilot streaming to this address?" if heard == 0 else
                f"{heard} frames, none an autopilot's HEARTBEAT: is this the autopilot's port, not the radar's, "
                "and its system id the one configured?")
        self.log.warning("no autopilot heard on the link in %.0f s: %s", SILENT_AUTOPILOT_WALL_S, hint)

    def _watch_link(self) -> None:
        heard = self._last_heard_wall_s
        if heard is None:
            return
        silent = _wall_s() - heard > self.config.link_timeout_wall_s
        if silent and not self._link_lost:
            self._link_lost = True
            self._pacer.reset()
            self._gate.reset()
            self.log.error("autopilot link lost: no message for %.1f s", self.config.link_timeout_wall_s)
            self._emit("link_lost")
        elif not silent and self._link_lost:
            self._link_lost = False
            self.log.info("autopilot link back")
            self._emit("link_restored")

    async def _engage(self) -> bool:
        """Take control at t0: take off if needed, then GUIDED/OFFBOARD. False if stopped.

        From the first setpoint on, a mode change the agent did not ask for
        (``_engage_mode_expected``) is the pilot or a failsafe taking the aircraft:
        ``_TakenOver`` ends the engagement wherever it is (a climb, a retried command, PX4's
        stream before the switch), no command of the engagement is resent after it, and the
        agent does not switch the aircraft back.
        """
        profile = self.view.profile
        assert profile is not None and self.view.system_id is not None
        if not await self._until(lambda: self._setpoint is not None):
            return False
        self._engaging, self._taken_over, self._takeoff_alt_m = True, None, None
        try:
            return await self._take_control(profile)
        finally:
            self._engaging = False

    def _engage_mode_expected(self, profile: ap.AutopilotProfile, custom_mode: int) -> bool:
        """Whether a mode reached while engaging is the agent's doing: its guided mode, or the
        firmware's own take-off once the agent asked for one (PX4: TAKEOFF, then LOITER at the
        take-off altitude). Anything else, the mode flown at t0 included (the pilot switching
        back to it), is a takeover; so is PX4's LOITER below the take-off altitude (a pilot's
        HOLD, a failsafe's) and a take-off that goes on to a mission (COM_TAKEOFF_ACT)."""
        if profile.in_guided(custom_mode):
            return True
        target_m = self._takeoff_alt_m
        if target_m is None:
            return False
        if custom_mode in profile.takeoff_modes:
            return True
        return custom_mode in profile.takeoff_done_modes and (self.view.relative_alt_m or 0.0) >= 0.9 * target_m

    async def _take_control(self, profile: ap.AutopilotProfile) -> bool:
        self._check_one_autopilot()
        await self._check_firmware(profile)
        if not self.view.airborne and not self.view.in_guided:
            await self._take_off(profile)
        await self._read_engage_params(profile)
        self._hold_alt_m = self.config.altitude_m if self.config.altitude_m is not None else self.view.relative_alt_m
        if profile.stream_before_switch:
            # PX4 takes OFFBOARD only over a live stream: a second of it, and setpoints really sent
            # (none go out while the autopilot has no position to tick them).
            self._streaming = True
            start_s = self.view.time.now_s or 0.0
            sent = self.setpoints_sent
            if not await self._until(lambda: (self.view.time.now_s or 0.0) - start_s >= STREAM_BEFORE_SWITCH_S
                                     and self.setpoints_sent - sent >= STREAM_BEFORE_SWITCH_SETPOINTS):
                return False
        if not self.view.in_guided:
            await self._set_mode(profile.guided_mode)
        if not await self._until(lambda: self.view.in_guided):
            return False
        self._engaged = True
        self._streaming = True
        self._emit("engaged", mode=profile.mode_name(profile.guided_mode))
        return True

    def _check_one_autopilot(self) -> None:
        """Without ``--system-id`` the agent flies the first autopilot it heard; with others on
        the link (forwarded over a shared radio network) that may be a neighbour's, which it
        would then command through its own autopilot. So it does not take control on that guess."""
        heard = self.view.autopilots_heard
        if self.config.system_id is None and len(heard) > 1:
            ids = ", ".join(map(str, sorted(heard)))
            raise _EngageFailed(f"heard autopilots {ids} on this link and no --system-id: set it to this aircraft's "
                                "(SYSID_THISMAV on ArduPilot, MAV_SYS_ID on PX4)")

    async def _check_firmware(self, profile: ap.AutopilotProfile) -> None:
        """Engage only a firmware whose offboard takes this profile's setpoints (PX4 fixed wing:
        1.15, the first with offboard path following); unknown counts as too old."""
        if profile.min_version is None:
            return
        assert self.view.system_id is not None
        wanted = ".".join(map(str, profile.min_version))
        try:
            version = await self.conn.request_message(self.view.system_id, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        except LinkError as exc:
            raise _EngageFailed(f"could not read the firmware version ({profile.name} needs {wanted} or later): {exc}") from None
        major, minor, patch = ap.firmware_version(int(version.flight_sw_version))
        if (major, minor) < profile.min_version:
            raise _EngageFailed(f"firmware {major}.{minor}.{patch} is too old: {profile.name} needs {wanted} or later")
        self.log.info("firmware %d.%d.%d", major, minor, patch)

    async def _read_engage_params(self, profile: ap.AutopilotProfile) -> None:
        """The parameters this airframe is flown with (PX4 fixed wing: FW_AIRSPD_TRIM, which the
        agent must be able to put back, or it does not engage; NPFG's tuning, else its defaults)."""
        assert self.view.system_id is not None
        for name in profile.engage_params:
            try:
                self._autopilot_params[name] = await self.conn.param(self.view.system_id, name)
            except LinkError as exc:
                if name == profile.airspeed_param:
                    raise _EngageFailed(f"could not read {name}, which the agent would have to restore: {exc}") from None
                self.log.warning("could not read %s (%s); assuming PX4's default", name, exc)
        self._path_gain_1_s = fw_path.gain_from_params(self._autopilot_params)
        if profile.airspeed_param is not None:
            self.log.info("%s is %.2f: the agent sets it in %s and puts it back when it lets go",
                          profile.airspeed_param, self._autopilot_params[profile.airspeed_param],
                          profile.mode_name(profile.guided_mode))

    async def _restore_airspeed(self) -> None:
        """Put the operator's airspeed parameter back, confirmed by the autopilot's echo."""
        restore = self._airspeed_to_restore()
        if restore is None:
            return
        system_id, name, original = restore
        if self._link_closed is not None:
            self.log.error("could not put %s back to %.2f: the link is closed; set it by hand", name, original)
            return
        echoed = math.nan
        for _ in range(RESTORE_ATTEMPTS):
            try:
                echoed = await self.conn.param(system_id, name, original)
            except LinkError as exc:
                self.log.error("could not put %s back to %.2f: %s; set it by hand", name, original, exc)
                return
            # An echo of the agent's own last speed may still be on its way: only the value asked for confirms.
            if abs(echoed - original) <= 1e-4 * max(1.0, abs(original)):
                self._airspeed_written = False
                self.log.info("%s put back to %.2f", name, original)
                return
        self.log.error("could not put %s back to %.2f: the autopilot still reports %.2f; set it by hand",
                       name, original, echoed)

    async def _take_off(self, profile: ap.AutopilotProfile) -> None:
        altitude_m = self.config.altitude_m
        if not profile.can_take_off:
            raise _EngageFailed("a fixed-wing aircraft must already be flying at t0")
        if altitude_m is None:
            raise _EngageFailed("on the ground and no altitude configured (--altitude-m)")
        if profile.guided_before_arming:
            await self._set_mode(profile.guided_mode)
        self._claimed = True
        await self._command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), done=lambda: self.view.armed)
        self._emit("armed")
        self._takeoff_alt_m = altitude_m
        await self._command_long(mavlink.MAV_CMD_NAV_TAKEOFF, ap.takeoff_params(profile, altitude_m, self.view.home_amsl_m))
        self._emit("taking_off", altitude_m=altitude_m)
        await self._until(lambda: (self.view.relative_alt_m or 0.0) >= 0.9 * altitude_m)

    async def _set_mode(self, custom_mode: int) -> None:
        profile = self.view.profile
        assert profile is not None
        self._claimed = self._claimed or custom_mode == profile.guided_mode
        command, params = ap.set_mode_command(profile, custom_mode)
        await self._command_long(command, params, done=lambda: self.view.custom_mode == custom_mode)

    async def _command_long(self, command: int, params: tuple[float, ...], *, done: Callable[[], bool] | None = None) -> None:
        """An engagement's command, retried as ``conn.command_long`` does, but never resent after
        a takeover (a resend with its ACK lost would switch the pilot's mode back), nor once the
        autopilot shows it ``done`` (the mode asked for, say) with only its ACK lost."""
        assert self.view.system_id is not None

        def wanted() -> bool:
            return self._taken_over is None and not (done is not None and done())

        await self.conn.command_long(self.view.system_id, command, params,
                                     retry_for_s=self.config.command_retry_wall_s,
                                     retry_wait=self._autopilot_sleep, resend_while=wanted)
        if self._taken_over is not None and self._engaging:
            raise _TakenOver

    async def _autopilot_sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of autopilot time (or, if its clock stalls, of wall time)."""
        start_s = self.view.time.now_s
        deadline_wall_s = _wall_s() + seconds
        if start_s is None:
            await asyncio.sleep(seconds)
            return
        if self._stop.is_set():
            raise _Stopped
        await self._until(lambda: (self.view.time.now_s or start_s) - start_s >= seconds
                          or _wall_s() >= deadline_wall_s and self._link_lost)

    def _let_go_of_engagement(self) -> None:
        """The pilot or a failsafe chose a mode while the agent was engaging: released, as after
        engaging (on ArduPilot, GUIDED selected again resumes), and nothing is handed back."""
        self._claimed = False
        self._streaming = False
        self._released = True
        self.log.warning("%s chosen while engaging: not taking control", self._taken_over)
        self._emit("released", mode=self._taken_over)

    async def _hand_back(self, result: AgentResult) -> AgentResult:
        """Leave the aircraft to its autopilot: LOITER (ArduPilot) or HOLD (PX4), if we had it,
        or had put it in its guided mode or armed it while engaging (a failure on the way must
        not leave a copter armed in GUIDED on a dead setpoint stream)."""
        had_control = (self._engaged or self._claimed) and self.view.in_guided
        self._claimed = False
        self._engaged = False
        self._streaming = False
        profile = self.view.profile
        if had_control and profile is not None and self._link_closed is not None:
            name = profile.mode_name(profile.safe_mode)
            self.log.error("could not hand back to %s: the link is closed; the autopilot's own timeout acts", name)
            self._emit("hand_back_failed", mode=name, reason="autopilot link closed")
        elif had_control and profile is not None:
            name = profile.mode_name(profile.safe_mode)
            try:
                assert self.view.system_id is not None
                command, params = ap.set_mode_command(profile, profile.safe_mode)
                ack = await self.conn.command_long(self.view.system_id, command, params,
                                                   ack_timeout_s=HAND_BACK_ACK_TIMEOUT_S, attempts=3,
                                                   retry_for_s=HAND_BACK_RETRY_S, resend_while=lambda: self.view.in_guided)
                if ack is None and self.view.custom_mode != profile.safe_mode:
                    chosen = profile.mode_name(self.view.custom_mode or 0)
                    self.log.warning("%s chosen while the agent handed back: left as it is", chosen)
                    self._emit("released", mode=chosen)
                else:
                    self._emit("handed_back", mode=name)
            except (CommandRejected, LinkError) as exc:
                self.log.error("could not hand back to %s: %s", name, exc)
                self._emit("hand_back_failed", mode=name, reason=str(exc))
        if self._restore_task is not None and not self._restore_task.done():
            await asyncio.wait([self._restore_task])  # the release's confirmation, not a second one beside it
        await self._restore_airspeed()
        self._emit("stopped", outcome=result.outcome, reason=result.reason)
        return result


class _EngageFailed(Exception):
    pass


class _InternalError(Exception):
    """The agent's own code failed (``Agent._fail_internal`` has the reason): hand back now."""


class _LinkClosed(Exception):
    """The autopilot link ended for good (``Agent._read_link``)."""


class _TakenOver(Exception):
    """The pilot or a failsafe chose a mode while the agent was engaging (``Agent._engage``)."""


class _Stopped(Exception):
    """Stop was asked while a command was being retried."""


def _wall_s() -> float:
    return asyncio.get_running_loop().time()


def _json_default(value: object) -> object:
    if isinstance(value, bytes):
        return value.hex()
    return str(value)
