"""Load and validate a mission file into the core's frozen ``MissionSpec``.

The mission file is the whole task description of the paper (Section II-C): the area, the
subtasks with their allocation function, and the airframe and sensor figures every aircraft
plans with. It is the only thing the fleet shares besides the start trigger, so it is checked
hard here, once, and every mistake names its YAML key path and value (``ConfigError``).

Its hash, sent in the trigger, is taken over the parsed document (canonical JSON), so an
aircraft loaded with a different file never starts on another fleet's trigger. Geometry the
mission takes from a ``.plan``, KML or GeoJSON file (``mission_refs``) enters the hash as
the latitudes and longitudes it resolved to, so the referenced files are covered too.

Every key is known and every number has a range (``mission_node``): a typo or an absurd
value is a ``ConfigError`` at load time, never a silently different mission. The
``simulation`` block belongs to the simulators, which validate it; here it only has to be
a mapping.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from shapely.geometry import Polygon

from ata_companion.core import geometry
from ata_companion.core.altitude import AltitudePlan, band_limit_m
from ata_companion.core.config import AtaParams, MissionSpec, SensorModel, Subtask, VehicleLimits
from ata_companion.core.spacing import airframe_speed_band
from ata_companion.errors import ConfigError, not_utf8
from ata_companion.geo.enu import enu_of_latlon
from ata_companion.geo.shapes import CIRCLE, Shape, describe
from ata_companion.mission_node import Node, PairLimits
from ata_companion.mission_refs import AREA, FORMATS, TRAJECTORY, References

DEFAULT_MISSION = "monterey_bay.yaml"
"""The built-in mission (the paper's scenario), shipped inside the package."""


@dataclass(frozen=True, slots=True)
class Origin:
    """Geodetic origin of the local ENU plane the whole mission is planned in."""

    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True, slots=True)
class Mission:
    """A loaded mission: the core's spec plus what only the shells need."""

    spec: MissionSpec
    origin: Origin
    hash_bytes: bytes
    path: str
    document: Mapping[str, Any] = field(default_factory=dict)
    """The parsed file, whole, with every file reference replaced by the geometry it gave:
    the simulators read their own ``simulation`` block (and the area) from it."""
    frame: str = "plane"

    @property
    def hash_hex(self) -> str:
        return self.hash_bytes.hex()

    @property
    def name(self) -> str:
        return self.spec.name


def default_mission_path() -> Path:
    """The packaged copy of the default mission (works after a non-editable install)."""
    return Path(str(resources.files("ata_companion") / "data" / DEFAULT_MISSION))


def mission_hash(document: Mapping[str, Any]) -> bytes:
    """sha256 of the canonical JSON of the parsed document: insensitive to YAML layout."""
    canonical = json.dumps(document, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canonical.encode("utf-8")).digest()


EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")
"""A number with an exponent, as YAML 1.2 writes it (``1e6``, ``1.5e2``, ``2E-3``).

YAML 1.1, which PyYAML implements, wants a dot and a signed exponent (``1.5e+2``) and reads
the rest as strings, so ``range_m: 1.5e2`` would be refused as "not a number (got '1.5e2')".
Every form YAML 1.1 already reads as a float matches too, and to the same value.
"""


class MissionLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2's exponent numbers, refusing duplicate keys.

    YAML lets the last of two equal keys win without a word, so a block that sets
    ``sigma_m`` twice would fly the second value while its reader trusts the first.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.document_node: yaml.Node | None = None
        self.checked: set[int] = set()

    def construct_document(self, node: yaml.Node) -> Any:
        self.document_node = node
        return super().construct_document(node)

    def flatten_mapping(self, node: yaml.MappingNode) -> None:
        """Check each mapping once, as written: before merge keys (``<<: *base``) fold the
        mappings they name into it, whose keys the ones written beside them override on purpose."""
        if id(node) not in self.checked:
            self.checked.add(id(node))
            self._check_unique_keys(node)
        super().flatten_mapping(node)

    def _check_unique_keys(self, node: yaml.MappingNode) -> None:
        """No key twice in one mapping; the error names the key path and both lines and values."""
        first: dict[Any, tuple[yaml.Node, yaml.Node]] = {}
        for pair in node.value:
            key_node, value_node = pair
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                earlier_key, earlier_value = first.setdefault(key, pair)
            except TypeError:
                continue  # an unhashable key: the constructor refuses it as invalid YAML
            if earlier_key is not key_node:
                parent = _key_path(self.document_node, node, "") or ""
                raise ConfigError(
                    f"{parent}.{key}" if parent else str(key),
                    f"given twice, {_written(earlier_value)} on line {earlier_key.start_mark.line + 1} and "
                    f"{_written(value_node)} on line {key_node.start_mark.line + 1}; keep one (YAML would silently "
                    "use the last)",
                )


