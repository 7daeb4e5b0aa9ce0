"""``ata-companion --sitl`` end to end: the real ``ata-sitl``, one ``ata-companion run`` per
aircraft and ``ata-companion trigger``, all separate processes talking MAVLink over UDP.

The fleet is small (tests/data/sitl_tiny.yaml, four quadrotors, one iteration, about 270
simulated seconds) and flown at 20x, so the whole run takes a quarter of a minute.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from ata_companion.demo.events import FleetRecord
from ata_companion.records import record, schema_errors

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "sitl_tiny.yaml"


def _free_base_port(count: int) -> int:
    for base in range(23000, 60000, 200):
        try:
            socks = []
            for port in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free ports")


def _processes_mentioning(text: str) -> list[str]:
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmdline:
            found.append(f"{entry.name}: {cmdline}")
    return found


def _demo(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ata_companion", "--sitl", *args],
                          capture_output=True, text=True, timeout=timeout_s, cwd=ROOT)


@pytest.mark.slow
@pytest.mark.udp
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="the orphan check reads /proc")
def test_small_fleet_allocates_through_real_processes(tmp_path: Path) -> None:
    vehicles = 4
    base = _free_base_port(1 + 2 * vehicles)
    report_dir = tmp_path / "report"
    result = _demo("--config", str(TINY), "--vehicles", str(vehicles), "--seed", "2", "--speedup", "20",
                   "--base-port", str(base), "--report", str(report_dir))
    assert result.returncode == 0, result.stderr[-3000:]
    assert f"report: {report_dir.resolve()}" in result.stderr

    summary = json.loads((report_dir / "summary.json").read_text())
    assert summary["mode"] == "sitl"
    assert summary["outcome"] == "allocated", summary
    assert summary["allocation"] == {"north": 2, "south_west": 1, "south_east": 1}
    assert summary["correct"] is True
    assert summary["t_on_station_s"] is not None and 0 < summary["t_on_station_s"] < summary["t_end_s"] + 1.0

    events = [json.loads(line) for line in (report_dir / "events.jsonl").read_text().splitlines()]
    assigned = [e for e in events if e["event"] == "assigned"]
    assert sorted(e["vehicle"] for e in assigned) == [1, 2, 3, 4]
    assert [error for e in events for error in schema_errors(e)] == []  # the one record format
    kinds = {e["event"] for e in events}
    assert {"started", "trigger", "engaged", "phase", "decision", "check", "assigned"} <= kinds
    phases = [e for e in events if e["event"] == "phase"]
    first_transit = min(e["t_s"] for e in phases if e["new"] == "transit")
    assert abs(first_transit) < 1.0  # times count from t0, as in the lockstep's events

    for sysid in range(1, vehicles + 1):  # the trigger went out once every agent had planned its curves
        own = [json.loads(line)["event"] for line in (report_dir / "logs" / f"agent-{sysid:03d}.events.jsonl").read_text().splitlines()]
        assert "plans_prepared" in own and own.index("plans_prepared") < own.index("trigger"), own[:8]

    for name in ("fig6a_scatter.png", "fig7a_equal_spacing.png", "fig1b_allocation.png", "trajectories.npz"):
        assert (report_dir / name).is_file(), name
    _check_tlog(report_dir / "logs" / "agent-002.tlog", system_id=2)
    page = (report_dir / "report.html").read_text(encoding="utf-8")
    for link in ("logs/agent-002.tlog", "logs/agent-002.log", "sitl.json", "events.jsonl"):
        assert f'href="{link}"' in page, link
    assert (report_dir / "flight.gif").is_file() and "data:image/gif;base64," in page

    # No child outlives the demo: every agent, the simulator and the trigger named these ports.
    assert not _processes_mentioning(f"127.0.0.1:{base + 1}")
    assert not _processes_mentioning(f"--gcs-port {base} ")
    assert not _processes_mentioning(str(report_dir))


def _check_tlog(path: Path, system_id: int) -> None:
    """An agent's telemetry log, read as MAVExplorer reads it: its autopilot's HEARTBEATs in, the
    companion's setpoints (the tiny mission's copters: SET_POSITION_TARGET_LOCAL_NED) out."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path))
    counts: dict[tuple[str, int, int], int] = {}
    stamps = []
    while (message := log.recv_match()) is not None:
        key = (message.get_type(), message.get_srcSystem(), message.get_srcComponent())
        counts[key] = counts.get(key, 0) + 1
        stamps.append(message._timestamp)
    log.close()
    assert counts.get(("HEARTBEAT", system_id, 1), 0) > 10, counts  # from the autopilot
    assert counts.get(("SET_POSITION_TARGET_LOCAL_NED", system_id, 191), 0) > 100, counts  # from the companion
    assert stamps == sorted(stamps) and abs(stamps[-1] - time.time()) < 600.0  # wall-clock stamps of this run


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--vehicles", "0"], "--vehicles"),
        (["--speedup", "fast"], "--speedup"),
        (["--config", "/nonexistent/mission.yaml"], "/nonexistent/mission.yaml"),
        (["--setpoint-rate", "2"], "--setpoint-rate"),
        (["--fleet-size-hint", "eight"], "--fleet-size-hint"),
    ],
)
def test_user_errors_exit_2_with_one_line(args: list[str], needle: str) -> None:
    result = _demo(*args, timeout_s=60.0)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in result.stderr, result.stderr


