"""Closed planar curves the fleet flies, parametrised by arc length.

A :class:`ClosedCurve` is a dense closed polyline (a vertex at least every ``spacing_m``)
oriented in the fleet's direction of travel, with ``s = 0`` at the paper's reference point:
the rightmost crossing of the +x ray from the centre of the enclosed region with the curve
(Fig. 3). Everything the allocation needs is measured along it: an aircraft's position
``s``, the gaps to its neighbours, and the arc-length intervals of the subtasks.

Every aircraft builds its curves independently from common inputs, so construction is
deterministic: no randomness, and the reference point and orientation are fixed by the
geometry alone, never by the order of the input vertices.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from shapely.geometry import LinearRing, Polygon
from shapely.geometry.polygon import orient

from ata_companion.core.types import Pose

DEFAULT_SPACING_M = 2.0
DEFAULT_CURVATURE_WINDOW_M = 12.0

_PROJECT_CHUNK = 2048
"""Points projected per numpy pass over all segments (bounds the temporaries' size)."""

_GRID_CELL_M = 5.0
_GRID_DIAGONAL_M = _GRID_CELL_M * math.sqrt(2.0)
_GRID_REACH_M = 30.0
_GRID_SURE_M = _GRID_REACH_M - _GRID_DIAGONAL_M
"""Within this distance of the curve, the closest segment is always among a cell's candidates.

That is the default grid's; a caller that must sort points by a wider band around the curve
(:meth:`ClosedCurve.within_band`) gets a grid that reaches further.
"""

_GridRow = tuple[float, float, float, float, float, float, float]
"""A merged segment as the grid holds it: (ax, ay, dx, dy, 1/|d|^2, s_start, |d|)."""


class Projection(NamedTuple):
    """The closest point of a curve to a position, and the curve's frame there.

    ``cross_track_m`` is positive to the left of the direction of travel, so a vehicle with
    a positive cross-track error must turn right to close it. A named tuple, not a frozen
    dataclass: the tracking law builds one every control period, and a tuple is built
    several times faster.
    """

    s_m: float
    cross_track_m: float
    heading_rad: float
    curvature_1_m: float
    distance_m: float


def _wrap_pi(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def _exterior_coords(shape: Polygon | Sequence[Sequence[float]]) -> np.ndarray:
    if isinstance(shape, Polygon):
        ring = orient(shape, sign=1.0).exterior
    else:
        ring = LinearRing([(float(p[0]), float(p[1])) for p in shape])
        if not ring.is_ccw:
            ring = LinearRing(list(ring.coords)[::-1])
    xy = np.asarray(ring.coords, dtype=float)[:-1]  # drop the closing duplicate
    keep = np.ones(len(xy), dtype=bool)
    keep[1:] = np.any(np.diff(xy, axis=0) != 0.0, axis=1)
    xy = xy[keep]
    if len(xy) > 1 and np.all(xy[0] == xy[-1]):
        xy = xy[:-1]
    if len(xy) < 3:
        raise ValueError("a closed curve needs at least three distinct vertices")
    return xy


def _densify(xy: np.ndarray, spacing_m: float) -> np.ndarray:
    """Subdivide every edge into equal pieces no longer than ``spacing_m``.

    The original vertices are kept, so the enclosed region is unchanged and arcs keep the
    vertices the polygon operations placed on them.
    """
    nxt = np.roll(xy, -1, axis=0)
    lengths = np.hypot(*(nxt - xy).T)
    pieces = np.maximum(1, np.ceil(lengths / spacing_m - 1e-9).astype(int))
    frac = np.concatenate([np.arange(n) / n for n in pieces])
    start = np.repeat(xy, pieces, axis=0)
    delta = np.repeat(nxt - xy, pieces, axis=0)
    return start + frac[:, None] * delta


def _reference_index(xy: np.ndarray, centre: tuple[float, float]) -> tuple[int, np.ndarray]:
    """Insert the rightmost crossing of the +x ray from ``centre`` and return its index.

    If the centre lies outside the region (a strongly concave curve) and the ray misses, the
    rightmost crossing of the whole horizontal line through the centre is used.
    """
    cx, cy = centre
    nxt = np.roll(xy, -1, axis=0)
    y0, y1 = xy[:, 1] - cy, nxt[:, 1] - cy
    # Half-open rule (one endpoint inclusive) so a vertex exactly on the line counts once.
    crosses = (y0 <= 0.0) != (y1 <= 0.0)
    idx = np.nonzero(crosses)[0]
    if len(idx) == 0:
        raise ValueError("the horizontal line through the centre misses the curve")
    t = y0[idx] / (y0[idx] - y1[idx])
    x_cross = xy[idx, 0] + t * (nxt[idx, 0] - xy[idx, 0])
    on_ray = x_cross >= cx
    pick_from = np.nonzero(on_ray)[0] if on_ray.any() else np.arange(len(idx))
    best = pick_from[np.argmax(x_cross[pick_from])]
    seg, tb = int(idx[best]), float(t[best])
    point = np.array([x_cross[best], cy])
    if tb <= 0.0 or np.allclose(point, xy[seg], rtol=0.0, atol=1e-9):
        return seg, xy
    nseg = (seg + 1) % len(xy)
    if np.allclose(point, xy[nseg], rtol=0.0, atol=1e-9):
        return nseg, xy
    return seg + 1, np.insert(xy, seg + 1, point, axis=0)


class ClosedCurve:
    """A closed curve as a dense polyline, arc-length parametrised from the reference point.

    Treat instances as immutable values: the arrays are read-only and every method is pure.
    Segment ``i`` runs from vertex ``i`` to vertex ``i + 1`` (cyclically) and starts at
    ``s = seg_start_m[i]``; vertex 0 is the reference point.
    """

    __slots__ = (
        "_direction",
        "_spacing_m",
        "_window_m",
        "_polygon",
        "_centre",
        "_xy",
        "_seg_vec",
        "_seg_len",
        "_seg_len2",
        "_seg_start",
        "_length",
        "_mid_ext",
        "_heading_ext",
        "_slope_ext",
        "_integral_ext",
        "_merged_array",
        "_mid_list",
        "_heading_list",
        "_slope_list",
        "_integral_list",
        "_seg_start_list",
        "_seg_len_list",
        "_vertex_rows",
        "_seg_rows",
        "_grid",
        "_grid_sure_m",
    )

    def __init__(
        self,
        vertices_m: np.ndarray,
        direction: int,
        polygon: Polygon,
        centre_m: tuple[float, float],
        spacing_m: float,
        curvature_window_m: float,
    ) -> None:
        """Use :meth:`from_polygon`; this takes vertices already oriented and rotated to s = 0."""
        xy = np.array(vertices_m, dtype=float)
        seg_vec = np.roll(xy, -1, axis=0) - xy
        seg_len2 = np.einsum("ij,ij->i", seg_vec, seg_vec)
        seg_len = np.sqrt(seg_len2)
        seg_start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
        length = float(seg_len.sum())

        headings = np.unwrap(np.arctan2(seg_vec[:, 1], seg_vec[:, 0]))
        total_turn = headings[-1] + _wrap_pi(headings[0] - headings[-1]) - headings[0]
        mids = seg_start + 0.5 * seg_len
        # Tangent heading as a continuous, periodic function of s (linear between segment
        # midpoints): smooth enough to difference for curvature and to feed guidance.
        self._mid_ext = np.concatenate([mids - length, mids, mids + length])
        self._heading_ext = np.concatenate([headings - total_turn, headings, headings + total_turn])
        # Integral of that heading function, exact for piecewise-linear pieces: its second
        # difference is a triangle-weighted mean of the curvature (see curvatures_at).
        gaps = np.diff(self._mid_ext)
        self._slope_ext = np.concatenate([np.diff(self._heading_ext) / gaps, [0.0]])
        pieces = gaps * (self._heading_ext[:-1] + 0.5 * np.diff(self._heading_ext))
        self._integral_ext = np.concatenate([[0.0], np.cumsum(pieces)])

        self._direction = int(direction)
        self._spacing_m = float(spacing_m)
        self._window_m = float(curvature_window_m)
        self._polygon = polygon
        self._centre = (float(centre_m[0]), float(centre_m[1]))
        self._xy = xy
        self._seg_vec = seg_vec
        self._seg_len = seg_len
        self._seg_len2 = seg_len2
        self._seg_start = seg_start
        self._length = length
        self._merged_array: np.ndarray | None = None
        # Python lists for the scalar paths (an aircraft's own fix, every control period):
        # bisect and float arithmetic on lists beat numpy's per-call and per-scalar overhead,
        # and give the same doubles.
        self._mid_list = self._mid_ext.tolist()
        self._heading_list = self._heading_ext.tolist()
        self._slope_list = self._slope_ext.tolist()
        self._integral_list = self._integral_ext.tolist()
        self._seg_start_list = seg_start.tolist()
        self._seg_len_list = seg_len.tolist()
        self._vertex_rows = np.hstack([xy, seg_vec]).tolist()  # [x, y, dx, dy] per segment
        self._seg_rows: list[_GridRow] | None = None
        self._grid: dict[tuple[int, int], tuple[_GridRow, ...]] | None = None
        self._grid_sure_m = 0.0
        for arr in (xy, seg_vec, seg_len, seg_len2, seg_start, self._mid_ext, self._heading_ext, self._slope_ext, self._integral_ext):
            arr.setflags(write=False)

    # -- construction -------------------------------------------------------------------

    @classmethod
    def from_polygon(
        cls,
        shape: Polygon | Sequence[Sequence[float]],
        direction: int,
        spacing_m: float = DEFAULT_SPACING_M,
        curvature_window_m: float = DEFAULT_CURVATURE_WINDOW_M,
    ) -> ClosedCurve:
        """Build the curve bounding ``shape`` (a Polygon's exterior, or its exterior vertices).

        ``direction`` is +1 to fly counter-clockwise, -1 clockwise. Holes are ignored: only
        the outer boundary is flown.
        """
        if direction not in (1, -1):
            raise ValueError(f"direction must be +1 (counter-clockwise) or -1 (clockwise), got {direction}")
        if spacing_m <= 0.0:
            raise ValueError(f"spacing_m must be positive, got {spacing_m}")
        coarse = _exterior_coords(shape)
        polygon = Polygon(coarse)
        if polygon.is_empty or polygon.area <= 0.0:
            raise ValueError("the curve encloses no area")
        centroid = polygon.centroid
        centre = (float(centroid.x), float(centroid.y))
        dense = _densify(coarse, spacing_m)
        if direction == -1:
            dense = dense[::-1]
        ref, dense = _reference_index(dense, centre)
        dense = np.roll(dense, -ref, axis=0)
        return cls(dense, direction, polygon, centre, spacing_m, curvature_window_m)

    # -- properties -----------------------------------------------------------------------

    @property
    def length_m(self) -> float:
        return self._length

    @property
    def direction(self) -> int:
        return self._direction

    @property
    def spacing_m(self) -> float:
        return self._spacing_m

    @property
    def centre_m(self) -> tuple[float, float]:
        """Centroid of the enclosed region: the origin of the reference ray."""
        return self._centre

    @property
    def polygon(self) -> Polygon:
        """The enclosed region (built from the undensified vertices, for fast buffering)."""
        return self._polygon

    @property
    def vertices_m(self) -> np.ndarray:
        """(N, 2) read-only vertices in the direction of travel, vertex 0 at s = 0."""
        return self._xy

    @property
    def reference_point_m(self) -> tuple[float, float]:
        return float(self._xy[0, 0]), float(self._xy[0, 1])

    def __repr__(self) -> str:
        return (
            f"ClosedCurve(length_m={self._length:.3f}, direction={self._direction:+d}, "
            f"vertices={len(self._xy)}, centre_m=({self._centre[0]:.3f}, {self._centre[1]:.3f}))"
        )

    # -- arc length -----------------------------------------------------------------------

    def wrap_s(self, s_m: float) -> float:
        """Arc length reduced into [0, L)."""
        s = math.fmod(s_m, self._length)
        if s < 0.0:
            s += self._length
        if s >= self._length:
            s = 0.0
        return s

    def forward_distance_m(self, s_from_m: float, s_to_m: float) -> float:
        """Distance along the direction of travel from ``s_from`` to ``s_to``, in [0, L)."""
        return self.wrap_s(s_to_m - s_from_m)

    def signed_distance_m(self, s_from_m: float, s_to_m: float) -> float:
        """Shortest signed distance along the curve, in [-L/2, L/2): + means ``s_to`` is ahead."""
        half = 0.5 * self._length
        return self.wrap_s(s_to_m - s_from_m + half) - half

    # -- evaluation -----------------------------------------------------------------------

    def _heading_unwrapped(self, s_m: np.ndarray | float) -> np.ndarray:
        return np.interp(s_m, self._mid_ext, self._heading_ext)

    def _heading_scalar(self, s: float) -> float:
        mids = self._mid_list
        j = bisect.bisect_right(mids, s) - 1
        j = 0 if j < 0 else (len(mids) - 2 if j > len(mids) - 2 else j)
        return self._heading_list[j] + self._slope_list[j] * (s - mids[j])

    def _heading_integral_scalar(self, s: float) -> float:
        mids = self._mid_list
        j = bisect.bisect_right(mids, s) - 1  # never past the last midpoint
        if j < 0:
            j = 0
        ds = s - mids[j]
        return self._integral_list[j] + ds * (self._heading_list[j] + 0.5 * self._slope_list[j] * ds)

    def heading_at(self, s_m: float) -> float:
        """Tangent heading in the direction of travel, wrapped into (-pi, pi]."""
        return _wrap_pi(self._heading_scalar(self.wrap_s(s_m)))

    def _heading_integral(self, s_m: np.ndarray) -> np.ndarray:
        j = np.clip(np.searchsorted(self._mid_ext, s_m, side="right") - 1, 0, len(self._mid_ext) - 1)
        ds = s_m - self._mid_ext[j]
        return self._integral_ext[j] + ds * (self._heading_ext[j] + 0.5 * self._slope_ext[j] * ds)

    def curvatures_at(self, s_m: np.ndarray) -> np.ndarray:
        """Signed curvature (+ = turning left while travelling), smoothed, for arc lengths ``s_m``.

        A polyline's curvature is a train of spikes at its vertices. The value returned is its
        mean under a triangular weight of half-width ``curvature_window_m`` (the second
        difference of the heading's integral), so the kinks of an arc's polygon spread into
        the arc's curvature instead of aliasing, and a straight-to-arc junction ramps.
        """
        s = np.mod(np.asarray(s_m, dtype=float), self._length)
        w = self._window_m
        ahead = self._heading_integral(s + w)
        here = self._heading_integral(s)
        behind = self._heading_integral(s - w)
        return (ahead - 2.0 * here + behind) / (w * w)

    def curvature_at(self, s_m: float) -> float:
        """Scalar :meth:`curvatures_at`: the feed-forward curvature at ``s_m``."""
        return self._curvature_wrapped(self.wrap_s(s_m))

    def _curvature_wrapped(self, s: float) -> float:
        w = self._window_m
        integral = self._heading_integral_scalar
        return (integral(s + w) - 2.0 * integral(s) + integral(s - w)) / (w * w)

    def _locate(self, s: float) -> tuple[int, float]:
        i = bisect.bisect_right(self._seg_start_list, s) - 1
        i = min(max(i, 0), len(self._seg_len_list) - 1)
        return i, (s - self._seg_start_list[i]) / self._seg_len_list[i]

    def point_at(self, s_m: float) -> Pose:
        """Position and tangent heading at arc length ``s_m`` (wrapped modulo the length)."""
        s = self.wrap_s(s_m)
        i, t = self._locate(s)
        x, y, dx, dy = self._vertex_rows[i]
        return Pose(x + t * dx, y + t * dy, self.heading_at(s))

    def points_at(self, s_m: np.ndarray) -> np.ndarray:
        """(k, 2) positions for an array of arc lengths (wrapped)."""
        s = np.mod(np.asarray(s_m, dtype=float), self._length)
        i = np.clip(np.searchsorted(self._seg_start, s, side="right") - 1, 0, len(self._seg_len) - 1)
        t = (s - self._seg_start[i]) / self._seg_len[i]
        return self._xy[i] + t[:, None] * self._seg_vec[i]

    def waypoints(self, spacing_m: float) -> list[Pose]:
        """Evenly spaced way points (Step 2), starting at s = 0, heading along the curve."""
        if spacing_m <= 0.0:
            raise ValueError(f"spacing_m must be positive, got {spacing_m}")
        count = max(1, round(self._length / spacing_m))
        return [self.point_at(self._length * k / count) for k in range(count)]

    # -- projection -----------------------------------------------------------------------

    def project_many(self, xs_m: np.ndarray, ys_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length and signed cross-track (+ left) of the closest curve point to each (x, y)."""
        s, cross, _ = self._project_arrays(np.asarray(xs_m, dtype=float), np.asarray(ys_m, dtype=float))
        return s, cross

    def _project_arrays(self, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact closest points by brute force over the merged segments, a chunk of points at a time.

        Merged, the curve has a few hundred segments, so this is cheap for the vectorised
        callers and for the scalar path's rare far-away points; ``argmin``'s first-wins
        tie-break keeps it deterministic.
        """
        xs = np.ravel(xs)
        ys = np.ravel(ys)
        rows = self._merged_packed()
        ax, ay, dx, dy, inv_len2, s_start, seg_len = (rows[:, j] for j in range(7))
        s_out = np.empty(len(xs))
        cross_out = np.empty(len(xs))
        dist_out = np.empty(len(xs))
        for lo in range(0, len(xs), _PROJECT_CHUNK):
            px = xs[lo : lo + _PROJECT_CHUNK, None]
            py = ys[lo : lo + _PROJECT_CHUNK, None]
            rx = px - ax
            ry = py - ay
            t = (rx * dx + ry * dy) * inv_len2
            np.clip(t, 0.0, 1.0, out=t)
            ox = rx - t * dx
            oy = ry - t * dy
            dist2 = ox * ox + oy * oy
            col = np.argmin(dist2, axis=1)
            pick = np.arange(len(col))
            s = s_start[col] + t[pick, col] * seg_len[col]
            s[s >= self._length] -= self._length
            side = dx[col] * oy[pick, col] - dy[col] * ox[pick, col]
            dist = np.sqrt(dist2[pick, col])
            s_out[lo : lo + len(col)] = s
            cross_out[lo : lo + len(col)] = np.where(side < 0.0, -dist, dist)
            dist_out[lo : lo + len(col)] = dist
        return s_out, cross_out, dist_out

    def project_frames(
        self, xs_m: np.ndarray, ys_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`project`: arrays of s, cross-track, tangent heading and curvature."""
        s, cross, _ = self._project_arrays(np.asarray(xs_m, dtype=float), np.asarray(ys_m, dtype=float))
        heading = self._heading_unwrapped(s)
        heading = np.arctan2(np.sin(heading), np.cos(heading))
        return s, cross, heading, self.curvatures_at(s)

    def prepare(self, within_m: float = _GRID_SURE_M) -> ClosedCurve:
        """Build the projection index now instead of on the first :meth:`locate`.

        A fleet reaches each curve at the same common time, so on one machine every agent
        would build its index in the same instant; building it while waiting (the trigger,
        the assignment) keeps that burst out of the control loop. ``within_m`` is the widest
        band the caller will ask :meth:`within_band` about. Returns ``self``.
        """
        self._segment_grid(within_m)
        return self

    def _segment_grid(self, sure_m: float = _GRID_SURE_M) -> dict[tuple[int, int], tuple[_GridRow, ...]]:
        """The cell index, built (once, or again wider) so that it is exact within ``sure_m``."""
        if self._grid is None or sure_m > self._grid_sure_m:
            reach_m = max(_GRID_REACH_M, sure_m + _GRID_DIAGONAL_M)
            self._grid = self._build_grid(reach_m)
            self._grid_sure_m = reach_m - _GRID_DIAGONAL_M
        return self._grid

    def _build_grid(self, reach_m: float) -> dict[tuple[int, int], tuple[_GridRow, ...]]:
        """Cells of ``_GRID_CELL_M`` mapped to every segment that can be closest within ``reach_m``.

        Built with numpy: an aircraft projects itself and its radar contacts onto the curve
        every control period, and a dictionary lookup plus a handful of segments is several
        times cheaper than any vectorised search called from Python. A segment is kept for a
        cell if it is within the reach of the cell's box and within (closest distance from
        the cell centre + the cell's diagonal) of that centre. Cells hold the segments' rows
        themselves, in segment order (locate's tie-break).
        """
        cell = _GRID_CELL_M
        merged = self._merged_rows()
        rows = self._merged_packed()
        ax, ay, dx, dy = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
        bx, by = ax + dx, ay + dy
        cx0 = np.floor((np.minimum(ax, bx) - reach_m) / cell).astype(np.int64)
        cx1 = np.floor((np.maximum(ax, bx) + reach_m) / cell).astype(np.int64)
        cy0 = np.floor((np.minimum(ay, by) - reach_m) / cell).astype(np.int64)
        cy1 = np.floor((np.maximum(ay, by) + reach_m) / cell).astype(np.int64)
        nx, ny = cx1 - cx0 + 1, cy1 - cy0 + 1
        seg = np.repeat(np.arange(len(rows)), nx * ny)
        k = np.arange(len(seg)) - np.repeat(np.cumsum(nx * ny) - nx * ny, nx * ny)
        cx = cx0[seg] + k // ny[seg]
        cy = cy0[seg] + k % ny[seg]
        rx = (cx + 0.5) * cell - ax[seg]
        ry = (cy + 0.5) * cell - ay[seg]
        t = np.clip((rx * dx[seg] + ry * dy[seg]) * rows[seg, 4], 0.0, 1.0)
        dist = np.hypot(rx - t * dx[seg], ry - t * dy[seg])
        order = np.lexsort((seg, cy, cx))  # by cell, then segment (locate's tie-break)
        cx, cy, seg, dist = cx[order], cy[order], seg[order], dist[order]
        starts = np.flatnonzero(np.r_[True, (cx[1:] != cx[:-1]) | (cy[1:] != cy[:-1])])
        nearest = np.minimum.reduceat(dist, starts)
        group = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, len(seg)]))
        keep = dist <= nearest[group] + _GRID_DIAGONAL_M
        cells = list(zip(cx[starts].tolist(), cy[starts].tolist()))
        members: list[list[_GridRow]] = [[] for _ in cells]
        for g, j in zip(group[keep].tolist(), seg[keep].tolist()):
            members[g].append(merged[j])
        return {key: tuple(m) for key, m in zip(cells, members)}

    def _merged_packed(self) -> np.ndarray:
        """:meth:`_merged_rows` as a read-only (S, 7) array."""
        if self._merged_array is None:
            self._merged_array = np.array(self._merged_rows(), dtype=float).reshape(-1, 7)
            self._merged_array.setflags(write=False)
        return self._merged_array

    def _merged_rows(self) -> list[_GridRow]:
        """The polyline with collinear runs merged: (ax, ay, dx, dy, 1/|d|^2, s_start, |d|).

        Densifying straight edges helps evaluation, not search: merged, a straight edge is
        one candidate instead of hundreds. Arc lengths are the dense polyline's own.
        """
        if self._seg_rows is None:
            rows: list[_GridRow] = []
            run_start = 0
            n = len(self._seg_len)
            unit = self._seg_vec / self._seg_len[:, None]
            for i in range(1, n + 1):
                if i < n and abs(unit[i, 0] * unit[run_start, 1] - unit[i, 1] * unit[run_start, 0]) < 1e-9 and (
                    unit[i, 0] * unit[run_start, 0] + unit[i, 1] * unit[run_start, 1] > 0.0
                ):
                    continue
                ax, ay = (float(v) for v in self._xy[run_start])
                dx = float(self._seg_vec[run_start:i, 0].sum())
                dy = float(self._seg_vec[run_start:i, 1].sum())
                rows.append((ax, ay, dx, dy, 1.0 / (dx * dx + dy * dy), self._seg_start_list[run_start], math.hypot(dx, dy)))
                run_start = i
            self._seg_rows = rows
        return self._seg_rows

    def _grid_nearest(self, x_m: float, y_m: float) -> tuple[float, float] | None:
        """(s, signed cross-track) from the point's cell, or None if farther than the grid is sure of.

        The grid must be built (:meth:`_segment_grid`). None means the point lies farther than
        ``_grid_sure_m`` from the curve; otherwise the answer is the brute force's, exactly.
        """
        grid = self._grid
        if grid is None:
            raise RuntimeError("the curve's segment grid is not built")
        rows = grid.get((math.floor(x_m / _GRID_CELL_M), math.floor(y_m / _GRID_CELL_M)))
        if rows is None:
            return None
        best_d2 = math.inf
        best = rows[0]
        best_t = best_side = 0.0
        for row in rows:
            ax, ay, dx, dy, inv_len2, _, _ = row
            rx, ry = x_m - ax, y_m - ay
            t = (rx * dx + ry * dy) * inv_len2
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            ox, oy = rx - t * dx, ry - t * dy
            d2 = ox * ox + oy * oy
            if d2 < best_d2:
                best_d2, best, best_t, best_side = d2, row, t, dx * oy - dy * ox
        sure_m = self._grid_sure_m
        if best_d2 > sure_m * sure_m:
            return None
        s = best[5] + best_t * best[6]
        if s >= self._length:
            s -= self._length
        dist = math.sqrt(best_d2)
        return s, (-dist if best_side < 0.0 else dist)

    def locate(self, x_m: float, y_m: float) -> tuple[float, float]:
        """(s, signed cross-track) of the closest curve point: :meth:`project` without the frame.

        Exact: a point whose closest segment might lie outside its cell's candidates (farther
        than the grid's guaranteed reach) falls back to the brute-force search.
        """
        self._segment_grid()
        near = self._grid_nearest(x_m, y_m)
        if near is not None:
            return near
        s_far, cross_far, _ = self._project_arrays(np.array([x_m]), np.array([y_m]))
        return float(s_far[0]), float(cross_far[0])

    def locate_many(self, xs_m: Sequence[float], ys_m: Sequence[float]) -> tuple[list[float], list[float]]:
        """:meth:`locate` for a few points (radar contacts): lists of s and cross-track."""
        s_out: list[float] = []
        cross_out: list[float] = []
        for x, y in zip(xs_m, ys_m):
            s, cross = self.locate(float(x), float(y))
            s_out.append(s)
            cross_out.append(cross)
        return s_out, cross_out

    def within_band(
        self, xs_m: Sequence[float], ys_m: Sequence[float], half_width_m: float
    ) -> list[tuple[float, float, float]]:
        """(x, y, s) of the points strictly closer than ``half_width_m`` to the curve, in order.

        What the machine asks of every radar scan: which contacts fly along this curve, and
        where. A point farther than the band is dropped on the grid's word alone, never
        searched for exactly: aircraft on the grown curve, rho away, are most of the contacts
        an aircraft counting traffic sees. The grid is widened to the band on first use.

        A plain loop, not numpy: a numpy call costs about a microsecond, and an exact
        vectorised grid search takes some thirty of them, more than this loop spends on the
        2-15 contacts of a scan (measured break-even: about 40 contacts).
        """
        self._segment_grid(half_width_m)
        inside: list[tuple[float, float, float]] = []
        for x, y in zip(xs_m, ys_m):
            near = self._grid_nearest(x, y)
            if near is not None and abs(near[1]) < half_width_m:
                inside.append((x, y, near[0]))
        return inside

    def project(self, x_m: float, y_m: float) -> Projection:
        """The closest point of the curve to (x, y), with the curve's frame there."""
        return self.frame_at(*self.locate(x_m, y_m))

    def frame_at(self, s_m: float, cross_track_m: float) -> Projection:
        """The :class:`Projection` of a point already located at (s, cross-track) by :meth:`locate`.

        A caller that located the point for another purpose gets the frame without a second search.
        """
        s = self.wrap_s(s_m)
        return Projection(s_m, cross_track_m, _wrap_pi(self._heading_scalar(s)), self._curvature_wrapped(s), abs(cross_track_m))
