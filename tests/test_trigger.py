"""The one broadcast: which triggers an agent acts on, and the sender."""

from __future__ import annotations

import asyncio
import os

import pytest

from ata_companion.errors import ConfigError, LinkError
from ata_companion.link.codec import Codec, mavlink
from ata_companion.link.transport import memory_pair
from ata_companion.link.trigger import (
    Trigger,
    TriggerFilter,
    load_signing_key,
    parse_trigger,
    send_trigger,
    signing_timestamp_now,
    trigger_message,
)
from ata_companion.mission import load_mission
from tests.harness import AgentHarness, settle
from tests.missions import COPTERS

HASH = bytes(range(32))
OTHER_HASH = bytes(32)
NOW_S = 1_767_225_600.0
KEY = bytes.fromhex("11" * 32)
WRONG_KEY = bytes.fromhex("22" * 32)


def received(trigger: Trigger, *, key: bytes | None = None, codec: Codec | None = None):
    """The trigger as an agent's codec (no key) hears it, raw frame included."""
    if codec is None:
        codec = Codec(255, 190)
        if key is not None:
            codec.sign_outgoing(key, signing_timestamp_now())
    (message,) = Codec().decode(codec.encode(trigger_message(trigger)))
    return message


def test_payload_layout_matches_the_wire_contract():
    trigger = Trigger(NOW_S + 10.0, 0xDEADBEEF, HASH)
    message = trigger_message(trigger)
    assert (message.target_system, message.target_component, message.payload_type) == (0, 0, 33001)
    assert message.payload_length == 52
    raw = bytes(message.payload[:52])
    assert raw[:4] == b"ATA1" and raw[16:48] == HASH
    assert int.from_bytes(raw[4:12], "little") == round((NOW_S + 10.0) * 1e6)
    assert parse_trigger(received(trigger)) == trigger


def test_accepts_a_fresh_trigger_for_its_mission():
    verdict = TriggerFilter(HASH).check(received(Trigger(NOW_S + 5, 1, HASH)), NOW_S)
    assert verdict.accepted and verdict.trigger.trigger_id == 1


def test_ignores_another_mission():
    verdict = TriggerFilter(HASH).check(received(Trigger(NOW_S + 5, 1, OTHER_HASH)), NOW_S)
    assert not verdict.accepted and "another mission" in verdict.reason


def test_ignores_a_stale_trigger():
    verdict = TriggerFilter(HASH, max_late_s=5.0).check(received(Trigger(NOW_S - 30, 1, HASH)), NOW_S)
    assert not verdict.accepted and "stale" in verdict.reason
    late_but_ok = TriggerFilter(HASH, max_late_s=5.0).check(received(Trigger(NOW_S - 2, 2, HASH)), NOW_S)
    assert late_but_ok.accepted


def test_ignores_a_start_absurdly_far_ahead():
    verdict = TriggerFilter(HASH).check(received(Trigger(NOW_S + 86_400, 1, HASH)), NOW_S)
    assert not verdict.accepted


def test_ignores_a_replayed_trigger():
    triggers = TriggerFilter(HASH)
    message = received(Trigger(NOW_S + 5, 42, HASH))
    assert triggers.check(message, NOW_S).accepted
    again = triggers.check(message, NOW_S + 1)
    assert not again.accepted and "replayed" in again.reason


def test_other_tunnels_are_not_triggers():
    message = mavlink.MAVLink_tunnel_message(0, 0, 200, 4, [1, 2, 3, 4] + [0] * 124)
    assert TriggerFilter(HASH).check(Codec().decode(Codec(255, 190).encode(message))[0], NOW_S) is None


def test_with_a_key_an_unsigned_trigger_is_ignored():
    verdict = TriggerFilter(HASH, signing_key=KEY).check(received(Trigger(NOW_S + 5, 1, HASH)), NOW_S)
    assert not verdict.accepted and "unsigned" in verdict.reason


def test_with_a_key_a_badly_signed_trigger_is_ignored():
    verdict = TriggerFilter(HASH, signing_key=KEY).check(
        received(Trigger(NOW_S + 5, 1, HASH), key=WRONG_KEY), NOW_S)
    assert not verdict.accepted and "bad signature" in verdict.reason