def test_the_fleet_size_hint_reaches_every_child_through_one_mission_file(tmp_path: Path) -> None:
    """--fleet-size-hint changes the document the simulator, the agents and the trigger read,
    so all three fly the hinted schedule under one mission hash."""
    import argparse

    from ata_companion.demo import run as demo_run
    from ata_companion.mission import load_mission

    parser = argparse.ArgumentParser()
    demo_run.add_arguments(parser)
    options = demo_run.options_from_args(parser.parse_args(
        ["--config", str(TINY), "--vehicles", "4", "--fleet-size-hint", "7", "--report", str(tmp_path)]))
    assert options.mission.spec.ata.fleet_size_hint == 7
    demo = demo_run._Demo(options, started_wall_s=0.0)
    flown = load_mission(demo._write_mission())
    assert flown.spec.ata.fleet_size_hint == 7
    assert flown.hash_hex == options.mission.hash_hex != load_mission(str(TINY)).hash_hex


@pytest.mark.udp
def test_busy_base_port_is_a_user_error() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 0))
        port = held.getsockname()[1]
        result = _demo("--vehicles", "2", "--base-port", str(port - 2), timeout_s=60.0)
    assert result.returncode == 2
    assert "in use" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_the_fleet_record_follows_and_merges_the_agents_records() -> None:
    t0 = 1_800_000_000.0
    fleet = FleetRecord(2)
    fleet.add(1, record("started", 1, None, None, mission="m"))
    for sysid in (1, 2):
        fleet.add(sysid, record("trigger", sysid, t0 - 10.0, t0, trigger_id=7, t0_s=t0))
    fleet.add(2, record("phase", 2, t0 + 0.1, t0, iteration=0, old="waiting", new="transit", reason="t0"))
    fleet.add(1, record("phase", 1, t0, t0, iteration=0, old="waiting", new="transit", reason="t0"))
    fleet.add(1, record("assigned", 1, t0 + 30.0, t0, iteration=0, subtask_id="north", rank=1, members=2, watch_from_s=None))
    fleet.add(2, record("failed", 2, t0 + 31.0, t0, iteration=None, reason="could not take control: refused"))
    assert fleet.t0_gps_s() == t0
    assert fleet.phases() == {"transit": 1, "failed": 1}  # a shell's failure ends the aircraft too
    merged = fleet.events()
    assert [(e["event"], e["vehicle"]) for e in merged] == [
        ("started", 1), ("trigger", 1), ("trigger", 2), ("phase", 1), ("phase", 2), ("assigned", 1), ("failed", 2),
    ]
    assert merged[-2]["t_s"] == pytest.approx(30.0) and merged[-1]["t_s"] == pytest.approx(31.0)
    assert [error for e in merged for error in schema_errors(e)] == []


