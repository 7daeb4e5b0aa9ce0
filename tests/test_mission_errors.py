"""Every mistake a user can make in a mission file is one clear error: the key path and the value.

Each row of ``MISTAKES`` changes one thing in a valid mission (``tests.missions``) the way a
new user might get it wrong, and states the key path the error must name and the text of
the bad value it must show. ``FILE_MISTAKES`` does the same for geometry referenced from
``.plan``, KML and GeoJSON files.
"""

from __future__ import annotations

import copy
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from ata_companion import lockstep
from ata_companion.errors import ConfigError
from ata_companion.mission import load_mission, parse_mission
from tests.missions import square_mission_document

ROOT = Path(__file__).resolve().parents[1]
DELETE = object()


@dataclass(frozen=True)
class Mistake:
    """Set ``key`` (a path such as ``subtasks[0].circle.radius_m``) to ``value``, or delete it."""

    kind: str
    key: str
    value: Any
    key_path: str
    shown: str
    """Text the message must contain: the bad value (or key) as the user wrote it."""


def _put(document: Any, key: str, value: Any) -> Any:
    steps = [int(s) if s.isdigit() else s for s in re.findall(r"[^.\[\]]+", key)]
    holder = document
    for step in steps[:-1]:
        holder = holder[step]
    if value is DELETE:
        del holder[steps[-1]]
    else:
        holder[steps[-1]] = value
    return document


SIDE = 1600.0
BOWTIE = [[-800, -800], [800, 800], [800, -800], [-800, 800]]

