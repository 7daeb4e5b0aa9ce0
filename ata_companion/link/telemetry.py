"""What the companion knows about its autopilot, folded from the messages it hears.

Sans-I/O: ``feed(message)`` updates the view and returns what changed as small events the
agent reacts to. The view learns the aircraft's system id from the first autopilot
HEARTBEAT (unless one is configured, in which case everything else is ignored), picks the
profile, keeps the time map, and decides whether the latest fix is good enough to feed the
machine: a stale or degraded fix is withheld, and the machine's own safeguards handle the
silence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ata_companion.core.types import OwnState
from ata_companion.link import translate
from ata_companion.link.autopilot import ARMED_FLAG, AutopilotProfile, detect_profile, is_autopilot_heartbeat
from ata_companion.link.codec import AUTOPILOT_COMPONENT_ID, GCS_SYSTEM_ID, MAVLinkMessage, mavlink
from ata_companion.link.timebase import TimeMap

__all__ = [
    "AutopilotView",
    "ClockAdvanced",
    "Identified",
    "ModeChanged",
    "Rebooted",
    "Unsupported",
]

#: A fix older than this (autopilot time) is stale and not given to the machine.
MAX_FIX_AGE_S = 1.0
GPS_FIX_3D = mavlink.GPS_FIX_TYPE_3D_FIX


@dataclass(frozen=True, slots=True)
class Identified:
    """First autopilot HEARTBEAT: our system id and the profile to fly with."""

    system_id: int
    profile: AutopilotProfile


@dataclass(frozen=True, slots=True)
class Unsupported:
    """An autopilot HEARTBEAT for an airframe no profile covers."""

    system_id: int
    autopilot: int
    mav_type: int


@dataclass(frozen=True, slots=True)
class ModeChanged:
    old_custom_mode: int | None
    new_custom_mode: int


@dataclass(frozen=True, slots=True)
class ClockAdvanced:
    """The autopilot's clock moved forward (a time-stamped message arrived)."""

    now_s: float


@dataclass(frozen=True, slots=True)
class Rebooted:
    """``time_boot_ms`` jumped back: the autopilot restarted; time is void until SYSTEM_TIME."""


ViewEvent = Identified | Unsupported | ModeChanged | ClockAdvanced | Rebooted