def test_px4_fixed_wings_fly_a_mission_that_says_how_they_slew_their_speed(capsys: pytest.CaptureFixture[str]) -> None:
    from ata_companion.commands.common import load_with_overrides, with_document_value
    from ata_companion.demo.run import _for_firmware

    plane = load_with_overrides(None, None)
    assert _for_firmware(plane, "ardupilot") is plane
    px4 = _for_firmware(plane, "px4")
    assert px4.spec.vehicle.speed_slew_m_s2 == 1.0 and px4.document["vehicle"]["speed_slew_m_s2"] == 1.0
    assert "speed_slew_m_s2 = 1" in capsys.readouterr().err
    slower = with_document_value(plane, "vehicle", "speed_slew_m_s2", 0.5)  # the mission's own, slower rate stands
    assert _for_firmware(slower, "px4") is slower


def test_the_fleet_record_knows_when_every_agent_has_its_curve_plans() -> None:
    """What ``--sitl`` waits for before its trigger: prepared, or given up on (then computed in flight)."""
    fleet = FleetRecord(3)
    fleet.add(1, record("plans_prepared", 1, None, None, curves=19, wall_s=4.2))
    fleet.add(3, record("plans_not_prepared", 3, None, None, reason="MemoryError"))
    assert fleet.count("plans_ready") == 2
    fleet.add(2, record("plans_prepared", 2, None, None, curves=19, wall_s=5.0))
    assert fleet.count("plans_ready") == 3


def test_with_a_loss_the_run_ends_as_the_lockstep_does_after_the_survivors_could_see_it() -> None:
    """lost@PHASE: the lost aircraft never reaches station, and its train needs time to notice."""
    from ata_companion.lockstep import MEMBER_WATCH_S, WATCH_WINDOW_S

    t0 = 1_800_000_000.0
    watch_from = t0 + 200.0
    fleet = FleetRecord(3, lost_vehicle=2, lost_phases=("to_subtask",))
    for sysid in (1, 3):
        fleet.add(sysid, record("assigned", sysid, t0 + 40.0, t0, iteration=0, subtask_id="north", rank=sysid // 3,
                                members=3, watch_from_s=watch_from))
        fleet.add(sysid, record("phase", sysid, t0 + 150.0, t0, iteration=0, old="to_subtask", new="on_station", reason="slot"))
    fleet.add(2, record("phase", 2, t0 + 40.0, t0, iteration=0, old="check_grown", new="to_subtask", reason="assigned"))
    assert not fleet.all_done(t0 + 500.0)  # still flying: the loss has not come yet
    fleet.add(2, record("link_lost", 2, t0 + 60.0, t0))
    end = watch_from + WATCH_WINDOW_S + MEMBER_WATCH_S
    assert not fleet.all_done(end - 1.0) and not fleet.all_done(None)
    assert fleet.all_done(end)
    fleet.add(2, record("link_restored", 2, t0 + 61.0, t0))
    assert not fleet.all_done(end)  # it came back: wait for it again

    on_station = FleetRecord(2, lost_vehicle=2, lost_phases=("on_station",))
    for sysid in (1, 2):
        on_station.add(sysid, record("phase", sysid, t0 + 150.0, t0, iteration=0, old="to_subtask", new="on_station", reason="slot"))
    assert not on_station.all_done(t0 + 1000.0)  # on station, where its loss is still to come
    on_station.add(2, record("link_lost", 2, t0 + 160.0, t0))
    assert not on_station.all_done(t0 + 160.0 + MEMBER_WATCH_S - 1.0) and on_station.all_done(t0 + 160.0 + MEMBER_WATCH_S)
    early = FleetRecord(2, lost_vehicle=2, lost_phases=("spacing",))  # its phase is behind it: no loss can come
    for sysid in (1, 2):
        early.add(sysid, record("phase", sysid, t0 + 150.0, t0, iteration=0, old="to_subtask", new="on_station", reason="slot"))
    assert early.all_done(t0 + 150.0)
    lossy = FleetRecord(2)  # no loss in the world: a silent aircraft is a link fault, waited for
    lossy.add(1, record("phase", 1, t0 + 50.0, t0, iteration=0, old="to_subtask", new="on_station", reason="slot"))
    lossy.add(2, record("link_lost", 2, t0 + 30.0, t0))
    assert not lossy.all_done(t0 + 1000.0)