MissionLoader.add_implicit_resolver("tag:yaml.org,2002:float", EXPONENT_FLOAT, list("-+.0123456789"))


def _key_path(node: yaml.Node | None, target: yaml.Node, path: str) -> str | None:
    """Where ``target`` sits below ``node``, in ``Node``'s spelling (``subtasks[1].circle``)."""
    if node is target:
        return path
    if isinstance(node, yaml.MappingNode):
        children = [(value, f"{path}.{key.value}" if path else str(key.value)) for key, value in node.value]
    elif isinstance(node, yaml.SequenceNode):
        children = [(item, f"{path}[{index}]") for index, item in enumerate(node.value)]
    else:
        return None
    for child, child_path in children:
        found = _key_path(child, target, child_path)
        if found is not None:
            return found
    return None


def _written(node: yaml.Node) -> str:
    """A value as the file wrote it, for an error message: a scalar's text, else its kind."""
    if isinstance(node, yaml.ScalarNode):
        return node.value
    return "a mapping" if isinstance(node, yaml.MappingNode) else "a list"


def load_mission(path: str | Path | None = None) -> Mission:
    """Read, validate and convert a mission file (``None`` = the built-in default)."""
    source = Path(path) if path is not None else default_mission_path()
    try:
        text = source.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(source), f"cannot read the mission file: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(str(source), f"the mission file is {not_utf8(exc)}") from None
    try:
        document = yaml.load(text, Loader=MissionLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark is not None else str(source)
        raise ConfigError(where, f"not valid YAML: {getattr(exc, 'problem', exc)}") from None
    return parse_mission(document, str(source))


MAX_OFFSET_M = 100_000.0
"""Farthest a vertex or centre may lie from the origin.

The mission is planned in the flat East-North tangent plane at the origin; at 100 km the
ground is already 0.8 km below that plane, and no fleet of short-range aircraft covers more.
"""

ENU_LIMITS = PairLimits(MAX_OFFSET_M, MAX_OFFSET_M, "[east, north] in metres", "each within 100 km of the origin")
LATLON_LIMITS = PairLimits(90.0, 180.0, "[lat, lon] in degrees", "latitude within +-90, longitude within +-180 degrees")
ALTITUDE_RANGE_M = (-500.0, 9_000.0)
"""The origin's altitude: from below the Dead Sea shore to above any airfield."""
MAX_VERTICES = 10_000
"""A polygon vertex limit far above any drawn site (a planned curve has a few hundred)."""
MAX_SUBTASKS = 1_000
MAX_FLEET = 10_000
"""Counts and fleet-size hints: far beyond any fleet flown (the paper's largest is 128)."""
MAX_PRIORITY = 1_000_000
MAX_SPEED_M_S = 150.0
"""540 km/h: no small UAV flies faster, and a typo in the unit (km/h for m/s) lands above it."""
MAX_RADAR_RANGE_M = 10_000.0
MAX_SIGMA_M = 100.0

MISSION_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
MISSION_NAME_RULE = "letters, digits, '.', '_' and '-', starting with a letter or digit"
"""A mission name is a plain file name: no path separator, and no ``..`` or hidden file."""

INLINE_POLYGONS = ("enu_m", "latlon_deg")
CLOSED_SHAPES = ("racetrack", "circle", *INLINE_POLYGONS, *FORMATS)
ROOT_KEYS = ("name", "origin", "area", "launch", "vehicle", "radar", "gps", "ata", "altitude", "subtasks", "simulation")
ALTITUDE_KEYS = ("curve_m", "band_m", "layer_m", "layers")
ORIGIN_KEYS = ("lat_deg", "lon_deg", "alt_m")
AREA_KEYS = (*INLINE_POLYGONS, *FORMATS)
YAW_RATE_KEYS = ("max_yaw_rate_deg_s", "max_yaw_rate_rad_s")
VEHICLE_KEYS = ("frame", "min_speed_m_s", "cruise_speed_m_s", "max_speed_m_s", *YAW_RATE_KEYS, "speed_up_factor",
                "speed_slew_m_s2")
RADAR_KEYS = ("range_m", "sigma_m", "elevation_fov_deg")
GPS_KEYS = ("sigma_m",)
SUBTASK_KEYS = ("id", "fraction", "count", "priority", *CLOSED_SHAPES)
CENTRE_KEYS = ("center_m", "center_latlon_deg")
CIRCLE_KEYS = (*CENTRE_KEYS, "radius_m")
RACETRACK_KEYS = (*CIRCLE_KEYS, "length_m", "heading_deg")

ATA_NUMBERS: dict[str, tuple[float, float]] = {
    "curve_margin_m": (0.0, 10_000.0),
    "turn_radius_margin": (1.0, 10.0),
    "min_spacing_m": (0.1, MAX_RADAR_RANGE_M),
    "spacing_limit_fraction": (0.1, 1.0),
    "polish_fraction": (0.0, 2.0),
    "min_polish_s": (0.0, 86_400.0),
    "polish_decay": (0.0, 50.0),
    "max_polish_fraction": (0.0, 10.0),
    "measure_s": (1.0, 3_600.0),
    "measure_fraction": (0.0, 0.9),
    "polish_gain_1_s": (0.0, 3.0),
    "polish_gain_end": (0.0, 1.0),
    "polish_gain_end_optimistic": (0.0, 1.0),
    "polish_gain_end_span": (0.0, 1.0),
    "gap_filter_s": (0.0, 60.0),
    "control_period_s": (0.01, 1.0),
    "planning_wind_m_s": (0.0, 50.0),
}
"""The ``ata`` block's plain numbers with their ranges; the defaults are ``AtaParams``'s."""
ATA_KEYS = ("direction", "shrink", "fleet_size_hint", "max_iterations", "grow_distance_m", *ATA_NUMBERS)


def parse_mission(document: Any, path: str = "<memory>") -> Mission:
    """Validate a parsed YAML document; see ``mission_configs/*.yaml`` for the format.

    ``path`` is the mission file: referenced geometry files are found relative to its directory
    (for ``"<memory>"``, the working directory).
    """
    root = Node(document)
    root.known(ROOT_KEYS)
    references = References(Path(path).parent)
    origin = _origin(root.child("origin"))
    area_node = root.child("area")
    area_node.known(AREA_KEYS)
    area = _polygon(area_node, area_node.one_of(AREA_KEYS), origin, references, AREA)
    vehicle_node = root.child("vehicle")
    vehicle_node.known(VEHICLE_KEYS)
    frame = vehicle_node.choice("frame", ("plane", "copter"), default="plane")
    vehicle = _vehicle(vehicle_node, fixed_wing=frame == "plane")
    radar = root.child("radar")
    radar.known(RADAR_KEYS)
    gps = root.child("gps", optional=True)
    gps.known(GPS_KEYS)
    sensors = SensorModel(
        radar_range_m=radar.number("range_m", low=1.0, high=MAX_RADAR_RANGE_M),
        radar_sigma_m=radar.number("sigma_m", low=0.0, high=MAX_SIGMA_M, default=3.0),
        radar_elevation_fov_rad=math.radians(radar.number("elevation_fov_deg", low=1.0, high=180.0, default=180.0)),
        gps_sigma_m=gps.number("sigma_m", low=0.0, high=MAX_SIGMA_M, default=1.5),
    )
    ata = _ata(root.child("ata", optional=True), sensors, vehicle)
    spec_without_subtasks = MissionSpec(
        name=_mission_name(root), area_m=area, subtasks=(), vehicle=vehicle, sensors=sensors, ata=ata
    )
    subtasks = _subtasks(root.child("subtasks"), origin, references, spec_without_subtasks)
    spec = MissionSpec(
        name=spec_without_subtasks.name,
        area_m=area,
        subtasks=subtasks,
        vehicle=vehicle,
        sensors=sensors,
        ata=ata,
        altitude=_altitude(root, spec_without_subtasks),
        launch_m=_launch(root, origin, area),
    )
    _check_feasible(spec, root)
    simulation = root.child("simulation", optional=True)
    simulation.require_mapping()  # its contents are the simulators' to validate (sitl.config)
    resolved = references.resolved_document(document)
    return Mission(
        spec=spec,
        origin=origin,
        hash_bytes=mission_hash(resolved),
        path=path,
        document=resolved,
        frame=frame,
    )


def _mission_name(root: Node) -> str:
    """The ``name``, which names files (the --sitl demo's ``reports/sitl-<name>-n4-s1``).

    A path separator or a leading dot in it would put them outside their directory, or hide
    them, so it must be a plain file name (every shipped mission's is one).
    """
    name = root.string("name")
    if not MISSION_NAME.fullmatch(name):
        raise ConfigError(root.key("name"), f"must be a plain file name: {MISSION_NAME_RULE}", name)
    return name


def _launch(root: Node, origin: Origin, area: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...] | None:
    """The optional ``launch`` polygon, inline (``enu_m`` or ``latlon_deg``), inside the area.

    Where every aircraft is when the trigger's t0 comes: Step 2's first window is then sized
    from its farthest point instead of the whole area's (``core.plan.transit_window_s``).
    """
    node = root.child("launch", optional=True)
    if not node.value:
        return None
    node.known(INLINE_POLYGONS)
    launch = _polygon(node, node.one_of(INLINE_POLYGONS), origin, References(Path(".")), AREA)
    outside = Polygon(launch).difference(Polygon(area).buffer(1.0)).area
    if outside > 0.0:
        raise ConfigError(node.path, f"the launch area must lie inside the area ({outside:.0f} m^2 outside it)",
                          [list(p) for p in launch])
    return launch


def _altitude(root: Node, spec: MissionSpec) -> AltitudePlan | None:
    """The ``altitude`` block, checked against the radar's beam: the band must be one it covers."""
    node = root.child("altitude", optional=True)
    fov_rad = spec.sensors.radar_elevation_fov_rad
    if not node.value:
        if fov_rad < math.pi:
            raise ConfigError(
                root.child("radar").key("elevation_fov_deg"),
                "a radar with an elevation beam needs an altitude block (layers and a band it covers; see the "
                "built-in mission)", round(math.degrees(fov_rad), 3),
            )
        return None
    node.known(ALTITUDE_KEYS)
    low_m, high_m = ALTITUDE_RANGE_M
    plan = AltitudePlan(
        curve_m=node.number("curve_m", low=max(low_m, 1.0), high=high_m),
        band_m=node.number("band_m", low=0.0, high=1000.0, default=0.0),
        layer_m=node.number("layer_m", low=1.0, high=1000.0),
        layers=int(node.integer("layers", low=1, high=254)),
    )
    radar_m = spec.sensors.radar_range_m
    closest_m = min(spec.ata.min_spacing_m, spec.grow_distance_m)
    limit_m = band_limit_m(fov_rad, closest_m, radar_m, spec.ata.spacing_limit_fraction * radar_m)
    if plan.band_m > limit_m:
        raise ConfigError(
            node.key("band_m"),
            f"the radar cannot see across it: a +-{math.degrees(fov_rad) / 2:g} deg beam of {radar_m:g} m covers a "
            f"band of {limit_m:.1f} m at {closest_m:g} m (the closest spacing it counts at, or rho)",
            plan.band_m,
        )
    return plan


def _origin(node: Node) -> Origin:
    node.known(ORIGIN_KEYS)
    low_m, high_m = ALTITUDE_RANGE_M
    return Origin(
        lat_deg=node.number("lat_deg", low=-90.0, high=90.0),
        lon_deg=node.number("lon_deg", low=-180.0, high=180.0),
        alt_m=node.number("alt_m", low=low_m, high=high_m, default=0.0),
    )


def _vehicle(node: Node, *, fixed_wing: bool) -> VehicleLimits:
    min_speed = node.number("min_speed_m_s", low=0.0, high=MAX_SPEED_M_S)
    cruise = node.number("cruise_speed_m_s", low=0.1, high=MAX_SPEED_M_S)
    max_speed = node.number("max_speed_m_s", low=0.1, high=MAX_SPEED_M_S)
    if node.one_of(YAW_RATE_KEYS) == "max_yaw_rate_rad_s":
        yaw_rate = node.number("max_yaw_rate_rad_s", low=1e-3, high=4.0 * math.pi)
    else:
        yaw_rate = math.radians(node.number("max_yaw_rate_deg_s", low=0.05, high=720.0))
    k_up = node.number("speed_up_factor", low=1.0001, high=10.0, default=1.5)
    slew = node.number("speed_slew_m_s2", low=0.01, high=100.0, default=None)
    if fixed_wing and min_speed <= 0.0:
        raise ConfigError(node.key("min_speed_m_s"), "a fixed-wing aircraft needs a positive minimum speed", min_speed)
    if cruise < min_speed:
        raise ConfigError(node.key("cruise_speed_m_s"), f"below min_speed_m_s = {min_speed}", cruise)
    if cruise * k_up > max_speed + 1e-9:
        raise ConfigError(
            node.key("speed_up_factor"),
            f"cruise_speed_m_s * speed_up_factor = {cruise * k_up:g} exceeds max_speed_m_s = {max_speed:g}",
            k_up,
        )
    return VehicleLimits(
        min_speed_m_s=min_speed,
        cruise_speed_m_s=cruise,
        max_speed_m_s=max_speed,
        max_yaw_rate_rad_s=yaw_rate,
        speed_up_factor=k_up,
        fixed_wing=fixed_wing,
        speed_slew_m_s2=slew,
    )


def _ata(node: Node, sensors: SensorModel, vehicle: VehicleLimits) -> AtaParams:
    node.known(ATA_KEYS)
    defaults = AtaParams()
    numbers = {
        name: node.number(name, low=low, high=high, default=getattr(defaults, name))
        for name, (low, high) in ATA_NUMBERS.items()
    }
    direction = node.choice("direction", ("ccw", "cw"), default="ccw")
    grow = node.number("grow_distance_m", low=1.0, high=MAX_RADAR_RANGE_M, default=None)
    for name, value in (("grow_distance_m", grow), ("min_spacing_m", numbers["min_spacing_m"])):
        if value is not None and value >= sensors.radar_range_m:
            raise ConfigError(node.key(name), f"must be below radar.range_m = {sensors.radar_range_m:g}", value)
    wind_m_s = numbers["planning_wind_m_s"]
    if wind_m_s > 0.0 and airframe_speed_band(vehicle, wind_m_s) is None:
        raise ConfigError(
            node.key("planning_wind_m_s"),
            "the airframe holds no ground speed of [v_f, k_up v_f] at every heading in this wind (it needs "
            "vehicle.min_speed_m_s + wind below vehicle.max_speed_m_s - wind and k_up v_f, and v_f + wind "
            "at most vehicle.max_speed_m_s)",
            wind_m_s,
        )
    return AtaParams(
        direction=1 if direction == "ccw" else -1,
        grow_distance_m=grow,
        shrink=node.choice("shrink", ("geometric", "paper"), default=defaults.shrink),
        fleet_size_hint=node.integer("fleet_size_hint", low=2, high=MAX_FLEET, default=None),
        max_iterations=node.integer("max_iterations", low=1, high=100, default=defaults.max_iterations),
        **numbers,
    )


def _subtasks(node: Node, origin: Origin, references: References, spec: MissionSpec) -> tuple[Subtask, ...]:
    items = node.sequence(max_items=MAX_SUBTASKS)
    if not items:
        raise ConfigError(node.path, "at least one subtask is needed", node.value)
    subtasks: list[Subtask] = []
    seen: set[str] = set()
    area = Polygon(spec.area_m)
    for index in range(len(items)):
        sub = node.item(index)
        sub.known(SUBTASK_KEYS)
        subtask_id = sub.string("id")
        if subtask_id in seen:
            raise ConfigError(sub.key("id"), "duplicate subtask id", subtask_id)
        seen.add(subtask_id)
        share = sub.one_of(("fraction", "count"))
        fraction = sub.fraction("fraction") if share == "fraction" else None
        count = sub.integer("count", low=0, high=MAX_FLEET) if share == "count" else None
        trajectory = _trajectory(sub, origin, references, spec.turn_radius_m)
        outside = Polygon(trajectory).difference(area).area
        if outside > 1.0:
            raise ConfigError(sub.path, f"trajectory leaves the mission area by {outside:.0f} m^2", subtask_id)
        subtasks.append(
            Subtask(
                id=subtask_id,
                trajectory_m=trajectory,
                priority=sub.integer("priority", low=0, high=MAX_PRIORITY, default=index + 1),
                fraction=fraction,
                count=count,
            )
        )
    total = sum((s.fraction for s in subtasks if s.fraction is not None), Fraction(0))
    if total > 1:
        raise ConfigError(node.path, f"fractions add up to {total}, more than the whole fleet", str(total))
    counted = sum(s.count for s in subtasks if s.count is not None)
    if counted > MAX_FLEET:
        raise ConfigError(node.path, f"counts add up to more than {MAX_FLEET} aircraft", counted)
    priorities = [s.priority for s in subtasks]
    if len(set(priorities)) != len(priorities):
        raise ConfigError(node.path, "priorities must be distinct (they order the curve intervals)", priorities)
    return tuple(subtasks)


def _trajectory(sub: Node, origin: Origin, references: References, turn_radius_m: float) -> tuple[tuple[float, float], ...]:
    shape = sub.one_of(CLOSED_SHAPES)
    if shape in FORMATS:
        found = references.shape(sub, shape, TRAJECTORY)
        if found.kind == CIRCLE:  # becomes exactly the trajectory of the inline circle it stands for
            prefix = _reference_prefix(sub.child(shape), found)
            centre = _centre_m(found.latlon_deg[0], origin, sub.key(shape), prefix)
            radius_m = float(found.radius_m) if found.radius_m is not None else 0.0
            return _circle(centre, radius_m, turn_radius_m, sub.key(shape), prefix, found.radius_m)
    if shape not in ("circle", "racetrack"):
        return _polygon(sub, shape, origin, references, TRAJECTORY)
    node = sub.child(shape)
    node.known(CIRCLE_KEYS if shape == "circle" else RACETRACK_KEYS)
    if node.one_of(CENTRE_KEYS) == "center_m":
        centre = node.point("center_m", ENU_LIMITS)
    else:
        centre = _centre_m(node.point("center_latlon_deg", LATLON_LIMITS), origin, node.key("center_latlon_deg"), "")
    radius = node.number("radius_m", low=0.0, high=MAX_OFFSET_M)
    circle = _circle(centre, radius, turn_radius_m, node.key("radius_m"), "", radius)
    if shape == "circle":
        return circle
    return tuple(
        geometry.racetrack(
            centre,
            node.number("length_m", low=0.0, high=2.0 * MAX_OFFSET_M),
            radius,
            math.radians(node.number("heading_deg", low=-360.0, high=360.0, default=0.0)),
        )
    )


def _centre_m(centre_deg: tuple[float, float], origin: Origin, key_path: str, prefix: str) -> tuple[float, float]:
    (centre,) = _to_enu([centre_deg], origin)
    _check_offsets([centre], [centre_deg], key_path, prefix, noun="the centre")
    return centre


def _circle(
    centre: tuple[float, float], radius_m: float, turn_radius_m: float, key_path: str, prefix: str, value: Any
) -> tuple[tuple[float, float], ...]:
    """A circle trajectory (or a racetrack's turns), checked against the planning turn radius.

    The upper bound matters for a .plan circle: its vertices are ~2 m apart, so a radius typed
    in the wrong unit would build millions of them before any other check could object.
    """
    if radius_m > MAX_OFFSET_M:
        raise ConfigError(key_path, f"{prefix}radius {radius_m:g} m is more than {MAX_OFFSET_M / 1000:g} km", value)
    if radius_m < turn_radius_m:
        raise ConfigError(key_path, f"{prefix}radius {radius_m:g} m is tighter than the planning turn radius {turn_radius_m:.1f} m", value)
    return tuple(geometry.circle(centre, radius_m))


def _polygon(node: Node, form: str, origin: Origin, references: References, use: str) -> tuple[tuple[float, float], ...]:
    """The vertices in local metres of ``node``'s polygon given as ``form``: inline or referenced.

    ``use`` (the area or a trajectory) decides which shapes of a referenced file may be meant.
    """
    key_path = node.key(form)
    if form == "enu_m":
        points = node.child(form).points(ENU_LIMITS, max_items=MAX_VERTICES)
        return _checked_polygon(points, points, key_path, "", noun=None)
    if form == "latlon_deg":
        geodetic = node.child(form).points(LATLON_LIMITS, max_items=MAX_VERTICES)
        return _checked_polygon(_to_enu(geodetic, origin), geodetic, key_path, "", noun=None)
    shape = references.shape(node, form, use)
    reference = node.child(form)
    prefix = _reference_prefix(reference, shape)
    if len(shape.latlon_deg) > MAX_VERTICES:
        raise ConfigError(key_path, f"{prefix}more than {MAX_VERTICES} vertices", reference.value)
    return _checked_polygon(_to_enu(shape.latlon_deg, origin), list(shape.latlon_deg), key_path, prefix, noun="vertex")


def _reference_prefix(reference: Node, shape: Shape) -> str:
    """``site.kml: Placemark 0 'Area' (polygon, 5 vertices): ``, to start an error message."""
    file_name = reference.value if isinstance(reference.value, str) else reference.mapping.get("file")
    return f"{file_name}: {describe(shape)}: "


def _to_enu(points_deg: Any, origin: Origin) -> list[tuple[float, float]]:
    return enu_of_latlon(list(points_deg), origin.lat_deg, origin.lon_deg, origin.alt_m)


def _checked_polygon(
    points_m: list[tuple[float, float]], written: list[Any], key_path: str, prefix: str, *, noun: str | None
) -> tuple[tuple[float, float], ...]:
    """Enough vertices, none too far, no crossing edges; errors show the vertices as written."""
    if len(points_m) < 3:
        raise ConfigError(key_path, f"{prefix}a polygon needs at least 3 points", written)
    _check_offsets(points_m, written, key_path, prefix, noun=noun)
    polygon = Polygon(points_m)
    if not polygon.is_valid or polygon.area <= 0.0:
        raise ConfigError(key_path, f"{prefix}the polygon is not simple (its edges cross or it has no area)", written)
    return tuple(points_m)


def _check_offsets(
    points_m: list[tuple[float, float]], written: list[Any], key_path: str, prefix: str, *, noun: str | None
) -> None:
    """No point beyond ``MAX_OFFSET_M``. ``noun`` None: an inline list, whose item path is named."""
    for index, (east, north) in enumerate(points_m):
        if max(abs(east), abs(north)) > MAX_OFFSET_M:
            where = f"{key_path}[{index}]" if noun is None else key_path
            what = "" if noun is None else (f"{noun} {index} " if noun == "vertex" else f"{noun} ")
            raise ConfigError(
                where,
                f"{prefix}{what}lies {math.hypot(east, north) / 1000:.0f} km from the origin (at most {MAX_OFFSET_M / 1000:g} km)",
                list(written[index]),
            )


def _check_feasible(spec: MissionSpec, root: Node) -> None:
    """The fleet must be able to fly the first curve and count itself on it."""
    try:
        geometry.largest_admissible_curve(
            spec.area_m,
            turn_radius_m=spec.turn_radius_m,
            margin_m=spec.ata.curve_margin_m,
            grow_distance_m=spec.grow_distance_m,
            direction=spec.ata.direction,
        )
    except ValueError as exc:
        raise ConfigError(root.key("area"), f"no admissible curve fits: {exc}") from None
