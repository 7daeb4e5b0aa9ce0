"""Dubins shortest paths between two configurations (Shkel & Lumelsky 2001).

A configuration ``q = (x, y, heading)`` is a :class:`Pose`; ``rho`` is the minimum turning
radius. Each of the six candidate words (LSL, RSR, LSR, RSL, RLR, LRL) has a small closed-form
solver working in the normalised frame of Shkel & Lumelsky: the start is moved to the origin,
the line to the goal is rotated onto +x and lengths are divided by ``rho``. A solver returns
the three normalised segment lengths ``(t, p, q)`` (angles for turns, distance / rho for the
straight) or ``None`` when the word cannot join the two configurations.

The paper's Step 2 uses these paths to pick the way point closest to an aircraft and its
Lemma 1 bounds their length, which sizes the transit window.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ata_companion.core.types import Pose

TWO_PI = 2.0 * math.pi

WORDS: tuple[str, ...] = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")

Segments = tuple[float, float, float]


def mod2pi(angle_rad: float) -> float:
    """Wrap an angle into [0, 2*pi); exact multiples of 2*pi map to 0, not 2*pi."""
    wrapped = math.fmod(angle_rad, TWO_PI)
    if wrapped < 0.0:
        wrapped += TWO_PI
    if wrapped >= TWO_PI:  # -tiny + 2*pi rounds up to 2*pi
        wrapped = 0.0
    return wrapped


def _lsl(alpha: float, beta: float, d: float) -> Segments | None:
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    p_sq = 2.0 + d * d - 2.0 * math.cos(alpha - beta) + 2.0 * d * (sa - sb)
    if p_sq < 0.0:
        return None
    tmp = math.atan2(cb - ca, d + sa - sb)
    return mod2pi(-alpha + tmp), math.sqrt(p_sq), mod2pi(beta - tmp)


def _rsr(alpha: float, beta: float, d: float) -> Segments | None:
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    p_sq = 2.0 + d * d - 2.0 * math.cos(alpha - beta) + 2.0 * d * (sb - sa)
    if p_sq < 0.0:
        return None
    tmp = math.atan2(ca - cb, d - sa + sb)
    return mod2pi(alpha - tmp), math.sqrt(p_sq), mod2pi(-beta + tmp)


def _lsr(alpha: float, beta: float, d: float) -> Segments | None:
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    p_sq = -2.0 + d * d + 2.0 * math.cos(alpha - beta) + 2.0 * d * (sa + sb)
    if p_sq < 0.0:
        return None
    p = math.sqrt(p_sq)
    tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
    return mod2pi(-alpha + tmp), p, mod2pi(-beta + tmp)


def _rsl(alpha: float, beta: float, d: float) -> Segments | None:
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    p_sq = d * d - 2.0 + 2.0 * math.cos(alpha - beta) - 2.0 * d * (sa + sb)
    if p_sq < 0.0:
        return None
    p = math.sqrt(p_sq)
    tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
    return mod2pi(alpha - tmp), p, mod2pi(beta - tmp)


def _rlr(alpha: float, beta: float, d: float) -> Segments | None:
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    tmp = (6.0 - d * d + 2.0 * math.cos(alpha - beta) + 2.0 * d * (sa - sb)) / 8.0
    if abs(tmp) > 1.0:
        return None
    p = mod2pi(TWO_PI - math.acos(tmp))
    t = mod2pi(alpha - math.atan2(ca - cb, d - sa + sb) + p / 2.0)
    return t, p, mod2pi(alpha - beta - t + p)


def _lrl(alpha: float, beta: float, d: float) -> Segments | None:
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    tmp = (6.0 - d * d + 2.0 * math.cos(alpha - beta) + 2.0 * d * (sb - sa)) / 8.0
    if abs(tmp) > 1.0:
        return None
    p = mod2pi(TWO_PI - math.acos(tmp))
    t = mod2pi(-alpha - math.atan2(ca - cb, d + sa - sb) + p / 2.0)
    return t, p, mod2pi(beta - alpha - t + p)


SOLVERS: dict[str, Callable[[float, float, float], Segments | None]] = {
    "LSL": _lsl,
    "RSR": _rsr,
    "LSR": _lsr,
    "RSL": _rsl,
    "RLR": _rlr,
    "LRL": _lrl,
}


def _advance(x: float, y: float, th: float, kind: str, length_m: float, rho_m: float) -> tuple[float, float, float]:
    """Move a configuration along one segment of the given kind (L, S or R)."""
    if kind == "S":
        return x + length_m * math.cos(th), y + length_m * math.sin(th), th
    sign = 1.0 if kind == "L" else -1.0
    dth = sign * length_m / rho_m
    # Chord form: exact for any arc length, no centre to carry around.
    nx = x + sign * rho_m * (math.sin(th + dth) - math.sin(th))
    ny = y - sign * rho_m * (math.cos(th + dth) - math.cos(th))
    return nx, ny, th + dth


@dataclass(frozen=True, slots=True)
class DubinsPath:
    """One Dubins path: a start configuration, a word and three segment lengths in metres.

    Headings along the path are not wrapped (they grow continuously through turns), so
    ``pose_at`` and ``sample`` can be differenced without unwrapping.
    """

    start: Pose
    word: str
    segments_m: tuple[float, float, float]
    rho_m: float

    @property
    def length_m(self) -> float:
        return self.segments_m[0] + self.segments_m[1] + self.segments_m[2]

    def duration_s(self, speed_m_s: float) -> float:
        """Time to fly the path at a constant forward speed."""
        return self.length_m / speed_m_s

    @property
    def end(self) -> Pose:
        return self.pose_at(self.length_m)

    def _segment_at(self, s_m: float) -> tuple[int, float, tuple[float, float, float]]:
        """Index of the segment holding ``s_m``, the offset into it, and its start configuration.

        At a junction the segment that starts there wins, and zero-length segments are never
        chosen (an LSL that is really a straight line has no curvature), except that the end
        of the path belongs to its last non-empty segment.
        """
        x, y, th = self.start.x_m, self.start.y_m, self.start.heading_rad
        remaining = s_m
        last: tuple[int, float, tuple[float, float, float]] | None = None
        for i, (kind, seg) in enumerate(zip(self.word, self.segments_m)):
            if seg > 0.0:
                if remaining < seg:
                    return i, remaining, (x, y, th)
                last = (i, remaining, (x, y, th))
            x, y, th = _advance(x, y, th, kind, seg, self.rho_m)
            remaining -= seg
        if last is None:  # a zero-length path
            return 0, 0.0, (self.start.x_m, self.start.y_m, self.start.heading_rad)
        return last

    def pose_at(self, s_m: float) -> Pose:
        """The configuration after flying ``s_m`` metres, clamped to [0, length]."""
        s = min(max(s_m, 0.0), self.length_m)
        i, offset, (x, y, th) = self._segment_at(s)
        x, y, th = _advance(x, y, th, self.word[i], offset, self.rho_m)
        return Pose(x, y, th)

    def curvature_at(self, s_m: float) -> float:
        """Signed curvature at ``s_m``: +1/rho turning left, -1/rho turning right, 0 straight."""
        s = min(max(s_m, 0.0), self.length_m)
        kind = self.word[self._segment_at(s)[0]]
        if kind == "S":
            return 0.0
        return (1.0 if kind == "L" else -1.0) / self.rho_m

    def sample(self, step_m: float) -> np.ndarray:
        """Rows of (x, y, heading) every ``step_m`` along the path, ending exactly at the end pose."""
        if step_m <= 0.0:
            raise ValueError(f"step_m must be positive, got {step_m}")
        rows: list[tuple[float, float, float]] = [(self.start.x_m, self.start.y_m, self.start.heading_rad)]
        x, y, th = rows[0]
        for kind, seg in zip(self.word, self.segments_m):
            if seg <= 0.0:
                continue
            count = max(1, math.ceil(seg / step_m - 1e-9))
            for j in range(1, count + 1):
                rows.append(_advance(x, y, th, kind, seg * j / count, self.rho_m))
            x, y, th = rows[-1]
        return np.asarray(rows, dtype=float)


def _normalise(q0: Pose, q1: Pose, rho_m: float) -> tuple[float, float, float]:
    if rho_m <= 0.0:
        raise ValueError(f"rho_m must be positive, got {rho_m}")
    dx, dy = q1.x_m - q0.x_m, q1.y_m - q0.y_m
    d = math.hypot(dx, dy) / rho_m
    theta = mod2pi(math.atan2(dy, dx)) if d > 0.0 else 0.0
    return mod2pi(q0.heading_rad - theta), mod2pi(q1.heading_rad - theta), d


def all_paths(q0: Pose, q1: Pose, rho_m: float) -> list[DubinsPath]:
    """Every feasible word's path from ``q0`` to ``q1``, in the fixed order of ``WORDS``."""
    alpha, beta, d = _normalise(q0, q1, rho_m)
    paths = []
    for word in WORDS:
        seg = SOLVERS[word](alpha, beta, d)
        if seg is None:
            continue
        paths.append(DubinsPath(q0, word, (seg[0] * rho_m, seg[1] * rho_m, seg[2] * rho_m), rho_m))
    return paths


def shortest_path(q0: Pose, q1: Pose, rho_m: float) -> DubinsPath:
    """The shortest Dubins path; ties go to the earlier word in ``WORDS`` (deterministic)."""
    paths = all_paths(q0, q1, rho_m)
    if not paths:  # cannot happen: LSL/RSR always exist, kept as a guard against NaN inputs
        raise ValueError(f"no Dubins path from {q0} to {q1} with rho {rho_m}")
    best = paths[0]
    for path in paths[1:]:
        if path.length_m < best.length_m:
            best = path
    return best


def shortest_length_m(q0: Pose, q1: Pose, rho_m: float) -> float:
    """Length of the shortest Dubins path, without building the path objects."""
    alpha, beta, d = _normalise(q0, q1, rho_m)
    best = math.inf
    for word in WORDS:
        seg = SOLVERS[word](alpha, beta, d)
        if seg is not None:
            best = min(best, seg[0] + seg[1] + seg[2])
    return best * rho_m