def test_the_progress_eta_follows_the_curve_the_recheck_chose() -> None:
    from ata_companion.core import plan
    from ata_companion.mission import load_mission
    from ata_companion.demo.progress import Schedule

    spec = load_mission(ROOT / "mission_configs" / "monterey_bay.yaml").spec
    schedule = Schedule(spec)
    first = schedule.iteration(0)
    assumed = schedule.iteration(1)
    assert assumed.length_m < first.length_m  # before any report: the shorter curve
    fleet = FleetRecord(1)
    fleet.add(1, record("check", 1, 0.0, 0.0, iteration=0, established=False, counter=0, reason="nobody held Q_k",
                        recheck=True, next_length_m=plan.first_length_m(spec)))
    for k, length_m in fleet.next_lengths.items():
        schedule.note_length(k, length_m)
    again = schedule.iteration(1)
    assert again.length_m == first.length_m
    assert again.t_start_s == first.t_retry_s
    assert schedule.check_end_s(1) > assumed.t_end_s


@contextlib.contextmanager
def _tiny_demo(report_dir: Path, vehicles: int) -> Iterator[tuple[subprocess.Popen, int]]:
    """The tiny mission's demo at 5x on a free port range; killed on the way out if still running."""
    base = _free_base_port(1 + 2 * vehicles)
    demo = subprocess.Popen(
        [sys.executable, "-m", "ata_companion", "--sitl", "--config", str(TINY), "--vehicles", str(vehicles),
         "--speedup", "5", "--base-port", str(base), "--report", str(report_dir)],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        yield demo, base
    finally:
        if demo.poll() is None:
            demo.kill()


def _wait_for(demo: subprocess.Popen, ready: Callable[[], bool], what: str, within_s: float) -> None:
    deadline = time.monotonic() + within_s
    while not ready():
        assert demo.poll() is None and time.monotonic() < deadline, what
        time.sleep(0.1)


@pytest.mark.slow
@pytest.mark.udp
def test_a_loss_on_station_is_flown_until_the_train_reports_it(tmp_path: Path) -> None:
    """``--faults lost@station`` through MAVLink: the demo waits for the loss and for the train to see it.

    Seed 1 loses aircraft 1 from the north train of two. Before, the demo stopped as soon as
    every aircraft was on station, before the loss came: "allocated", nothing lost.
    """
    base = _free_base_port(1 + 2 * 4)
    report_dir = tmp_path / "report"
    result = _demo("--config", str(TINY), "--vehicles", "4", "--seed", "1", "--speedup", "20", "--faults", "lost@station",
                   "--base-port", str(base), "--report", str(report_dir))
    assert result.returncode == 1, result.stderr[-3000:]  # not allocated: degraded
    summary = json.loads((report_dir / "summary.json").read_text())
    assert json.loads((report_dir / "sitl.json").read_text())["ended"] == "done"
    assert summary["outcome"] == "degraded" and summary["short"] == {"north": 1}, summary
    assert [(lost["vehicle"], lost["phase"]) for lost in summary["lost"]] == [(1, "on_station")]
    events = [json.loads(line) for line in (report_dir / "events.jsonl").read_text().splitlines()]
    reports = [e for e in events if e["event"] == "member_lost"]
    assert reports and all(e["subtask_id"] == "north" and e["vehicle"] != 1 for e in reports)


@pytest.mark.slow
@pytest.mark.udp
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="the orphan check reads /proc")
def test_ctrl_c_stops_every_child(tmp_path: Path) -> None:
    report_dir = tmp_path / "report"
    sitl_log = report_dir / "logs" / "sitl.log"
    with _tiny_demo(report_dir, 3) as (demo, base):
        _wait_for(demo, lambda: sitl_log.is_file() and "GCS socket" in sitl_log.read_text(errors="replace"),
                  "the simulator never came up", 60.0)
        assert _processes_mentioning(f"--gcs-port {base} ")  # the children are there ...
        demo.send_signal(signal.SIGINT)
        _, stderr = demo.communicate(timeout=30.0)
    assert demo.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert not _processes_mentioning(f"--gcs-port {base} ")  # ... and gone with the demo
    assert not _processes_mentioning(str(report_dir))


