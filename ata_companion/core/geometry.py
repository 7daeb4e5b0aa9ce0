"""Planning the curves of the algorithm: Q_k (Step 1), its shrinking (Step 4) and growing.

Admissibility is a curvature bound: a Dubins car flies a curve exactly iff its curvature
magnitude never exceeds ``1 / turn_radius_m``. Morphology gives it cheaply:

* an *opening* with radius r (erode r, dilate r) rounds every convex corner to radius >= r;
* a *closing* with radius c (dilate c, erode c) rounds every concave corner to radius >= c
  and keeps convex radii that were already >= r at >= r.

Growing a curve by rho (Step 4, the Minkowski sum with a disc) adds rho to convex radii and
takes rho from concave ones, so concave corners are rounded to ``turn_radius + rho`` to keep
the grown curve Q' admissible too. The region is first eroded by ``margin + rho`` so that Q'
still lies ``margin`` inside the area.

Every aircraft plans these curves on its own and they must agree to the last bit: all
operations are deterministic functions of their inputs (GEOS buffers with fixed parameters,
fixed bisection schedules, no randomness, no caches keyed on anything but the inputs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from ata_companion.core.curve import DEFAULT_SPACING_M, ClosedCurve

# Segments per quarter circle in every buffer. At 64 the chord of a 112 m arc is 2.7 m and the
# offsets of chords (not arcs) shrink radii by < 0.02 %, well inside the admissibility margin.
QUAD_SEGS = 64

# Containment slack for the polygonal approximation of buffers (metres).
_CONTAIN_TOL_M = 0.05

_SHRINK_BISECTIONS = 40

# Radii used for rounding are this much larger than required: offsetting the chords of an
# already polygonal arc (rather than the arc) tightens it by a few 0.1 %, and the curves must
# pass a curvature check against the nominal radius.
_RADIUS_SLACK = 1.005


def _largest(geom: BaseGeometry) -> Polygon | None:
    """The largest polygon of a (multi)polygon result, its holes filled; None if empty.

    Ties in area (symmetric areas split evenly) go to the piece with the larger centroid
    (x, then y), so every aircraft picks the same one.
    """
    if geom.is_empty:
        return None
    if isinstance(geom, Polygon):
        parts = [geom]
    elif isinstance(geom, MultiPolygon):
        parts = list(geom.geoms)
    else:
        parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]
    parts = [p for p in parts if not p.is_empty and p.area > 0.0]
    if not parts:
        return None
    best = max(parts, key=lambda p: (round(p.area, 6), p.centroid.x, p.centroid.y))
    return Polygon(best.exterior)


def _buffer(geom: BaseGeometry, distance_m: float) -> BaseGeometry:
    return geom.buffer(distance_m, quad_segs=QUAD_SEGS, join_style="round")


def _opening(geom: BaseGeometry, radius_m: float) -> BaseGeometry:
    return _buffer(_buffer(geom, -radius_m), radius_m)


def _closing(geom: BaseGeometry, radius_m: float) -> BaseGeometry:
    return _buffer(_buffer(geom, radius_m), -radius_m)


def _area_polygon(area_m: Sequence[Sequence[float]] | Polygon) -> Polygon:
    polygon = area_m if isinstance(area_m, Polygon) else Polygon([(float(x), float(y)) for x, y in area_m])
    if not polygon.is_valid:
        raise ValueError("the area polygon is not simple (its edges cross)")
    if polygon.area <= 0.0:
        raise ValueError("the area polygon has no area")
    return polygon


def _admissible_region(allowed: Polygon, turn_radius_m: float, concave_radius_m: float) -> Polygon | None:
    """Largest region found inside ``allowed`` with convex radii >= r and concave >= c.

    The closing that rounds concave corners adds material within ``c`` of the opened set,
    which can poke out of ``allowed`` at its reflex corners. When it does, the allowed
    region is eroded by the smallest extra distance (bisection) that keeps the result
    inside. For convex areas the closing changes nothing and no extra erosion is needed.
    """
    limit = _buffer(allowed, _CONTAIN_TOL_M)

    def attempt(extra_m: float) -> Polygon | None:
        base = allowed if extra_m == 0.0 else _buffer(allowed, -extra_m)
        opened = _largest(_opening(base, turn_radius_m))
        if opened is None:
            return None
        return _largest(_closing(opened, concave_radius_m))

    first = attempt(0.0)
    if first is None or limit.contains(first):
        return first
    lo, hi = 0.0, concave_radius_m
    best = attempt(hi)
    if best is None or not limit.contains(best):
        return None
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        candidate = attempt(mid)
        if candidate is not None and limit.contains(candidate):
            hi, best = mid, candidate
        else:
            lo = mid
        if hi - lo < 0.05:
            break
    return best


def largest_admissible_curve(
    area_m: Sequence[Sequence[float]] | Polygon,
    turn_radius_m: float,
    margin_m: float,
    grow_distance_m: float,
    direction: int,
    spacing_m: float = DEFAULT_SPACING_M,
) -> ClosedCurve:
    """Step 1: the largest closed curve in the area that the fleet can fly exactly.

    The curve Q has |curvature| <= 1 / turn_radius_m; its growth Q' by ``grow_distance_m``
    (Step 4) is admissible as well and stays ``margin_m`` inside the area. Raises
    ``ValueError`` naming the sizes when nothing admissible fits.
    """
    if turn_radius_m <= 0.0:
        raise ValueError(f"turn_radius_m must be positive, got {turn_radius_m}")
    if margin_m < 0.0 or grow_distance_m < 0.0:
        raise ValueError(f"margin_m and grow_distance_m must not be negative, got {margin_m}, {grow_distance_m}")
    area = _area_polygon(area_m)
    allowed = _largest(_buffer(area, -(margin_m + grow_distance_m)))
    if allowed is None:
        raise ValueError(
            f"the area is too narrow: nothing is left after keeping margin {margin_m:.1f} m "
            f"plus grow distance {grow_distance_m:.1f} m from its edges"
        )
    region = _admissible_region(
        allowed, turn_radius_m * _RADIUS_SLACK, (turn_radius_m + grow_distance_m) * _RADIUS_SLACK
    )
    if region is None:
        raise ValueError(
            f"no closed curve with turn radius {turn_radius_m:.1f} m fits in the area once "
            f"margin {margin_m:.1f} m and grow distance {grow_distance_m:.1f} m are kept from its edges"
        )
    return ClosedCurve.from_polygon(region, direction, spacing_m=spacing_m)


def _shrunk(region: Polygon, erode_m: float, turn_radius_m: float) -> Polygon | None:
    # Eroding by d then opening by r is one erosion by d + r followed by a dilation by r.
    return _largest(_buffer(_buffer(region, -(erode_m + turn_radius_m)), turn_radius_m))


def curve_of_length(
    base: ClosedCurve,
    target_length_m: float,
    turn_radius_m: float,
    tolerance: float = 1e-3,
    spacing_m: float | None = None,
) -> ClosedCurve | None:
    """A curve of about ``target_length_m`` inside ``base``'s region, or None if none fits.

    The region is eroded by d and re-opened with ``turn_radius_m``, so convex radii stay
    >= r and concave radii only grow (the grown curve stays admissible and, being inside the
    base's growth, inside the area). d is found by bisection to a relative length error of
    ``tolerance``. When the region splits while shrinking, the length of its largest piece
    jumps and the target may not be hit exactly; the closest curve found is returned, so the
    caller should use the returned curve's ``length_m``.
    """
    if target_length_m >= base.length_m * (1.0 - tolerance):
        if target_length_m > base.length_m * (1.0 + tolerance):
            raise ValueError(f"target {target_length_m:.1f} m is longer than the base curve {base.length_m:.1f} m")
        return base
    if target_length_m < 2.0 * math.pi * turn_radius_m:
        return None
    spacing = base.spacing_m if spacing_m is None else spacing_m
    region = base.polygon
    minx, miny, maxx, maxy = region.bounds
    lo, hi = 0.0, 0.5 * min(maxx - minx, maxy - miny)
    best: tuple[float, Polygon] | None = None
    for _ in range(_SHRINK_BISECTIONS):
        mid = 0.5 * (lo + hi)
        candidate = _shrunk(region, mid, turn_radius_m * _RADIUS_SLACK)
        if candidate is None:
            hi = mid
            continue
        length = candidate.exterior.length
        error = abs(length - target_length_m)
        if best is None or error < best[0]:
            best = (error, candidate)
        if error <= tolerance * target_length_m:
            break
        if length > target_length_m:
            lo = mid
        else:
            hi = mid
    if best is None:
        return None
    return ClosedCurve.from_polygon(best[1], base.direction, spacing_m=spacing)


def grown_curve(curve: ClosedCurve, rho_m: float) -> ClosedCurve:
    """Q' of Step 4: the boundary of Q's region grown by a disc of radius ``rho_m``.

    Same direction as ``curve``; its own centre and reference point.
    """
    if rho_m < 0.0:
        raise ValueError(f"rho_m must not be negative, got {rho_m}")
    grown = _largest(_buffer(curve.polygon, rho_m))
    if grown is None:  # cannot happen for a non-empty region and rho >= 0
        raise ValueError("growing the curve produced nothing")
    return ClosedCurve.from_polygon(grown, curve.direction, spacing_m=curve.spacing_m)


def inner_curve(curve: ClosedCurve, rho_m: float, turn_radius_m: float, reach_m: float) -> ClosedCurve | None:
    """Q''_k of the recheck: Q's region shrunk by ``rho_m`` as ``curve_of_length`` shrinks it.

    Flown the other way round, like Q'_k; admissible for the same reason as the shrunk curves
    (convex radii >= ``turn_radius_m``, concave ones only grow). None when nothing is left,
    or when a stretch of Q lies farther than ``reach_m`` from the inner curve: an aircraft on
    it must pass within radar range of every point of Q.
    """
    if rho_m <= 0.0:
        raise ValueError(f"rho_m must be positive, got {rho_m}")
    inner = _shrunk(curve.polygon, rho_m, turn_radius_m * _RADIUS_SLACK)
    if inner is None or curve.polygon.exterior.hausdorff_distance(inner.exterior) > reach_m:
        return None
    return ClosedCurve.from_polygon(inner, -curve.direction, spacing_m=curve.spacing_m)


def _arc_steps(radius_m: float, sweep_rad: float, max_chord_m: float) -> int:
    return max(8, math.ceil(radius_m * abs(sweep_rad) / max_chord_m))


def circle(center_m: Sequence[float], radius_m: float, max_chord_m: float = DEFAULT_SPACING_M) -> list[tuple[float, float]]:
    """A counter-clockwise circle polyline (vertices on the circle, no closing duplicate)."""
    if radius_m <= 0.0:
        raise ValueError(f"radius_m must be positive, got {radius_m}")
    cx, cy = float(center_m[0]), float(center_m[1])
    n = _arc_steps(radius_m, 2.0 * math.pi, max_chord_m)
    return [(cx + radius_m * math.cos(2.0 * math.pi * k / n), cy + radius_m * math.sin(2.0 * math.pi * k / n)) for k in range(n)]


def racetrack(
    center_m: Sequence[float],
    length_m: float,
    radius_m: float,
    heading_rad: float,
    max_chord_m: float = DEFAULT_SPACING_M,
) -> list[tuple[float, float]]:
    """A counter-clockwise racetrack (stadium) polyline.

    ``length_m`` is the length of each straight, i.e. the distance between the centres of the
    two half circles; the long axis points along ``heading_rad``. The overall extent along
    the axis is ``length_m + 2 * radius_m``.
    """
    if radius_m <= 0.0:
        raise ValueError(f"radius_m must be positive, got {radius_m}")
    if length_m < 0.0:
        raise ValueError(f"length_m must not be negative, got {length_m}")
    cx, cy = float(center_m[0]), float(center_m[1])
    ux, uy = math.cos(heading_rad), math.sin(heading_rad)
    half = 0.5 * length_m
    n = _arc_steps(radius_m, math.pi, max_chord_m)
    local: list[tuple[float, float]] = []
    # Right half circle from -90 to +90 degrees around (+half, 0), then the left one.
    for k in range(n + 1):
        a = -0.5 * math.pi + math.pi * k / n
        local.append((half + radius_m * math.cos(a), radius_m * math.sin(a)))
    for k in range(n + 1):
        a = 0.5 * math.pi + math.pi * k / n
        local.append((-half + radius_m * math.cos(a), radius_m * math.sin(a)))
    if length_m == 0.0:  # a circle: the straights vanish and their end points coincide
        local = local[:n] + local[n + 1 : 2 * n + 1]
    return [(cx + x * ux - y * uy, cy + x * uy + y * ux) for x, y in local]
