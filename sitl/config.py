"""What the simulator reads from a mission file, validated, with errors naming the YAML key path.

The simulator deliberately has its own small parser instead of the agent's: the two programs
share the file format, not code, so a misreading on one side cannot hide the same misreading
on the other. Only the keys the world needs are read; everything else is the agent's business.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
import yaml

from sitl.faults import parse_faults

FRAMES = ("plane", "copter")


class SitlConfigError(ValueError):
    """A mission file the simulator cannot use; the message names the key path and value."""

    def __init__(self, message: str, key_path: str = "", problem: str = "") -> None:
        super().__init__(message)
        self.key_path = key_path
        self.problem = problem or message


@dataclass(frozen=True, slots=True)
class Origin:
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True, slots=True)
class SensorNoise:
    """What ``simulation.noise: true`` switches on: the world's sensor errors.

    The defaults follow the fleet's own sensor model (``gps.sigma_m``, ``radar.sigma_m``),
    plus a bearing error and a miss rate the fleet's model has no key for.
    """

    gps_sigma_m: float
    radar_range_sigma_m: float
    radar_bearing_sigma_rad: float
    radar_miss_probability: float


DEFAULT_RADAR_BEARING_SIGMA_DEG = 0.5
"""A small FMCW radar's bearing error (one sigma), as the sweeps in the README assume."""

DEFAULT_RADAR_MISS_PROBABILITY = 0.02
"""Share of true contacts a noisy radar drops from a scan."""

DEFAULT_TICK_HZ = 20.0
"""The MAVLink simulator's steps per simulated second (streams up to this rate).

The lockstep harness steps the same world once per control period instead: the Dubins arcs
are exact for the piecewise-constant commands both shells apply, so the step size does not
change the flight, only how often the world can be looked at.
"""


@dataclass(frozen=True, slots=True)
class Simulation:
    """The ``simulation`` block: where the fleet starts and how the world behaves.

    Only the simulators read it (the lockstep harness and ``ata-sitl``, through one world
    builder, ``sitl.build``), so a seed means the same fleet and the same noise in both.
    """

    altitude_m: float
    altitude_layer_m: float
    scatter_enu_m: tuple[tuple[float, float], ...]
    min_separation_m: float
    noise: bool
    sensor_noise: SensorNoise
    tick_hz: float
    radar_rate_hz: float
    telemetry_rate_hz: float
    faults: str
    """``simulation.faults``: the fault profiles a run flies when its command line names none,
    as ``--faults`` writes them (``"sensors,wind"``; ``""``: none)."""


@dataclass(frozen=True, slots=True)
class SitlMission:
    """The mission as the world sees it: metres in the mission's local ENU frame."""

    name: str
    origin: Origin
    area_enu_m: tuple[tuple[float, float], ...]
    frame: str
    min_speed_m_s: float
    cruise_speed_m_s: float
    max_speed_m_s: float
    max_yaw_rate_rad_s: float
    speed_slew_m_s2: float  # the autopilot's rate limit on its speed setpoint (inf: none)
    radar_range_m: float
    radar_elevation_fov_rad: float
    gps_sigma_m: float
    simulation: Simulation

    @property
    def fixed_wing(self) -> bool:
        return self.frame == "plane"


SIMULATION_KEYS = (
    "altitude_m", "altitude_layer_m", "scatter", "min_separation_m", "noise", "sensor_noise",
    "tick_hz", "radar_rate_hz", "telemetry_rate_hz", "faults",
)
SENSOR_NOISE_KEYS = ("gps_sigma_m", "radar_range_sigma_m", "radar_bearing_sigma_deg", "radar_miss_probability")
POLYGON_KEYS = ("enu_m", "latlon_deg")
TICK_HZ_RANGE = (1.0, 1000.0)
"""Simulation steps per simulated second: ``simulation.tick_hz`` and ``--tick-hz`` alike."""

MAX_COORDINATE_M = 1.0e6
"""No mission spans more than 1000 km from its origin; a larger number is a typo."""


