"""``export_mission`` and ``ata-companion export``: the mission on a map, and back, to a centimetre."""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ata_companion.core import plan
from ata_companion.geo.enu import enu_of_latlon
from ata_companion.geo.export import export_mission, mission_outlines
from ata_companion.geo.kml import read_kml
from ata_companion.mission import Mission, load_mission, parse_mission

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = {name: ROOT / "mission_configs" / f"{name}.yaml" for name in ("monterey_bay", "copter_square")}
CENTIMETRE = 0.01
EXTENSION = {"plan": "plan", "geojson": "geojson", "kml": "kml"}


def _reference(fmt: str, file_name: str, name: str, plan_index: int) -> dict[str, Any]:
    """How a mission picks the outline ``name`` out of an exported file."""
    if fmt == "plan":
        return {"file": file_name, "polygon": plan_index}
    if fmt == "geojson":
        return {"file": file_name, "id": name}
    return {"file": file_name, "name": name}


def _round_trip(mission: Mission, fmt: str, directory: Path) -> Mission:
    """Export ``mission``, then load the same mission with its area and trajectories from the export."""
    file_name = f"export.{EXTENSION[fmt]}"
    (directory / file_name).write_text(export_mission(mission, fmt), encoding="utf-8")
    index = {outline.name: i for i, outline in enumerate(mission_outlines(mission))}
    document = yaml.safe_load(Path(mission.path).read_text(encoding="utf-8"))
    document["area"] = {fmt: _reference(fmt, file_name, "area", index["area"])}
    for sub in document["subtasks"]:
        for shape in ("racetrack", "circle", "enu_m", "latlon_deg"):
            sub.pop(shape, None)
        sub[fmt] = _reference(fmt, file_name, sub["id"], index[sub["id"]])
    return parse_mission(document, str(directory / "mission.yaml"))


def _max_error_m(a: Any, b: Any) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.hypot(*(a - b).T)))


@pytest.mark.parametrize("fmt", ["plan", "geojson", "kml"])
@pytest.mark.parametrize("name", sorted(MISSIONS))
def test_export_then_import_gives_the_same_area_and_trajectories_to_a_centimetre(name: str, fmt: str, tmp_path: Path) -> None:
    mission = load_mission(MISSIONS[name])
    again = _round_trip(mission, fmt, tmp_path)
    assert _max_error_m(again.spec.area_m, mission.spec.area_m) < CENTIMETRE
    for before, after in zip(mission.spec.subtasks, again.spec.subtasks, strict=True):
        assert (after.id, after.fraction, after.count, after.priority) == (before.id, before.fraction, before.count, before.priority)
        assert _max_error_m(after.trajectory_m, before.trajectory_m) < CENTIMETRE


def test_a_plan_export_gives_its_area_without_a_selector(tmp_path: Path) -> None:
    """The area is the export's one inclusion polygon: ``area: {plan: export.plan}`` is enough."""
    mission = load_mission(MISSIONS["copter_square"])
    (tmp_path / "export.plan").write_text(export_mission(mission, "plan"), encoding="utf-8")
    document = yaml.safe_load(MISSIONS["copter_square"].read_text(encoding="utf-8"))
    document["area"] = {"plan": "export.plan"}
    again = parse_mission(document, str(tmp_path / "mission.yaml"))
    assert _max_error_m(again.spec.area_m, mission.spec.area_m) < CENTIMETRE


def test_the_outlines_are_the_area_every_distinct_curve_of_the_schedule_and_the_trajectories() -> None:
    mission = load_mission(MISSIONS["monterey_bay"])
    spec, origin = mission.spec, mission.origin
    outlines = mission_outlines(mission)
    lengths = list(dict.fromkeys(plan.schedule_m(spec)))  # 2700, 1350 and the shortest, repeated to the cap
    curves = []
    for length in lengths:
        k = plan.schedule_m(spec).index(length)
        curves.append((f"Q_{k}", plan.curve_for(spec, length)))
        curves.append((f"Q'_{k}", plan.grown_for(spec, length)))
        if plan.inner_for(spec, length) is not None:
            curves.append((f"Q''_{k}", plan.inner_for(spec, length)))
    assert [o.name for o in outlines] == ["area", *(n for n, _ in curves), *(s.id for s in spec.subtasks)]
    assert [o.name for o in outlines][1:4] == ["Q_0", "Q'_0", "Q''_0"]
    assert "iterations 2-7" in outlines[[o.name for o in outlines].index("Q_2")].description
    for (_, curve), outline in zip(curves, outlines[1:], strict=False):
        back = enu_of_latlon(outline.latlon_deg, origin.lat_deg, origin.lon_deg, origin.alt_m)
        assert _max_error_m(back, curve.vertices_m) < CENTIMETRE


def test_the_plan_export_is_a_qgroundcontrol_plan_with_the_area_as_the_one_inclusion_fence() -> None:
    mission = load_mission(MISSIONS["copter_square"])
    document = json.loads(export_mission(mission, "plan"))
    assert (document["fileType"], document["version"], document["geoFence"]["version"]) == ("Plan", 1, 2)
    inclusion = [polygon["inclusion"] for polygon in document["geoFence"]["polygons"]]
    assert inclusion == [True] + [False] * (len(mission_outlines(mission)) - 1)
    assert document["mission"]["plannedHomePosition"] == [47.3977, 8.5456, 488.0]
    assert document["mission"]["vehicleType"] == 2  # a copter mission: MAV_TYPE_QUADROTOR


def test_an_unknown_format_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown export format 'svg'"):
        export_mission(load_mission(MISSIONS["copter_square"]), "svg")


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ata_companion", "export", *args],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_the_export_command_writes_stdout_or_a_file_and_the_plan_legend(tmp_path: Path) -> None:
    config = str(MISSIONS["copter_square"])
    kml = _cli("--config", config, "--format", "kml")
    assert kml.returncode == 0 and kml.stderr == ""
    assert [s.keys["name"] for s in read_kml(kml.stdout)][:2] == ["area", "Q_0"]
    out = tmp_path / "site.plan"
    written = _cli("--config", config, "--format", "plan", "--out", str(out))
    assert written.returncode == 0 and written.stdout == ""
    assert json.loads(out.read_text(encoding="utf-8"))["fileType"] == "Plan"
    assert written.stderr.startswith("geoFence polygons: 0 area, 1 Q_0, 2 Q'_0")


def test_the_export_command_reports_a_bad_mission_in_one_line(tmp_path: Path) -> None:
    document = copy.deepcopy(yaml.safe_load(MISSIONS["copter_square"].read_text(encoding="utf-8")))
    document["area"] = {"kml": "missing.kml"}
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(document), encoding="utf-8")
    done = _cli("--config", str(bad), "--format", "geojson")
    assert done.returncode == 2 and done.stdout == ""
    (line,) = done.stderr.splitlines()
    assert line.startswith("ata-companion: error: area.kml: cannot read ") and "missing.kml" in line


def test_the_area_typed_in_degrees_is_exported_as_typed() -> None:
    """No float noise from the round trip through metres: the vertex reads as the mission file's."""
    mission = load_mission(MISSIONS["monterey_bay"])
    typed = [tuple(vertex) for vertex in mission.document["area"]["latlon_deg"]]
    area = mission_outlines(mission)[0]
    assert area.name == "area" and list(area.latlon_deg)[:len(typed)] == typed
    for fmt in ("geojson", "plan"):  # JSON writes the shortest repr; KML fixes 10 decimals
        text = export_mission(mission, fmt)
        assert "36.780988" in text and not re.search(r"\d\.\d{9,}", text), fmt