MISTAKES = [
    Mistake("unknown top-level key", "subtask", [], "subtask", "did you mean 'subtasks'?"),
    Mistake("typo in an ata key", "ata.fleet_size_hnt", 20, "ata.fleet_size_hnt", "did you mean 'fleet_size_hint'?"),
    Mistake("typo in a subtask key", "subtasks[1].prority", 3, "subtasks[1].prority", "did you mean 'priority'?"),
    Mistake("typo in a trajectory key", "subtasks[0].circle.radius", 150, "subtasks[0].circle.radius", "did you mean 'radius_m'?"),
    Mistake("typo in the origin", "origin.altitude_m", 10, "origin.altitude_m", "did you mean 'alt_m'?"),
    Mistake("unknown key, nothing close", "vehicle.colour", "red", "vehicle.colour", "known keys: cruise_speed_m_s"),
    Mistake("missing required key", "radar.range_m", DELETE, "radar.range_m", "is required"),
    Mistake("missing block", "vehicle", DELETE, "vehicle", "is required"),
    Mistake("text for a number", "vehicle.cruise_speed_m_s", "fast", "vehicle.cruise_speed_m_s", "'fast'"),
    Mistake("yes/no for a number", "radar.range_m", True, "radar.range_m", "True"),
    Mistake("not a finite number", "gps.sigma_m", float("nan"), "gps.sigma_m", "nan"),
    Mistake("latitude out of range", "origin.lat_deg", 123.0, "origin.lat_deg", "123.0"),
    Mistake("absurd speed", "vehicle.max_speed_m_s", 1e6, "vehicle.max_speed_m_s", "1000000.0"),
    Mistake("a speed slew of nothing", "vehicle.speed_slew_m_s2", 0.0, "vehicle.speed_slew_m_s2", "0.0"),
    Mistake("absurd radar range", "radar.range_m", 1e7, "radar.range_m", "10000000.0"),
    Mistake("absurd origin altitude", "origin.alt_m", 48800.0, "origin.alt_m", "48800.0"),
    Mistake("area vertex far away", "area.enu_m[0]", [-1e9, -800.0], "area.enu_m[0]", "[-1000000000.0, -800.0]"),
    Mistake("launch area outside the area", "launch", {"enu_m": [[700, 700], [900, 700], [900, 900], [700, 900]]},
            "launch", "inside the area"),
    Mistake("launch area from a file", "launch", {"kml": "site.kml"}, "launch.kml", "known keys: enu_m, latlon_deg"),
    Mistake(
        "area vertex in degrees far away",
        "area",
        {"latlon_deg": [[36.8, -121.9], [36.8, -119.0], [37.5, -119.0]]},
        "area.latlon_deg[1]",
        "[36.8, -119.0]",
    ),
    Mistake("latitude in a vertex out of range", "area", {"latlon_deg": [[96.8, 1], [0, 1], [0, 0]]}, "area.latlon_deg[0]", "[96.8, 1]"),
    Mistake("trajectory centre far away", "subtasks[0].circle.center_m", [5e5, 0.0], "subtasks[0].circle.center_m", "[500000.0, 0.0]"),
    Mistake("a list for a block", "vehicle", [1, 2], "vehicle", "[1, 2]"),
    Mistake("simulation not a mapping", "simulation", "fast", "simulation", "'fast'"),
    Mistake("a mapping for the subtask list", "subtasks", {"id": "x"}, "subtasks", "{'id': 'x'}"),
    Mistake("no subtasks", "subtasks", [], "subtasks", "at least one subtask"),
    Mistake("fraction and count", "subtasks[0].count", 3, "subtasks[0]", "['fraction', 'count']"),
    Mistake("bad fraction", "subtasks[0].fraction", "3/0", "subtasks[0].fraction", "'3/0'"),
    Mistake("fraction above one", "subtasks[0].fraction", 1.5, "subtasks[0].fraction", "1.5"),
    Mistake("fractions above the fleet", "subtasks[1].fraction", "3/4", "subtasks", "'5/4'"),
    Mistake("count not whole", "subtasks[0]", {"id": "east", "count": 2.5, "circle": {"center_m": [400, 0], "radius_m": 150}},
            "subtasks[0].count", "2.5"),
    Mistake("duplicate subtask id", "subtasks[1].id", "east", "subtasks[1].id", "'east'"),
    Mistake("duplicate priority", "subtasks[1].priority", 1, "subtasks", "[1, 1]"),
    Mistake("unknown choice", "vehicle.frame", "helicopter", "vehicle.frame", "'helicopter'"),
    Mistake("empty name", "name", "  ", "name", "'  '"),
    Mistake("a path in the name", "name", "../../elsewhere", "name", "'../../elsewhere'"),
    Mistake("a hidden file for a name", "name", ".hidden", "name", "letters, digits, '.', '_' and '-'"),
    Mistake("polygon of two points", "area.enu_m", [[0, 0], [100, 0]], "area.enu_m", "[(0.0, 0.0), (100.0, 0.0)]"),
    Mistake("self-intersecting area", "area.enu_m", BOWTIE, "area.enu_m", "(800.0, 800.0)"),
    Mistake("vertex not a pair", "area.enu_m[1]", [800, -800, 0], "area.enu_m[1]", "[800, -800, 0]"),
    Mistake("area given twice", "area.latlon_deg", [[36.8, -121.9], [36.81, -121.9], [36.81, -121.89]], "area",
            "['enu_m', 'latlon_deg']"),
    Mistake("two trajectories", "subtasks[0].enu_m", [[0, 0], [100, 0], [0, 100]], "subtasks[0]", "['circle', 'enu_m']"),
    Mistake("circle tighter than a turn", "subtasks[0].circle.radius_m", 50, "subtasks[0].circle.radius_m", "50"),
    Mistake("trajectory outside the area", "subtasks[0].circle.center_m", [750.0, 0.0], "subtasks[0]", "'east'"),
    Mistake("cruise below stall", "vehicle.cruise_speed_m_s", 12.0, "vehicle.cruise_speed_m_s", "12.0"),
    Mistake("speed-up beyond the top speed", "vehicle.speed_up_factor", 2.0, "vehicle.speed_up_factor", "2.0"),
    Mistake("yaw rate given twice", "vehicle.max_yaw_rate_rad_s", 0.3, "vehicle", "['max_yaw_rate_deg_s', 'max_yaw_rate_rad_s']"),
    Mistake("stall speed zero for a plane", "vehicle.min_speed_m_s", 0.0, "vehicle.min_speed_m_s", "0.0"),
    Mistake("iterations not whole", "ata.max_iterations", 2.5, "ata.max_iterations", "2.5"),
    Mistake("fleet-size hint of one", "ata.fleet_size_hint", 1, "ata.fleet_size_hint", "1"),
    Mistake("spacing beyond the radar", "ata.min_spacing_m", 150.0, "ata.min_spacing_m", "150.0"),
    Mistake("grow distance beyond the radar", "ata.grow_distance_m", 400.0, "ata.grow_distance_m", "400.0"),
    Mistake("unknown direction", "ata.direction", "clockwise", "ata.direction", "'clockwise'"),
    Mistake("a planning wind the airframe cannot fly in", "ata.planning_wind_m_s", 7.5, "ata.planning_wind_m_s", "7.5"),
    Mistake("a negative planning wind", "ata.planning_wind_m_s", -2.0, "ata.planning_wind_m_s", "-2.0"),
]