class _MissionLoader(yaml.SafeLoader):
    """YAML 1.2's numbers with an exponent (``1e6``, ``1.5e2``): the agent reads them as numbers,
    where plain YAML 1.1 reads strings, and the two programs must agree on the file format.
    A key given twice in one mapping is refused, as the agent refuses it: YAML would silently
    use the last, and the simulator would fly what its reader did not mean."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._checked: set[int] = set()

    def flatten_mapping(self, node: yaml.MappingNode) -> None:
        if id(node) not in self._checked:  # as written, before merge keys fold other mappings in
            self._checked.add(id(node))
            lines: dict[str, int] = {}
            for key_node, _value in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, yaml.ScalarNode):
                    continue
                line = key_node.start_mark.line + 1
                first = lines.setdefault(key_node.value, line)
                if first != line:
                    raise SitlConfigError(
                        f"key {key_node.value!r} given twice, on lines {first} and {line}; keep one "
                        "(YAML would silently use the last)"
                    )
        super().flatten_mapping(node)


_MissionLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$"),
    list("-+.0123456789"),
)


def load_mission(path: str | Path) -> SitlMission:
    """Read and validate a mission file; raise SitlConfigError with the key path on any problem."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise SitlConfigError(f"{path}: cannot read mission file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise SitlConfigError(
            f"{path}: the mission file is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})"
        ) from None
    try:
        raw = yaml.load(text, Loader=_MissionLoader)
    except yaml.YAMLError as exc:
        raise SitlConfigError(f"{path}: not valid YAML ({exc})") from None
    except SitlConfigError as exc:
        raise SitlConfigError(f"{path}: {exc}") from None
    return parse_mission(raw, source=str(path))


def parse_mission(raw: Any, source: str = "<mission>") -> SitlMission:
    reader = _Reader(source)
    if not isinstance(raw, dict):
        raise SitlConfigError(f"{source}: the top level must be a mapping")
    origin_raw = reader.mapping(raw, "origin")
    origin = Origin(
        lat_deg=reader.number(origin_raw, "origin.lat_deg", lo=-90.0, hi=90.0),
        lon_deg=reader.number(origin_raw, "origin.lon_deg", lo=-180.0, hi=180.0),
        alt_m=reader.number(origin_raw, "origin.alt_m", default=0.0),
    )
    area = reader.polygon(reader.mapping(raw, "area"), "area", origin)
    vehicle = reader.mapping(raw, "vehicle")
    frame = reader.choice(vehicle, "vehicle.frame", FRAMES)
    min_speed = reader.number(vehicle, "vehicle.min_speed_m_s", lo=0.0)
    cruise = reader.number(vehicle, "vehicle.cruise_speed_m_s", lo=0.0)
    max_speed = reader.number(vehicle, "vehicle.max_speed_m_s", lo=0.0, strict_lo=True)
    if not min_speed <= cruise <= max_speed:
        raise SitlConfigError(
            f"{source}: vehicle: need min_speed_m_s <= cruise_speed_m_s <= max_speed_m_s, "
            f"got {min_speed}, {cruise}, {max_speed}"
        )
    if frame == "plane" and min_speed <= 0.0:
        raise SitlConfigError(f"{source}: vehicle.min_speed_m_s: a plane needs a positive stall margin, got {min_speed}")
    yaw_rate_deg_s = reader.number(vehicle, "vehicle.max_yaw_rate_deg_s", lo=0.0, strict_lo=True)
    speed_slew = reader.number(vehicle, "vehicle.speed_slew_m_s2", lo=0.0, strict_lo=True, default=math.inf)
    radar = reader.mapping(raw, "radar")
    radar_range_m = reader.number(radar, "radar.range_m", lo=0.0, strict_lo=True)
    radar_sigma_m = reader.number(radar, "radar.sigma_m", lo=0.0, default=0.0)
    radar_fov_deg = reader.number(radar, "radar.elevation_fov_deg", lo=0.0, hi=180.0, strict_lo=True, default=180.0)
    gps = reader.mapping(raw, "gps", default={})
    gps_sigma_m = reader.number(gps, "gps.sigma_m", lo=0.0, default=0.0)
    launch = reader.polygon(raw["launch"], "launch", origin) if isinstance(raw.get("launch"), dict) else area
    simulation = _simulation(reader, reader.mapping(raw, "simulation", default={}), origin, launch, gps_sigma_m, radar_sigma_m)
    return SitlMission(
        name=str(raw.get("name", Path(source).stem)),
        origin=origin,
        area_enu_m=area,
        frame=frame,
        min_speed_m_s=min_speed,
        cruise_speed_m_s=cruise,
        max_speed_m_s=max_speed,
        max_yaw_rate_rad_s=math.radians(yaw_rate_deg_s),
        speed_slew_m_s2=speed_slew,
        radar_range_m=radar_range_m,
        radar_elevation_fov_rad=math.radians(radar_fov_deg),
        gps_sigma_m=gps_sigma_m,
        simulation=simulation,
    )


