"""Hostile and broken input on the inbound path: bytes, frames and fields no autopilot should send.

Property tests (hypothesis) on the pieces every datagram goes through: the codec, the
autopilot view, the radar assembler and the driver. Whatever arrives, nothing raises, the
machine never sees a non-finite number, and every setpoint the driver lets out is finite and
inside the airframe's envelope. Then the whole agent on a simulated autopilot, with the pilot
switching modes among hostile datagrams: no setpoint outside the envelope, none over the
pilot's mode.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ata_companion.core.machine import AtaMachine
from ata_companion.core.types import Contact, Contacts, OwnState
from ata_companion.driver import Driver
from ata_companion.link import translate
from ata_companion.link.codec import Codec, mavlink
from ata_companion.link.radar import ScanAssembler
from ata_companion.link.telemetry import AutopilotView
from ata_companion.link.timebase import TimeMap
from ata_companion.mission import load_mission
from tests.harness import AgentHarness, ScriptedMachine
from tests.test_agent import engaged

ROOT = Path(__file__).resolve().parents[1]
MISSION = load_mission(ROOT / "mission_configs" / "copter_square.yaml")
FRAME = translate.LocalFrame(MISSION.origin.lat_deg, MISSION.origin.lon_deg, MISSION.origin.alt_m)
UNIX_S = 1_800_000_000.0
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
int32 = st.integers(-(2**31), 2**31 - 1)
uint32 = st.integers(0, 2**32 - 1)
int16 = st.integers(-(2**15), 2**15 - 1)
uint16 = st.integers(0, 2**16 - 1)
sysid = st.sampled_from([1, 1, 1, 2, 255])


def _heartbeat() -> mavlink.MAVLink_message:
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                             mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, mavlink.MAV_STATE_ACTIVE, 3)


messages = st.one_of(
    st.builds(mavlink.MAVLink_global_position_int_message, uint32, int32, int32, int32, int32, int16, int16, int16, uint16),
    st.builds(mavlink.MAVLink_system_time_message, st.integers(0, 2**64 - 1), uint32),
    st.builds(mavlink.MAVLink_attitude_message, uint32, floats, floats, floats, floats, floats, floats),
    st.builds(mavlink.MAVLink_gps_raw_int_message, st.integers(0, 2**64 - 1), st.integers(0, 8), int32, int32, int32,
              uint16, uint16, uint16, uint16, st.integers(0, 255)),
    st.builds(lambda: _heartbeat()),
    st.builds(mavlink.MAVLink_command_ack_message, uint16, st.integers(0, 9), st.integers(0, 255), int32,
              st.integers(0, 255), st.integers(0, 255)),
)


def _frames(draw_messages: list[tuple[int, mavlink.MAVLink_message]]) -> bytes:
    out = b""
    for source, message in draw_messages:
        out += Codec(source, 1).encode(message)
    return out


@st.composite
def hostile_datagrams(draw, frames=st.tuples(sysid, messages)) -> bytes:
    """Valid frames (from several systems), with truncation, bit flips and random bytes mixed in."""
    data = _frames(draw(st.lists(frames, max_size=6)))
    if data and draw(st.booleans()):
        cut = draw(st.integers(0, len(data)))
        data = data[:cut]
    if data and draw(st.booleans()):
        k = draw(st.integers(0, len(data) - 1))
        data = data[:k] + bytes([data[k] ^ (1 << draw(st.integers(0, 7)))]) + data[k + 1:]
    return draw(st.binary(max_size=40)) + data + draw(st.binary(max_size=40))


@SETTINGS
@given(st.lists(hostile_datagrams(), min_size=1, max_size=8))
def test_the_view_takes_any_datagrams_and_only_ever_offers_a_finite_fix(datagrams: list[bytes]) -> None:
    view = AutopilotView(FRAME)
    codec = Codec(0)
    # A known-good start: an autopilot and a GPS clock, so later fixes are judged, not ignored.
    for message in (_heartbeat(), mavlink.MAVLink_system_time_message(int(UNIX_S * 1e6), 10_000)):
        for decoded in codec.decode(Codec(1, 1).encode(message), datagram=True):
            view.feed(decoded)
    for data in datagrams:
        for message in codec.decode(data, datagram=True):
            view.feed(message)
            state = view.own_state()
            if state is not None:
                assert all(math.isfinite(v) for v in (state.t_s, state.x_m, state.y_m, state.heading_rad, state.speed_m_s))


@SETTINGS
@given(st.lists(st.tuples(uint32, st.integers(0, 2**16 - 1), floats, floats, floats, st.sampled_from([1, 1, 0, 8])),
                max_size=20))
def test_radar_frames_with_any_fields_give_finite_contacts_or_none(tracks) -> None:
    time_map = TimeMap()
    time_map.on_system_time(int(UNIX_S * 1e6), 0)
    assembler = ScanAssembler(time_map, lambda: 1, _NullLog())
    codec, reader = Codec(1, 196), Codec(0)
    data = b"".join(
        codec.encode(mavlink.MAVLink_obstacle_distance_3d_message(
            boot_ms, mavlink.MAV_DISTANCE_SENSOR_RADAR, frame, track_id, x, y, z, 0.0, 150.0))
        for boot_ms, track_id, x, y, z, frame in tracks
    )
    for scan in assembler.feed(reader.decode(data, datagram=True)):
        assert math.isfinite(scan.t_s)
        assert all(math.isfinite(c.dx_m) and math.isfinite(c.dy_m) for c in scan.contacts)


class _NullLog:
    def warning(self, *args, **kwargs) -> None:
        pass

    info = exception = error = debug = warning


class _Recorder:
    """Stands between the driver and a real machine: what the machine was shown."""

    def __init__(self, machine: AtaMachine) -> None:
        self.machine = machine
        self.phase = machine.phase
        self.seen: list[OwnState | Contacts] = []

    def observe(self, item) -> None:
        self.seen.append(item)
        self.machine.observe(item)

    def step(self, now_s: float):
        out = self.machine.step(now_s)
        self.phase = self.machine.phase
        return out

    @property
    def done(self) -> bool:
        return self.machine.done


observations = st.one_of(
    st.builds(OwnState, st.floats(0.0, 300.0), floats, floats, floats, floats),
    st.builds(Contacts.of, st.floats(0.0, 300.0), st.lists(st.builds(Contact, floats, floats), max_size=5)),
)


@SETTINGS
@given(st.lists(observations, max_size=30))
def test_the_machine_never_sees_a_non_finite_number_and_setpoints_stay_in_the_envelope(items) -> None:
    spec = MISSION.spec
    recorder = _Recorder(AtaMachine(spec, 0.0))
    records: list[dict] = []
    driver = Driver(recorder, vehicle=1, t0_s=0.0, control_period_s=0.1, limits=spec.vehicle, emit=records.append)
    driver.feed(OwnState(0.0, 0.0, 0.0, 0.0, 5.0))
    for k, item in enumerate(items):
        driver.feed(item)
        driver.tick(0.1 * (k + 1))  # a setpoint outside the envelope would raise CoreFailure here
    for item in recorder.seen:
        if isinstance(item, OwnState):
            assert all(math.isfinite(v) for v in (item.t_s, item.x_m, item.y_m, item.heading_rad, item.speed_m_s))
        else:
            assert math.isfinite(item.t_s) and all(math.isfinite(c.dx_m) and math.isfinite(c.dy_m) for c in item.contacts)
    setpoint = driver.setpoint
    if setpoint is not None:
        v = spec.vehicle
        assert v.min_speed_m_s <= setpoint.speed_m_s <= v.max_speed_m_s
        assert abs(setpoint.yaw_rate_rad_s) <= v.max_yaw_rate_rad_s


# -- the whole agent ---------------------------------------------------------------------------

not_the_autopilots_mode = st.tuples(sysid, messages).filter(lambda frame: not (frame[0] == 1 and frame[1].get_type() == "HEARTBEAT"))
"""Any frame but a well-formed HEARTBEAT of the autopilot itself: that one *is* the mode, and
what it says the agent must believe."""

class _Commanding(ScriptedMachine):
    """Commands all through the schedule (the scripted machine's assignment ends its setpoints)."""

    assign_after_s = 600.0


HEARD_WITHIN_S = 1.0 + 0.2
"""The autopilot's HEARTBEAT period, and two simulator ticks: by then the agent knows the mode."""


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(0.1, 5.0), st.one_of(
    st.sampled_from(["LOITER", "RTL", "GUIDED"]), hostile_datagrams(not_the_autopilots_mode))), max_size=10))