@pytest.mark.parametrize("mistake", MISTAKES, ids=lambda m: m.kind)
def test_each_mistake_names_its_key_path_and_value(mistake: Mistake) -> None:
    document = _put(copy.deepcopy(square_mission_document(SIDE)), mistake.key, mistake.value)
    with pytest.raises(ConfigError) as info:
        parse_mission(document)
    assert info.value.key_path == mistake.key_path
    assert str(info.value).startswith(f"{mistake.key_path}: ")
    assert mistake.shown in str(info.value)


SIMULATION_MISTAKES = [
    Mistake("typo in a simulation key", "simulation.altitude_layer", 5.0, "simulation.altitude_layer",
            "did you mean 'altitude_layer_m'?"),
    Mistake("text for a simulation number", "simulation.altitude_layer_m", "five", "simulation.altitude_layer_m", "'five'"),
    Mistake("a scatter vertex far away", "simulation.scatter", {"enu_m": [[-1e9, 0], [0, 0], [0, 100]]},
            "simulation.scatter.enu_m", "(-1000000000.0, 0.0)"),
    Mistake("text for the scatter", "simulation.scatter", {"enu_m": "north"}, "simulation.scatter.enu_m", "'north'"),
    Mistake("yes for a switch", "simulation.noise", "yes", "simulation.noise", "'yes'"),
    Mistake("an unknown fault profile", "simulation.faults", ["sensors", "gusts"], "simulation.faults[1]", "'gusts'"),
    Mistake("a fault profile misspelt", "simulation.faults", "sensor,wind", "simulation.faults", "did you mean 'sensors'?"),
    Mistake("an unknown loss phase", "simulation.faults", ["lost@parking"], "simulation.faults[0]", "did you mean 'lost@spacing'?"),
    Mistake("a number for the faults", "simulation.faults", 3, "simulation.faults", "got 3"),
    Mistake("an empty fault name", "simulation.faults", "sensors,,wind", "simulation.faults", "got ''"),
]


@pytest.mark.parametrize("mistake", SIMULATION_MISTAKES, ids=lambda m: m.kind)
def test_each_simulation_mistake_names_its_key_path_and_value(mistake: Mistake) -> None:
    """The agent leaves the ``simulation`` block to the simulators; every shell that builds a
    world reads it through ``lockstep.world_mission`` (``ata-sitl`` through the same parser)."""
    mission = parse_mission(_put(copy.deepcopy(square_mission_document(SIDE)), mistake.key, mistake.value))
    with pytest.raises(ConfigError) as info:
        lockstep.world_mission(mission)
    assert info.value.key_path == mistake.key_path
    assert mistake.shown in str(info.value)


def test_the_table_covers_many_kinds_and_each_row_is_a_valid_mission_otherwise() -> None:
    assert len({m.kind for m in MISTAKES}) >= 15
    parse_mission(square_mission_document(SIDE))  # the base the rows change is valid


def test_a_document_that_is_not_a_mapping() -> None:
    with pytest.raises(ConfigError, match=r"^<root>: expected a mapping of keys \(got \['name'\]\)"):
        parse_mission(["name"])