@pytest.mark.slow
@pytest.mark.udp
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="the orphan check reads /proc")
def test_ctrl_c_in_flight_leaves_a_partial_report(tmp_path: Path) -> None:
    vehicles = 3
    report_dir = tmp_path / "report"
    events = [report_dir / "logs" / f"agent-{i:03d}.events.jsonl" for i in range(1, vehicles + 1)]
    with _tiny_demo(report_dir, vehicles) as (demo, base):
        _wait_for(demo, lambda: all(f.is_file() and '"event": "phase"' in f.read_text(errors="replace") for f in events),
                  "the fleet never took off", 90.0)
        demo.send_signal(signal.SIGINT)
        _, stderr = demo.communicate(timeout=60.0)
    assert demo.returncode == 130, stderr
    assert "Traceback" not in stderr
    summary = json.loads((report_dir / "summary.json").read_text())
    assert summary["outcome"] == "failed"
    assert summary["reason"] == f"stopped by the user: 0 of {vehicles} committed"
    assert json.loads((report_dir / "sitl.json").read_text())["ended"] == "stopped by the user"
    assert (report_dir / "events.jsonl").stat().st_size > 0
    assert not _processes_mentioning(f"--gcs-port {base} ")


def test_px4_flies_the_fixed_wing_mission_too(tmp_path: Path) -> None:
    """``ata-companion --sitl --autopilot px4``: the built-in mission is fixed-wing, and the agent
    flies PX4 fixed wings (it used to refuse: "the agent flies PX4 multicopters only")."""
    import argparse

    from ata_companion.demo.run import add_arguments, options_from_args

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    options = options_from_args(parser.parse_args(["--autopilot", "px4", "--report", str(tmp_path / "r")]))
    assert options.autopilot == "px4" and options.mission.frame == "plane" and options.vehicles == 32


def test_a_new_run_clears_only_what_an_earlier_run_wrote_in_logs(tmp_path: Path) -> None:
    from ata_companion.demo.run import files_of_an_earlier_run

    for name in ("agent-001.log", "agent-001.events.jsonl", "agent-012.tlog", "sitl.log", "trigger.log",
                 "notes.txt", "agent-001.log.bak"):
        (tmp_path / name).write_text("x")
    stale = sorted(p.name for p in files_of_an_earlier_run(tmp_path))
    assert stale == ["agent-001.events.jsonl", "agent-001.log", "agent-012.tlog", "sitl.log", "trigger.log"]


@pytest.mark.slow
@pytest.mark.udp
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="the kill finds the agent in /proc")
def test_an_agent_killed_after_its_assignment_is_not_reported_allocated(tmp_path: Path) -> None:
    """An agent killed outright (out of memory, SIGKILL) on its way to station writes no record:
    the demo waited for it until its time limit and then said "allocated". Now it notices the
    exit, flies the others on, says which agent exited, and exits 1."""
    report_dir = tmp_path / "report"
    events = report_dir / "logs" / "agent-002.events.jsonl"
    with _tiny_demo(report_dir, 4) as (demo, _):
        _wait_for(demo, lambda: events.is_file() and '"assigned"' in events.read_text(errors="replace"),
                  "aircraft 2 never assigned", 120.0)
        (pid, _cmdline), = (line.split(": ", 1) for line in _processes_mentioning(f"--events {events} "))
        os.kill(int(pid), signal.SIGKILL)
        _, stderr = demo.communicate(timeout=120.0)
    assert demo.returncode == 1, stderr[-3000:]
    assert f"agent-002 exited ({-signal.SIGKILL}) during the flight" in stderr
    assert json.loads((report_dir / "sitl.json").read_text())["agents_exited_in_flight"] == {"agent-002": -9}
