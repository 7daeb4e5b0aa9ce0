"""``--backend mavsdk`` against the SITL's PX4 profile (run as a separate process)."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ata_companion.link.mavsdk_backend import mavsdk_url, message_from_fields

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "mission_configs" / "copter_square.yaml"
LAUNCH = (
    "import argparse, sys\n"
    "from ata_companion.commands.run import add_parser as add_run_parser\n"
    "from ata_companion.commands.trigger import add_parser as add_trigger_parser\n"
    "p = argparse.ArgumentParser(prog='ata-companion'); s = p.add_subparsers(required=True)\n"
    "add_run_parser(s); add_trigger_parser(s)\n"
    "a = p.parse_args(sys.argv[1:]); sys.exit(a.func(a))\n"
)


def test_fields_become_pymavlink_messages():
    message = message_from_fields("HEARTBEAT", {"type": 2, "autopilot": 12, "base_mode": 128,
                                                "custom_mode": 6 << 16, "system_status": 4, "mavlink_version": 3})
    assert message.get_type() == "HEARTBEAT" and message.custom_mode == 6 << 16
    assert message_from_fields("NOT_A_MESSAGE", {}) is None
    assert mavsdk_url("udpin:0.0.0.0:14540") == "udpin://0.0.0.0:14540"
    assert mavsdk_url("serial:/dev/ttyAMA0:921600") == "serial:///dev/ttyAMA0:921600"


def _events(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _wait_for(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)  # polling another process's output file
    return False


@pytest.mark.udp
@pytest.mark.skipif(not (ROOT / "sitl" / "__main__.py").exists(), reason="the SITL is not in this tree")
def test_mavsdk_backend_flies_the_sitl_px4_profile(tmp_path):
    pytest.importorskip("mavsdk")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    base = 15540 + (os.getpid() % 200) * 2
    events = tmp_path / "events.jsonl"
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--config", str(MISSION), "--vehicles", "1",
                             "--seed", "1", "--speedup", "4", "--autopilot", "px4", "--frame", "copter",
                             "--base-port", str(base), "--radar-base-port", str(base + 1),
                             "--gcs-port", str(base + 401)],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    agent = subprocess.Popen([sys.executable, "-c", LAUNCH, "run", "--backend", "mavsdk",
                              "--connect", f"udpin:0.0.0.0:{base}", "--radar", f"udpin:127.0.0.1:{base + 1}",
                              "--config", str(MISSION), "--events", str(events)],
                             env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: "waiting_trigger" in [e["event"] for e in _events(events)], 30), agent.stderr
        trigger = subprocess.run([sys.executable, "-c", LAUNCH, "trigger", "--connect",
                                  f"udpout:127.0.0.1:{base + 401}", "--config", str(MISSION), "--start-in", "2"],
                                 env=env, cwd=ROOT, capture_output=True, text=True, timeout=30)
        assert trigger.returncode == 0, trigger.stderr
        assert _wait_for(lambda: "engaged" in [e["event"] for e in _events(events)], 30)
        agent.send_signal(signal.SIGINT)
        assert agent.wait(20) == 0
    finally:
        for proc in (agent, sitl):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(5)
                except subprocess.TimeoutExpired:
                    proc.kill()
    names = [e["event"] for e in _events(events)]
    assert names[-2:] == ["handed_back", "stopped"], names
    assert [e for e in _events(events) if e["event"] == "engaged"][0]["mode"] == "OFFBOARD"


class _FakeDirect:
    """MAVSDK's MavlinkDirect plugin as the transport uses it: what was sent, and a subscription
    that ends when the test says so."""

    sent: list = []
    end = None

    def __init__(self, system) -> None:
        pass

    async def send_message(self, message) -> None:
        _FakeDirect.sent.append((message.message_name, json.loads(message.fields_json)))

    async def send_command(self, message):
        _FakeDirect.sent.append((message.message_name, json.loads(message.fields_json)))
        await asyncio.sleep(0.2)  # MAVSDK waits for the ACK (and retransmits) inside
        return type("Ack", (), {"fields_json": json.dumps({"result": 0})})()

    async def subscribe_message(self, name):
        await _FakeDirect.end.wait()
        return
        yield


def test_the_mavsdk_transport_sends_each_setpoint_once_in_order_and_reports_its_end(monkeypatch):
    """Every agent setpoint is one SET_POSITION_TARGET_LOCAL_NED through MavlinkDirect, in the
    order sent, and nothing more: MAVSDK's Offboard plugin re-sent the last one at 20 Hz, so
    PX4's COM_OF_LOSS_T never acted when the agent stopped. A command, which MAVSDK holds until
    its ACK, does not hold the setpoints sent after it. The switch to OFFBOARD is a plain
    DO_SET_MODE; the subscription's end is a LinkError for the agent."""
    import mavsdk.asyncio.plugins.mavlink_direct as direct

    from ata_companion.core.types import Setpoint
    from ata_companion.errors import LinkError
    from ata_companion.link import autopilot as ap
    from ata_companion.link.codec import Codec, mavlink
    from ata_companion.link.mavsdk_backend import MavsdkTransport

    monkeypatch.setattr(direct, "MavlinkDirectAsync", _FakeDirect)
    _FakeDirect.sent = []

    async def go():
        _FakeDirect.end = asyncio.Event()
        transport = MavsdkTransport(object())
        codec = Codec(245, 191)
        command, params = ap.set_mode_command(ap.PX4_MULTICOPTER, ap.PX4_MULTICOPTER.guided_mode)
        transport.send(codec.encode(mavlink.MAVLink_command_long_message(1, 1, command, 0, *params, 0, 0, 0, 0)))
        for k in range(3):
            for message in ap.setpoint_messages(ap.PX4_MULTICOPTER, 1, Setpoint(float(k), 5.0 + k, 0.1),
                                                time_boot_ms=1000 + k, heading_rad=0.0):
                transport.send(codec.encode(message))
        await asyncio.sleep(0.05)
        names_soon = [name for name, _ in _FakeDirect.sent]  # the command still waits for its ACK
        await asyncio.sleep(0.3)
        _FakeDirect.end.set()
        try:
            while True:
                await asyncio.wait_for(transport.recv(), 1.0)  # the ACK first, then the end
        except LinkError as exc:
            ended = str(exc)
        transport.close()
        return ended, names_soon

    ended, names_soon = asyncio.run(go())
    assert sorted(names_soon) == ["COMMAND_LONG"] + ["SET_POSITION_TARGET_LOCAL_NED"] * 3
    assert [f["command"] for name, f in _FakeDirect.sent if name == "COMMAND_LONG"] == [mavlink.MAV_CMD_DO_SET_MODE]
    vx = [f["vx"] for name, f in _FakeDirect.sent if name == "SET_POSITION_TARGET_LOCAL_NED"]
    assert vx == pytest.approx([5.0, 6.0, 7.0]) and len(_FakeDirect.sent) == 4
    assert "subscription ended" in ended