def test_whatever_arrives_the_agent_commands_only_in_the_envelope_and_never_over_the_pilots_mode(schedule) -> None:
    """The agent, engaged on a simulated ArduCopter, while the pilot switches modes and hostile
    datagrams arrive on its link: every setpoint it sends is finite and inside the airframe's
    limits, and none is sent once the autopilot has been in a mode the agent did not choose for
    longer than it takes a HEARTBEAT to say so."""
    limits = MISSION.spec.vehicle
    modes: list[tuple[float, str]] = []

    async def go() -> AgentHarness:
        h = AgentHarness(MISSION, machine_factory=_Commanding)

        async def fly(seconds: float) -> None:
            for _ in range(round(seconds / h.server.tick_s)):
                h.step()
                modes.append((h.now_s, h.vehicle.mode_name))
                await h.settle()

        await engaged(h)
        for delay_s, action in schedule:
            await fly(delay_s)
            if isinstance(action, str):
                h.pilot_set_mode(action)
            else:
                h.send_on_companion_link(action)
        await fly(2.0)
        return h

    h = asyncio.run(asyncio.wait_for(go(), 120))
    for t_s, message in h.sent.setpoints():
        assert message.get_type() == "SET_POSITION_TARGET_LOCAL_NED", message
        velocity = (message.vx, message.vy, message.vz)
        assert all(math.isfinite(v) for v in (*velocity, message.yaw_rate)), message
        assert math.hypot(*velocity) <= limits.max_speed_m_s + 1e-3 and abs(message.yaw_rate) <= limits.max_yaw_rate_rad_s + 1e-6
        recent = [mode for when_s, mode in modes if t_s - HEARD_WITHIN_S <= when_s <= t_s]
        assert not recent or "GUIDED" in recent, (t_s, recent)  # out of GUIDED all that while: the pilot's