def test_with_a_key_a_tampered_trigger_is_ignored():
    codec = Codec(255, 190)
    codec.sign_outgoing(KEY, signing_timestamp_now())
    frame = bytearray(codec.encode(trigger_message(Trigger(NOW_S + 5, 1, HASH))))
    frame[14] ^= 0x01  # one bit of t0, CRC recomputed so only the signature can tell
    from pymavlink.dialects.v20.all import x25crc

    body_end = len(frame) - 13 - 2
    crc = x25crc(bytes(frame[1:body_end]))
    crc.accumulate(bytes([mavlink.MAVLink_tunnel_message.crc_extra]))
    frame[body_end:body_end + 2] = crc.crc.to_bytes(2, "little")
    (message,) = Codec().decode(bytes(frame))
    verdict = TriggerFilter(HASH, signing_key=KEY).check(message, NOW_S)
    assert not verdict.accepted and "bad signature" in verdict.reason


def test_with_a_key_a_correctly_signed_trigger_is_accepted_once():
    triggers = TriggerFilter(HASH, signing_key=KEY)
    message = received(Trigger(NOW_S + 5, 9, HASH), key=KEY)
    assert message._header.incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED
    assert triggers.check(message, NOW_S).accepted
    replay = triggers.check(message, NOW_S)
    assert not replay.accepted and "replayed" in replay.reason


def test_signing_key_files(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    hexed = tmp_path / "hex.key"
    hexed.write_text(KEY.hex() + "\n")
    assert load_signing_key(raw) == KEY == load_signing_key(hexed)
    bad = tmp_path / "bad.key"
    bad.write_text("secret-passphrase-not-a-key\n")
    with pytest.raises(ConfigError) as info:
        load_signing_key(bad)
    assert "secret-passphrase" not in str(info.value)  # never shows the content
    with pytest.raises(ConfigError, match="cannot read"):
        load_signing_key(tmp_path / "missing.key")


def test_sender_waits_for_gps_time_then_broadcasts_from_the_gcs_id(mission):
    """The sender on the simulator's ground-station link: ArduPilot streams nothing unasked
    and SYSTEM_TIME is 0 until its GPS has time; the broadcast reaches the companion link."""
    h = AgentHarness(mission, gps_time_delay_s=4.0)  # no agent started: its link is ours to read
    station = h.ground_station()

    async def go():
        async def autopilot():
            while True:
                h.step()
                await settle(station)

        runner = asyncio.create_task(autopilot())
        try:
            trigger = await send_trigger(station, HASH, 12.5, signing_key=KEY, wait_s=10.0, repeat=1)
        finally:
            runner.cancel()
        h.step()  # the broadcast on to the companion link
        return trigger

    trigger = asyncio.run(asyncio.wait_for(go(), 20))
    assert h.gps_s - 1.0 < trigger.t0_gps_s - 12.5 <= h.gps_s
    assert h.now_s >= h.vehicle.timing.gps_time_ready_s  # it did wait for a real GPS time
    assert trigger.mission_hash == HASH
    codec = Codec()
    forwarded = [m for data in iter(h.link_agent.recv_nowait, None) for m in codec.decode(data, datagram=True)
                 if m.get_type() == "TUNNEL"]
    assert len(forwarded) == 1 and parse_trigger(forwarded[0]) == trigger
    assert (forwarded[0].get_srcSystem(), forwarded[0].get_srcComponent()) == (255, 190)
    assert TriggerFilter(HASH, signing_key=KEY).check(forwarded[0], trigger.t0_gps_s).accepted  # signature intact


def test_sender_repeats_the_trigger_before_t0_in_the_autopilots_time(mission):
    """Ten copies, over the first half of the wait in autopilot time: on a simulator running far
    faster than the wall clock every copy still reaches the companion before t0."""
    h = AgentHarness(mission)
    station = h.ground_station()
    arrivals_gps_s: list[float] = []

    async def go():
        codec = Codec()

        async def autopilot():
            while True:
                h.step()
                for data in iter(h.link_agent.recv_nowait, None):
                    arrivals_gps_s.extend(h.gps_s for m in codec.decode(data, datagram=True) if m.get_type() == "TUNNEL")
                await settle(station)

        runner = asyncio.create_task(autopilot())
        try:
            trigger = await send_trigger(station, HASH, 20.0, wait_s=10.0)
            while h.gps_s < trigger.t0_gps_s:
                await asyncio.sleep(0)
        finally:
            runner.cancel()
        return trigger

    trigger = asyncio.run(asyncio.wait_for(go(), 30))
    assert len(arrivals_gps_s) == 10
    assert max(arrivals_gps_s) <= trigger.t0_gps_s - 20.0 * 0.4  # the last with most of the margin left
    assert max(arrivals_gps_s) - min(arrivals_gps_s) >= 20.0 * 0.3  # spread out, not a burst


def test_sender_without_any_autopilot_gives_up_clearly():
    async def go():
        gcs_end, _ = memory_pair()
        await send_trigger(gcs_end, HASH, 5.0, wait_s=0.2)

    with pytest.raises(LinkError, match="no autopilot GPS time"):
        asyncio.run(go())


@pytest.mark.parametrize(("source", "time_unix_usec"), [
    ((255, 190), 1_800_000_000_000_000),  # another ground station's clock
    ((1, 1), 315_532_800_000_000),  # an autopilot RTC never set: 1980
    ((1, 1), 2**63),  # a corrupt field
])
def test_the_sender_counts_t0_only_from_an_autopilots_gps_time(source, time_unix_usec):
    """t0 counted from any SYSTEM_TIME made a trigger every aircraft drops (stale or too far
    ahead) while the command said "sent", or near 2^64 a struct.error traceback."""
    async def go():
        gcs_end, far = memory_pair()
        autopilot = Codec(1, mavlink.MAV_COMP_ID_AUTOPILOT1)
        far.send(autopilot.encode(mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, mavlink.MAV_STATE_ACTIVE, 3)))
        far.send(Codec(*source).encode(mavlink.MAVLink_system_time_message(time_unix_usec, 1000)))
        await send_trigger(gcs_end, HASH, 5.0, wait_s=0.3)

    with pytest.raises(LinkError, match="no autopilot GPS time"):
        asyncio.run(go())


