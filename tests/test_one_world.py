"""One world, one driver, one record: the lockstep harness and ``ata-sitl`` fly the same flight.

The same mission and seed must give the same fleet and the same radar picture in both shells,
and every shell must write the one record format that docs/events.md documents.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ata_companion import lockstep
from ata_companion.core.machine import AtaMachine
from ata_companion.core.types import Contacts
from ata_companion.driver import Driver
from ata_companion.link import translate
from ata_companion.link.codec import Codec
from ata_companion.mission import load_mission
from ata_companion.records import COMMON_FIELDS, SCHEMA, schema_errors
from sitl.build import noise_summary
from sitl.ports import MemoryPorts
from sitl.server import SitlOptions, SitlServer

ROOT = Path(__file__).resolve().parents[1]
MONTEREY = ROOT / "mission_configs" / "monterey_bay.yaml"
TINY = ROOT / "tests" / "data" / "sitl_tiny.yaml"


def _lockstep_first_scans(monkeypatch: pytest.MonkeyPatch, mission, vehicles: int, seed: int) -> dict[int, Contacts]:
    """The first radar scan each lockstep driver is fed (tick 0 of a real run)."""
    first: dict[int, Contacts] = {}
    feed = Driver.feed

    def spy(self: Driver, item) -> None:
        if isinstance(item, Contacts):
            first.setdefault(self.vehicle, item)
        feed(self, item)

    monkeypatch.setattr(Driver, "feed", spy)
    lockstep.simulate(mission, vehicles, seed, noise=True, max_time_s=0.0)
    return first


def _sitl_first_scans(server: SitlServer, ports: MemoryPorts) -> dict[int, list[tuple[float, float]]]:
    """The first OBSTACLE_DISTANCE_3D datagram each aircraft's radar port gets, decoded as the agent does."""
    server.tick()
    scans: dict[int, list[tuple[float, float]]] = {}
    for i in range(server.n):
        data = ports.take_radar(i)[0]
        contacts = scans.setdefault(i + 1, [])
        for message in Codec().decode(data, datagram=True):
            contact = translate.contact_from_ned(message.x, message.y)
            if message.obstacle_id != 65535 and contact is not None:
                contacts.append((contact.dx_m, contact.dy_m))
    return scans


def test_lockstep_and_ata_sitl_start_the_same_fleet_and_see_the_same_first_scan(monkeypatch: pytest.MonkeyPatch) -> None:
    mission = load_mission(MONTEREY)
    vehicles, seed = 24, 5
    world = lockstep.make_world(mission, vehicles, seed, noise=True)
    ports = MemoryPorts()
    server = SitlServer(lockstep.world_mission(mission), SitlOptions(vehicles=vehicles, seed=seed, noise=True), ports)
    for name in ("x_m", "y_m", "heading_rad", "speed_m_s"):
        np.testing.assert_array_equal(getattr(server.fleet, name), getattr(world.fleet, name), err_msg=name)
    np.testing.assert_array_equal(server.world.altitude_m, world.altitude_m)
    assert noise_summary(server.world) == noise_summary(world)
    assert noise_summary(world)["noise"]["radar_range_sigma_m"] > 0.0  # the comparison below is of noisy scans

    lockstep_scans = _lockstep_first_scans(monkeypatch, mission, vehicles, seed)
    sitl_scans = _sitl_first_scans(server, ports)
    assert sorted(lockstep_scans) == sorted(sitl_scans) == list(range(1, vehicles + 1))
    seen = 0
    for vehicle in range(1, vehicles + 1):
        ours = [(c.dx_m, c.dy_m) for c in lockstep_scans[vehicle].contacts]
        theirs = sitl_scans[vehicle]
        assert len(ours) == len(theirs), vehicle
        np.testing.assert_allclose(np.array(theirs).reshape(-1, 2), np.array(ours).reshape(-1, 2), atol=2e-3)  # float32
        seen += len(ours)
    assert seen > 0, "a scatter where nobody sees anybody proves nothing"


@pytest.mark.slow
def test_a_lockstep_run_writes_only_documented_records() -> None:
    run = lockstep.simulate(load_mission(TINY), 4, 2)
    assert run.summary["outcome"] == "allocated", run.summary
    assert [error for rec in run.events for error in schema_errors(rec)] == []
    assert {"phase", "decision", "check", "assigned"} <= {rec["event"] for rec in run.events}
    assert all(rec["vehicle"] in (1, 2, 3, 4) and rec["t_s"] == rec["time_s"] for rec in run.events)


def test_schema_errors_name_what_is_wrong() -> None:
    good = {"event": "assigned", "vehicle": 3, "t_s": 1.0, "time_s": 1.0, "iteration": 0, "subtask_id": "a",
            "rank": 0, "members": 2, "watch_from_s": 150.0}
    assert schema_errors(good) == []
    assert schema_errors(good | {"subtask": "a"}) == ["assigned: unexpected subtask"]
    assert schema_errors({k: v for k, v in good.items() if k != "rank"}) == ["assigned: missing rank"]
    assert schema_errors(good | {"rank": "0"}) == ["assigned.rank: '0' is not int"]
    assert schema_errors(good | {"event": "asigned"}) == ["unknown event 'asigned'"]


def test_docs_describe_every_record_and_every_field() -> None:
    """docs/events.md has a section per record kind listing exactly the schema's fields."""
    text = (ROOT / "docs" / "events.md").read_text(encoding="utf-8")
    sections = dict(re.findall(r"^### `(\w+)`\n(.*?)(?=^### |\Z)", text, flags=re.M | re.S))
    assert set(sections) == set(SCHEMA)
    for kind, body in sections.items():
        documented = set(re.findall(r"^\| `(\w+)` \|", body, flags=re.M))
        assert documented == set(SCHEMA[kind]), kind
    common = re.search(r"^## Every record\n(.*?)(?=^## )", text, flags=re.M | re.S)
    assert common is not None
    assert set(re.findall(r"^\| `(\w+)` \|", common.group(1), flags=re.M)) == set(COMMON_FIELDS)


@pytest.mark.slow
def test_a_core_failure_in_lockstep_is_a_loud_failure_of_that_aircraft(monkeypatch: pytest.MonkeyPatch) -> None:
    step = AtaMachine.step

    def broken(self: AtaMachine, now_s: float):
        if now_s >= 5.0 and self.phase == "transit":
            raise ZeroDivisionError("injected")
        return step(self, now_s)

    monkeypatch.setattr(AtaMachine, "step", broken)
    run = lockstep.simulate(load_mission(TINY), 4, 2, max_time_s=30.0)
    failed = [rec for rec in run.events if rec["event"] == "failed"]
    assert len(failed) == 4 and all("internal error" in rec["reason"] and "injected" in rec["reason"] for rec in failed)
    assert all(rec["t_s"] == pytest.approx(5.0) for rec in failed)
    assert run.summary["outcome"] == "failed" and "internal error" in run.summary["reason"]