def _simulation(
    reader: _Reader, sim: dict, origin: Origin, default_scatter: tuple[tuple[float, float], ...], gps_sigma_m: float,
    radar_sigma_m: float,
) -> Simulation:
    """The ``simulation`` block, every key checked (a typo there would silently change a run).

    Without a ``scatter`` the fleet starts in ``default_scatter``: the mission's launch area,
    or its area.
    """
    reader.known_keys(sim, "simulation", SIMULATION_KEYS)
    if "scatter" in sim:
        scatter_raw = reader.mapping(sim, "simulation.scatter")
        reader.known_keys(scatter_raw, "simulation.scatter", POLYGON_KEYS)
        scatter_area = reader.polygon(scatter_raw, "simulation.scatter", origin)
    else:
        scatter_area = default_scatter
    noise_raw = reader.mapping(sim, "simulation.sensor_noise", default={})
    reader.known_keys(noise_raw, "simulation.sensor_noise", SENSOR_NOISE_KEYS)
    sensor_noise = SensorNoise(
        gps_sigma_m=reader.number(noise_raw, "simulation.sensor_noise.gps_sigma_m", lo=0.0, hi=100.0, default=gps_sigma_m),
        radar_range_sigma_m=reader.number(
            noise_raw, "simulation.sensor_noise.radar_range_sigma_m", lo=0.0, hi=100.0, default=radar_sigma_m
        ),
        radar_bearing_sigma_rad=math.radians(reader.number(
            noise_raw, "simulation.sensor_noise.radar_bearing_sigma_deg", lo=0.0, hi=30.0,
            default=DEFAULT_RADAR_BEARING_SIGMA_DEG,
        )),
        radar_miss_probability=reader.number(
            noise_raw, "simulation.sensor_noise.radar_miss_probability", lo=0.0, hi=1.0,
            default=DEFAULT_RADAR_MISS_PROBABILITY,
        ),
    )
    return Simulation(
        altitude_m=reader.number(sim, "simulation.altitude_m", lo=0.0, hi=10_000.0, default=50.0),
        altitude_layer_m=reader.number(sim, "simulation.altitude_layer_m", lo=0.0, hi=1_000.0, default=0.0),
        scatter_enu_m=scatter_area,
        min_separation_m=reader.number(sim, "simulation.min_separation_m", lo=0.0, hi=10_000.0, default=0.0),
        noise=reader.boolean(sim, "simulation.noise", default=False),
        sensor_noise=sensor_noise,
        tick_hz=reader.number(sim, "simulation.tick_hz", lo=TICK_HZ_RANGE[0], hi=TICK_HZ_RANGE[1], default=DEFAULT_TICK_HZ),
        radar_rate_hz=reader.number(sim, "simulation.radar_rate_hz", lo=0.0, hi=1000.0, strict_lo=True, default=10.0),
        telemetry_rate_hz=reader.number(
            sim, "simulation.telemetry_rate_hz", lo=0.0, hi=1000.0, strict_lo=True, default=10.0
        ),
        faults=reader.fault_profiles(sim, "simulation.faults"),
    )


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> SitlConfigError:
        return SitlConfigError(f"{self.source}: {key}: {problem}", key, problem)

    def mapping(self, parent: dict, key: str, default: dict | None = None) -> dict:
        leaf = key.rsplit(".", 1)[-1]
        if leaf not in parent or parent[leaf] is None:
            if default is not None:
                return default
            raise self.fail(key, "missing")
        value = parent[leaf]
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a mapping, got {value!r}")
        return value

    def number(
        self,
        parent: dict,
        key: str,
        lo: float | None = None,
        hi: float | None = None,
        strict_lo: bool = False,
        default: float | None = None,
    ) -> float:
        leaf = key.rsplit(".", 1)[-1]
        if leaf not in parent:
            if default is not None:
                return default
            raise self.fail(key, "missing")
        value = parent[leaf]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, f"must be a number, got {value!r}")
        value = float(value)
        if lo is not None and (value < lo or (strict_lo and value == lo)):
            raise self.fail(key, f"must be {'>' if strict_lo else '>='} {lo}, got {value}")
        if hi is not None and value > hi:
            raise self.fail(key, f"must be <= {hi}, got {value}")
        return value

    def known_keys(self, parent: dict, key: str, known: tuple[str, ...]) -> None:
        """An unknown key is an error that suggests the nearest known one."""
        for name in parent:
            if name not in known:
                close = difflib.get_close_matches(str(name), known, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; known keys: {', '.join(known)}"
                raise self.fail(f"{key}.{name}", f"unknown key{hint}")

    def boolean(self, parent: dict, key: str, default: bool) -> bool:
        leaf = key.rsplit(".", 1)[-1]
        value = parent.get(leaf, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {value!r}")
        return value

    def fault_profiles(self, parent: dict, key: str) -> str:
        """A list of profile names (``[sensors, wind]``) or one string as ``--faults`` takes it
        (``sensors,wind``), each name checked; the canonical comma-joined form."""
        leaf = key.rsplit(".", 1)[-1]
        value = parent.get(leaf)
        if value is None:
            return ""
        if isinstance(value, str):
            names = [part.strip() for part in value.split(",")]
            paths = [key] * len(names)
        elif isinstance(value, list):
            names, paths = value, [f"{key}[{k}]" for k in range(len(value))]
        else:
            raise self.fail(key, f"must be a list of fault profile names or one string of them, got {value!r}")
        kept = []
        for name, path in zip(names, paths):
            if not isinstance(name, str) or not name.strip():
                raise self.fail(path, f"must be a fault profile name, got {name!r}")
            try:
                parse_faults(name)
            except ValueError as exc:
                raise self.fail(path, str(exc)) from None
            if name.strip() != "none":
                kept.append(name.strip())
        return ",".join(kept)

    def choice(self, parent: dict, key: str, options: tuple[str, ...]) -> str:
        leaf = key.rsplit(".", 1)[-1]
        value = parent.get(leaf)
        if value not in options:
            raise self.fail(key, f"must be one of {', '.join(options)}, got {value!r}")
        return value

    def polygon(self, parent: dict, key: str, origin: Origin) -> tuple[tuple[float, float], ...]:
        referenced = sorted(set(parent) & {"plan", "kml", "geojson"})
        if referenced:
            raise self.fail(
                f"{key}.{referenced[0]}",
                "the simulator reads inline missions only; write one with the same hash by "
                "'ata-companion export --config FILE --format yaml --out inline.yaml'",
            )
        if ("enu_m" in parent) == ("latlon_deg" in parent):
            raise self.fail(key, "give exactly one of enu_m or latlon_deg")
        sub = "enu_m" if "enu_m" in parent else "latlon_deg"
        points = parent[sub]
        path = f"{key}.{sub}"
        if not isinstance(points, list) or len(points) < 3:
            raise self.fail(path, f"must be a list of at least 3 points, got {points!r}")
        pairs = []
        for k, point in enumerate(points):
            if (
                not isinstance(point, list)
                or len(point) != 2
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in point)
            ):
                raise self.fail(f"{path}[{k}]", f"must be a pair of numbers, got {point!r}")
            pairs.append((float(point[0]), float(point[1])))
        if sub == "latlon_deg":
            lat = np.array([p[0] for p in pairs])
            lon = np.array([p[1] for p in pairs])
            if np.any(np.abs(lat) > 90) or np.any(np.abs(lon) > 180):
                raise self.fail(path, "latitude must be in [-90, 90] and longitude in [-180, 180]")
            east, north, _ = pymap3d.geodetic2enu(lat, lon, origin.alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
            pairs = [(float(e), float(n)) for e, n in zip(np.atleast_1d(east), np.atleast_1d(north))]
        far = next((p for p in pairs if max(abs(p[0]), abs(p[1])) > MAX_COORDINATE_M), None)
        if far is not None:
            raise self.fail(path, f"vertex {far} is more than {MAX_COORDINATE_M / 1000:.0f} km from the origin")
        area2 = 0.0
        for (ax, ay), (bx, by) in zip(pairs, pairs[1:] + pairs[:1]):
            area2 += ax * by - bx * ay
        if abs(area2) < 1e-6:
            raise self.fail(path, "polygon has zero area")
        return tuple(pairs)
