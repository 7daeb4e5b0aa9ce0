"""A whole mission drawn for a map, so an operator can check it in QGroundControl or Google Earth.

Drawn: the mission area; every distinct curve of the schedule, each with the curves its
iteration may fly around it (Q_k the common curve, Q'_k the grown curve of the check, Q''_k
the inner curve of the recheck where it has one), named ``Q_0``, ``Q'_0``, ``Q''_0``, ...;
and each subtask's trajectory, named by its id. The shrink schedule ends on the shortest
admissible curve, which it repeats up to the iteration cap; a repeated curve is drawn once,
named by its first iteration, and its description lists them all.

Everything is computed from the mission alone (``core.plan``), exactly as every aircraft
computes it, and converted to latitude and longitude about the mission's origin (``enu``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from ata_companion.core import plan
from ata_companion.geo.enu import latlon_of_enu
from ata_companion.geo.geojson import write_geojson
from ata_companion.geo.kml import write_kml
from ata_companion.geo.plan import write_plan
from ata_companion.geo.shapes import Outline

if TYPE_CHECKING:
    from ata_companion.mission import Mission

EXPORT_FORMATS = ("plan", "geojson", "kml")

DECIMALS = 8
"""Degrees are written to 8 decimals, about a millimetre: the round trip through East-North
metres leaves float noise in the last digits (36.780988000000015), which a map cannot show
and an operator comparing a vertex with the one typed in should not have to read past."""


def export_mission(mission: Mission, fmt: str) -> str:
    """The mission as the text of a ``.plan``, GeoJSON or KML file (``fmt``)."""
    outlines = mission_outlines(mission)
    origin = mission.origin
    if fmt == "plan":
        return write_plan(
            outlines,
            (origin.lat_deg, origin.lon_deg, origin.alt_m),
            fixed_wing=mission.frame == "plane",
            cruise_speed_m_s=mission.spec.vehicle.cruise_speed_m_s,
        )
    if fmt == "geojson":
        return write_geojson(outlines)
    if fmt == "kml":
        return write_kml(outlines, mission.name)
    raise ValueError(f"unknown export format {fmt!r}; expected one of {', '.join(EXPORT_FORMATS)}")


def mission_outlines(mission: Mission) -> list[Outline]:
    """The area, the schedule's curves and the subtask trajectories, in that order."""
    spec = mission.spec
    origin = mission.origin

    def degrees(points_m: Sequence[Sequence[float]]) -> tuple[tuple[float, float], ...]:
        latlon = latlon_of_enu(points_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
        return tuple((round(lat, DECIMALS), round(lon, DECIMALS)) for lat, lon in latlon)

    outlines = [Outline("area", "area", degrees(spec.area_m), f"mission area of {spec.name}")]
    iterations_of: dict[float, list[int]] = {}
    for iteration, length_m in enumerate(plan.schedule_m(spec)):
        iterations_of.setdefault(length_m, []).append(iteration)
    for length_m, iterations in iterations_of.items():
        curve = plan.curve_for(spec, length_m)
        if curve is None:  # the fleet cannot fly this one, nor any later
            break
        k, when = iterations[0], _iterations(iterations)
        outlines.append(Outline(f"Q_{k}", "curve", degrees(curve.vertices_m),
                                f"{when}: the common curve, {curve.length_m:.0f} m, {_sense(curve.direction)}"))
        grown = plan.grown_for(spec, length_m)
        outlines.append(Outline(f"Q'_{k}", "curve", degrees(grown.vertices_m),
                                f"{when}: the check's grown curve, {grown.length_m:.0f} m, {_sense(grown.direction)}"))
        inner = plan.inner_for(spec, length_m)
        if inner is not None:
            outlines.append(Outline(f"Q''_{k}", "curve", degrees(inner.vertices_m),
                                    f"{when}: the recheck's inner curve, {inner.length_m:.0f} m, {_sense(inner.direction)}"))
    for subtask in spec.subtasks:
        share = f"fraction {subtask.fraction}" if subtask.fraction is not None else f"count {subtask.count}"
        outlines.append(Outline(subtask.id, "trajectory", degrees(subtask.trajectory_m),
                                f"subtask {subtask.id}: {share}, priority {subtask.priority}"))
    return outlines


def _iterations(iterations: list[int]) -> str:
    if len(iterations) == 1:
        return f"iteration {iterations[0]}"
    return f"iterations {iterations[0]}-{iterations[-1]}"


def _sense(direction: int) -> str:
    return "flown counter-clockwise" if direction > 0 else "flown clockwise"