class AutopilotView:
    """The companion's picture of its one autopilot."""

    def __init__(self, frame: translate.LocalFrame, *, system_id: int | None = None) -> None:
        if system_id is not None and not 0 < system_id < GCS_SYSTEM_ID:
            raise ValueError(f"system id must be 1..254, not {system_id}")
        self._frame = frame
        self.system_id: int | None = system_id
        self.profile: AutopilotProfile | None = None
        self.time = TimeMap()
        self.custom_mode: int | None = None
        self.armed = False
        self.landed_state: int | None = None
        self.relative_alt_m: float | None = None
        self.home_amsl_m: float | None = None
        self.gps_fix_type: int | None = None
        self._yaw_ned_rad: float | None = None
        self._position: MAVLinkMessage | None = None
        self._position_t_s: float | None = None
        self._converted: tuple[tuple[object, float, float | None], OwnState | None] | None = None
        self.heartbeats = 0
        self.autopilots_heard: set[int] = set()
        """Every autopilot system id heard on this link, the configured one's or not: ArduPilot
        forwards other systems' HEARTBEATs to every channel, so on a shared radio network a
        companion hears its neighbours' autopilots too (``Agent`` refuses to take control on a
        first-come guess among several)."""

    def is_from_autopilot(self, message: MAVLinkMessage) -> bool:
        return (
            self.system_id is not None
            and message.get_srcSystem() == self.system_id
            and message.get_srcComponent() == AUTOPILOT_COMPONENT_ID
        )

    def feed(self, message: MAVLinkMessage) -> list[ViewEvent]:
        kind = message.get_type()
        events: list[ViewEvent] = []
        if kind == "HEARTBEAT":
            self._heartbeat(message, events)
            return events
        if not self.is_from_autopilot(message):
            return events
        boot_ms = getattr(message, "time_boot_ms", None)
        if boot_ms is not None and kind != "SYSTEM_TIME":
            reboots = self.time.reboots
            advanced = self.time.on_boot_ms(int(boot_ms))
            if self.time.held:
                return events  # a stamp that jumped, not confirmed yet: not this message's to use
            if self.time.reboots != reboots:
                events.append(Rebooted())
                self._position = None
            now_s = self.time.now_s
            if advanced and now_s is not None:
                events.append(ClockAdvanced(now_s))
        if kind == "SYSTEM_TIME":
            was_ready = self.time.ready
            reboots = self.time.reboots
            self.time.on_system_time(message.time_unix_usec, message.time_boot_ms)
            if self.time.reboots != reboots:
                events.append(Rebooted())
                self._position = None
            if self.time.ready and not was_ready:
                events.append(ClockAdvanced(self.time.now_s))  # type: ignore[arg-type]
        elif kind == "GLOBAL_POSITION_INT":
            self._position = message
            self._position_t_s = None
            self.relative_alt_m = translate.relative_alt_m(message)
            self.home_amsl_m = translate.home_amsl_m(message)
        elif kind == "ATTITUDE":
            self._yaw_ned_rad = float(message.yaw) if math.isfinite(message.yaw) else None
        elif kind == "GPS_RAW_INT":
            self.gps_fix_type = int(message.fix_type)
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = int(message.landed_state)
        return events

    def _heartbeat(self, message: MAVLinkMessage, events: list[ViewEvent]) -> None:
        if not is_autopilot_heartbeat(message):
            return
        source = message.get_srcSystem()
        if message.get_srcComponent() != AUTOPILOT_COMPONENT_ID or source == GCS_SYSTEM_ID:
            return
        self.autopilots_heard.add(source)
        if self.system_id is not None and source != self.system_id:
            return
        if self.profile is None:
            profile = detect_profile(message)
            if profile is None:
                events.append(Unsupported(source, int(message.autopilot), int(message.type)))
                return
            self.system_id = source
            self.profile = profile
            events.append(Identified(source, profile))
        self.heartbeats += 1
        self.armed = bool(message.base_mode & ARMED_FLAG)
        if message.custom_mode != self.custom_mode:
            events.append(ModeChanged(self.custom_mode, int(message.custom_mode)))
            self.custom_mode = int(message.custom_mode)

    @property
    def in_guided(self) -> bool:
        return self.profile is not None and self.custom_mode is not None and self.profile.in_guided(self.custom_mode)

    @property
    def airborne(self) -> bool:
        if not self.armed:
            return False
        if self.landed_state not in (None, mavlink.MAV_LANDED_STATE_UNDEFINED):
            return self.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
        return self.relative_alt_m is not None and self.relative_alt_m > 2.0

    @property
    def heading_rad(self) -> float | None:
        state = self.own_state(max_age_s=math.inf)
        return None if state is None else state.heading_rad

    @property
    def global_fix(self) -> translate.GlobalFix | None:
        """The latest fix as the autopilot reported it (global setpoints start there), however old:
        commands only go out on ticks that fresh telemetry drives."""
        heading_rad = self.heading_rad
        if self._position is None or heading_rad is None:
            return None
        return translate.global_fix(self._position, heading_rad)

    @property
    def position_boot_ms(self) -> int | None:
        return None if self._position is None else int(self._position.time_boot_ms)

    def own_state(self, max_age_s: float = MAX_FIX_AGE_S) -> OwnState | None:
        """The latest fix as an OwnState, or None if there is none, it is stale or degraded."""
        message = self._position
        now_s = self.time.now_s
        if message is None or now_s is None:
            return None
        if self.gps_fix_type is not None and self.gps_fix_type < GPS_FIX_3D:
            return None
        t_s = self.time.to_gps_s(int(message.time_boot_ms))
        if t_s is None or now_s - t_s > max_age_s:
            return None
        return self._convert(message, t_s)

    def _convert(self, message: MAVLinkMessage, t_s: float) -> OwnState | None:
        """The fix in the mission frame, converted once: each tick asks for it twice (the
        machine's fix, then the heading its setpoint is built on)."""
        key = (message, t_s, self._yaw_ned_rad)
        cached = self._converted
        if cached is not None and cached[0][0] is message and cached[0][1:] == key[1:]:
            return cached[1]
        state = translate.own_state_from_global_position(message, t_s, self._frame, self._yaw_ned_rad)
        self._converted = (key, state)
        return state