# -- the agent end to end ------------------------------------------------------------------

@pytest.fixture(scope="module")
def mission():
    return load_mission(COPTERS)


def _agent_hears(mission, frames, *, signing_key=None):
    async def go():
        h = AgentHarness(mission, signing_key=signing_key)
        h.start()
        await h.until_event("waiting_trigger")
        for frame in frames(h):
            h.send_on_companion_link(frame)
            await h.fly(0.2)
        started = h.agent.machine is not None
        await h.finish()
        return h, started

    return asyncio.run(asyncio.wait_for(go(), 30))


def test_agent_ignores_other_mission_stale_replayed_unsigned_and_badly_signed(mission):
    signer = Codec(255, 190)
    signer.sign_outgoing(KEY, signing_timestamp_now())
    forger = Codec(255, 190)
    forger.sign_outgoing(WRONG_KEY, signing_timestamp_now())

    def frames(h):
        return [
            h.trigger_frame(mission_hash=OTHER_HASH, trigger_id=1, codec=signer),
            h.trigger_frame(-60.0, trigger_id=2, codec=signer),
            h.trigger_frame(trigger_id=3),  # unsigned
            h.trigger_frame(trigger_id=4, codec=forger),
        ]

    h, started = _agent_hears(mission, frames, signing_key=KEY)
    assert not started
    reasons = [r["reason"] for r in h.events.of("trigger_ignored")]
    assert len(reasons) == 4
    assert "another mission" in reasons[0] and "stale" in reasons[1]
    assert "unsigned" in reasons[2] and "bad signature" in reasons[3]


def test_agent_acts_on_a_signed_trigger_and_ignores_its_replay(mission):
    signer = Codec(255, 190)
    signer.sign_outgoing(KEY, signing_timestamp_now())

    def frames(h):
        frame = h.trigger_frame(5.0, trigger_id=5, codec=signer)
        return [frame, frame]

    h, started = _agent_hears(mission, frames, signing_key=KEY)
    assert started and h.agent.trigger.trigger_id == 5
    assert len(h.events.of("trigger")) == 1


def test_agent_without_a_key_ignores_a_replay_of_the_trigger_it_took(mission):
    def frames(h):
        frame = h.trigger_frame(5.0, trigger_id=11)
        other = h.trigger_frame(5.0, trigger_id=12)
        return [frame, frame, other]

    h, started = _agent_hears(mission, frames)
    assert started and h.agent.trigger.trigger_id == 11
    assert len(h.events.of("trigger")) == 1
    # the repeat copy of the trigger it took is expected (the sender sends ten): no record;
    # the other trigger, which starts no later than the run it would replace, is one
    assert [r["reason"] for r in h.events.of("trigger_ignored")] == ["starts no later than the run in progress"]


def test_the_signing_key_never_reaches_the_logs(mission, caplog):
    import logging

    signer = Codec(255, 190)
    signer.sign_outgoing(WRONG_KEY, signing_timestamp_now())
    with caplog.at_level(logging.DEBUG):
        _agent_hears(mission, lambda h: [h.trigger_frame(codec=signer)], signing_key=KEY)
    text = caplog.text + os.linesep.join(str(r.args) for r in caplog.records)
    assert KEY.hex() not in text and repr(KEY) not in text