def test_a_yaml_syntax_error_names_the_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\norigin: {lat_deg: 1\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    assert info.value.key_path.startswith(str(path) + ":")
    assert "not valid YAML" in str(info.value)


PLAN_TWO_INCLUSIONS = (
    '{"fileType": "Plan", "version": 1, "geoFence": {"version": 2, "circles": [], "polygons": ['
    '{"inclusion": true, "version": 1, "polygon": [[36.79, -121.91], [36.79, -121.89], [36.81, -121.89], [36.81, -121.91]]},'
    '{"inclusion": true, "version": 1, "polygon": [[36.795, -121.905], [36.795, -121.895], [36.805, -121.895]]}]}}'
)
KML_POINT = (
    '<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><name>Home</name>'
    "<Point><coordinates>-121.9,36.8,0</coordinates></Point></Placemark></Document></kml>"
)
KML_TWO_POINTS = (
    '<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><name>Area</name><Polygon><outerBoundaryIs><LinearRing>'
    "<coordinates>-121.91,36.79 -121.89,36.79 -121.91,36.79</coordinates></LinearRing></outerBoundaryIs></Polygon>"
    "</Placemark></kml>"
)
GEOJSON_BOWTIE = (
    '{"type": "Feature", "id": "area", "properties": {}, "geometry": {"type": "Polygon", "coordinates": '
    "[[[-121.91, 36.79], [-121.89, 36.81], [-121.89, 36.79], [-121.91, 36.81], [-121.91, 36.79]]]}}"
)


@dataclass(frozen=True)
class FileMistake:
    kind: str
    file_name: str
    text: str | None  # None: the file is not written
    reference: Any
    shown: str
    names_file: bool = True


FILE_MISTAKES = [
    FileMistake("missing file", "site.plan", None, {"plan": "site.plan"}, "No such file"),
    FileMistake("malformed JSON", "site.plan", '{"fileType": "Plan", ', {"plan": "site.plan"}, "not valid JSON"),
    FileMistake("not a .plan", "site.plan", '{"type": "FeatureCollection"}', {"plan": "site.plan"}, '"fileType": "Plan"'),
    FileMistake("malformed XML", "site.kml", "<kml><Placemark>", {"kml": "site.kml"}, "not valid XML"),
    FileMistake("ambiguous choice", "site.plan", PLAN_TWO_INCLUSIONS, {"plan": "site.plan"},
                "2 of its shapes could be meant; it holds: geoFence polygon 0 (polygon, 4 vertices, inclusion)"),
    FileMistake("no such selection", "site.plan", PLAN_TWO_INCLUSIONS, {"plan": {"file": "site.plan", "polygon": 5}},
                "no shape with polygon 5; it holds"),
    FileMistake("wrong geometry type", "site.kml", KML_POINT, {"kml": {"file": "site.kml", "name": "Home"}},
                "Placemark 0 'Home' (point) is not a polygon"),
    FileMistake("fewer than 3 vertices", "site.kml", KML_TWO_POINTS, {"kml": "site.kml"}, "a polygon needs at least 3 points"),
    FileMistake("self-intersecting polygon", "site.geojson", GEOJSON_BOWTIE, {"geojson": {"file": "site.geojson", "id": "area"}},
                "the polygon is not simple"),
    FileMistake("unknown selector", "site.kml", KML_POINT, {"kml": {"file": "site.kml", "nmae": "Home"}}, "did you mean 'name'?",
                names_file=False),
    FileMistake("two selectors", "site.plan", PLAN_TWO_INCLUSIONS, {"plan": {"file": "site.plan", "polygon": 0, "circle": 0}},
                "give at most one of polygon, circle"),
]


@pytest.mark.parametrize("mistake", FILE_MISTAKES, ids=lambda m: m.kind)
def test_each_referenced_file_mistake_names_the_reference(tmp_path: Path, mistake: FileMistake) -> None:
    if mistake.text is not None:
        (tmp_path / mistake.file_name).write_text(mistake.text, encoding="utf-8")
    document = square_mission_document(SIDE)
    document["area"] = mistake.reference
    fmt = next(iter(mistake.reference))
    with pytest.raises(ConfigError) as info:
        parse_mission(document, str(tmp_path / "mission.yaml"))
    assert info.value.key_path.startswith(f"area.{fmt}")
    assert mistake.shown in str(info.value)
    assert (mistake.file_name in str(info.value)) == mistake.names_file


def test_a_mistake_through_the_command_line_is_one_line_and_exit_2(tmp_path: Path) -> None:
    document = square_mission_document(SIDE)
    document["ata"]["fleet_size_hnt"] = 20
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(document), encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "-m", "ata_companion", "simulate", "--config", str(bad)],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        "ata-companion: error: ata.fleet_size_hnt: unknown key 'fleet_size_hnt'; did you mean 'fleet_size_hint'?"
    ]
    assert done.stdout == ""


def _mission_file(directory: Path, edits: dict[str, str]) -> Path:
    """The square mission written as YAML, with whole lines of it rewritten (each found once)."""
    text = yaml.safe_dump(square_mission_document(SIDE), sort_keys=False)
    for line, replacement in edits.items():
        assert text.count(f"\n{line}\n") == 1, line
        text = text.replace(f"\n{line}\n", f"\n{replacement}\n")
    path = directory / "mission.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_mission_file_that_is_not_utf8_names_the_file_and_the_byte(tmp_path: Path) -> None:
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"name: x\n\xff\xfe\x00bin")
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    assert str(info.value) == f"{path}: the mission file is not UTF-8 text (byte 0xff at offset 8)"


@pytest.mark.parametrize("command", [
    ["-m", "ata_companion", "simulate", "--vehicles", "4", "--config"],
    ["-m", "ata_companion", "export", "--format", "yaml", "--config"],
    ["-m", "sitl", "--config"],
], ids=["simulate", "export", "ata-sitl"])
def test_a_mission_file_that_is_not_utf8_is_one_line_and_exit_2(tmp_path: Path, command: list[str]) -> None:
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"\xff\xfe\x00bin")
    done = subprocess.run([sys.executable, *command, str(path)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    program = "ata-sitl" if command[1] == "sitl" else "ata-companion"
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"{program}: error: {path}: the mission file is not UTF-8 text (byte 0xff at offset 0)"
    ]


def test_numbers_with_an_exponent_are_numbers_to_the_agent_and_the_simulator(tmp_path: Path) -> None:
    """YAML 1.1 reads ``1.5e2``, ``15E-1`` and ``5e1`` as strings; the mission reads them as YAML 1.2 does."""
    from sitl.config import load_mission as sitl_load

    path = _mission_file(tmp_path, {"  range_m: 150.0": "  range_m: 1.5e2", "  sigma_m: 1.5": "  sigma_m: 15E-1",
                                    "  min_spacing_m: 50.0": "  min_spacing_m: 5e1"})
    spec = load_mission(path).spec
    assert (spec.sensors.radar_range_m, spec.sensors.gps_sigma_m, spec.ata.min_spacing_m) == (150.0, 1.5, 50.0)
    assert load_mission(path).hash_bytes == parse_mission(square_mission_document(SIDE)).hash_bytes
    assert sitl_load(path).radar_range_m == 150.0


def test_a_duplicate_key_names_its_key_path_and_both_lines(tmp_path: Path) -> None:
    path = _mission_file(tmp_path, {"  sigma_m: 3.0": "  sigma_m: 50\n  sigma_m: 3.0"})
    line = path.read_text(encoding="utf-8").splitlines().index("  sigma_m: 50") + 1
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    assert str(info.value) == (
        f"radar.sigma_m: given twice, 50 on line {line} and 3.0 on line {line + 1}; keep one (YAML would silently "
        "use the last)"
    )
    done = subprocess.run([sys.executable, "-m", "sitl", "--config", str(path)], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)  # ata-sitl on its own reads the file with its own parser
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"ata-sitl: error: {path}: key 'sigma_m' given twice, on lines {line} and {line + 1}; keep one "
        "(YAML would silently use the last)"
    ]


def test_a_duplicate_key_in_a_list_item_names_the_item(tmp_path: Path) -> None:
    path = _mission_file(tmp_path, {"  priority: 2": "  priority: 2\n  priority: 3"})
    with pytest.raises(ConfigError, match=r"^subtasks\[1\]\.priority: given twice, 2 on line \d+ and 3 on line \d+"):
        load_mission(path)


def test_merge_keys_still_override_the_keys_they_merge() -> None:
    """``<<: *base`` and the same key beside it is YAML's way to override, not a key given twice,
    also where the merged mapping is itself merged before it is read (``inner`` into ``late``)."""
    from ata_companion.mission import MissionLoader
    from sitl.config import _MissionLoader as SimulatorLoader

    text = "base: &base {x: 1, y: 2}\nnest: {inner: &inner {<<: *base, x: 3}}\nlate: {<<: *inner, y: 4}\n"
    for loader in (MissionLoader, SimulatorLoader):
        assert yaml.load(text, Loader=loader) == {
            "base": {"x": 1, "y": 2}, "nest": {"inner": {"x": 3, "y": 2}}, "late": {"x": 3, "y": 4},
        }, loader


SHIPPED = sorted([*ROOT.glob("mission_configs/*.yaml"), ROOT / "ata_companion" / "data" / "monterey_bay.yaml",
                  *ROOT.glob("tests/data/*.yaml")])


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_mission_still_loads(path: Path) -> None:
    mission = load_mission(path)
    assert mission.spec.subtasks and len(mission.hash_bytes) == 32


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_mission_loader_reads_every_shipped_mission_as_plain_yaml_does(path: Path) -> None:
    """The YAML 1.2 numbers and the duplicate-key check change nothing in a file without either."""
    from ata_companion.mission import MissionLoader

    def typed(value: Any) -> Any:
        if isinstance(value, dict):
            return {key: typed(item) for key, item in value.items()}
        if isinstance(value, list):
            return [typed(item) for item in value]
        return type(value), value

    text = path.read_text(encoding="utf-8")
    assert typed(yaml.load(text, Loader=MissionLoader)) == typed(yaml.safe_load(text))
