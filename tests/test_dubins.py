import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ata_companion.core.dubins import WORDS, all_paths, shortest_length_m, shortest_path
from ata_companion.core.types import Pose


def _angle_diff(a: float, b: float) -> float:
    return math.atan2(math.sin(a - b), math.cos(a - b))


def _close_pose(p: Pose, q: Pose, tol: float = 1e-6) -> bool:
    return (
        abs(p.x_m - q.x_m) < tol
        and abs(p.y_m - q.y_m) < tol
        and abs(_angle_diff(p.heading_rad, q.heading_rad)) < tol
    )


@pytest.mark.parametrize(
    ("q0", "q1", "rho", "length", "word"),
    [
        ((0, 0, 0), (10, 0, 0), 1.0, 10.0, None),
        ((0, 0, 0), (0, 0, math.pi), 1.0, 7 * math.pi / 3, None),
        ((0, 0, 0), (3, 4, math.pi / 2), 2.0, 5.377661, "LSL"),
        ((0, 0, 0), (4, 0, math.pi), 1.0, 7.652892, "LSR"),
        ((0, 0, math.pi / 4), (10, 10, -math.pi / 2), 3.0, 20.210515, None),
    ],
)
def test_known_lengths(q0, q1, rho, length, word):
    path = shortest_path(Pose(*q0), Pose(*q1), rho)
    assert path.length_m == pytest.approx(length, abs=1e-6)
    if word is not None:
        assert path.word == word
    assert _close_pose(path.end, Pose(*q1))


def test_every_word_reaches_the_goal():
    q0, q1 = Pose(1.0, -2.0, 0.3), Pose(2.5, 1.0, 2.9)
    paths = all_paths(q0, q1, 1.3)
    assert {p.word for p in paths} <= set(WORDS)
    assert len(paths) >= 2
    for path in paths:
        assert _close_pose(path.end, q1), path.word


def test_radius_scaling():
    q0, q1 = Pose(0.0, 0.0, 0.7), Pose(30.0, -12.0, -2.0)
    for rho in (0.5, 3.0, 17.0):
        scaled = shortest_path(Pose(0, 0, 0.7), Pose(30 / rho, -12 / rho, -2.0), 1.0)
        assert shortest_path(q0, q1, rho).length_m == pytest.approx(rho * scaled.length_m, rel=1e-9)


def test_sample_ends_at_end_pose_and_steps_are_bounded():
    q0, q1 = Pose(0.0, 0.0, 0.0), Pose(40.0, 25.0, 2.5)
    path = shortest_path(q0, q1, 7.0)
    pts = path.sample(1.5)
    assert pts.shape[1] == 3
    assert np.allclose(pts[0], [0.0, 0.0, 0.0])
    assert _close_pose(Pose(*pts[-1]), q1)
    steps = np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1]))
    assert steps.max() <= 1.5 + 1e-9
    # Polyline length approaches the path length from below (chords of arcs).
    assert steps.sum() == pytest.approx(path.length_m, rel=1e-3)


def test_pose_at_and_curvature():
    path = shortest_path(Pose(0, 0, 0), Pose(4, 0, math.pi), 1.0)  # LSR
    t, p, q = path.segments_m
    assert path.curvature_at(t / 2) == pytest.approx(1.0)
    assert path.curvature_at(t + p / 2) == 0.0
    assert path.curvature_at(t + p + q / 2) == pytest.approx(-1.0)
    assert _close_pose(path.pose_at(0.0), path.start)
    assert _close_pose(path.pose_at(1e9), path.end)
    mid = path.pose_at(t)
    assert mid.heading_rad == pytest.approx(t)  # a left arc of radius 1 turns by its length


def test_curvature_skips_empty_segments():
    path = shortest_path(Pose(0, 0, 0), Pose(10, 0, 0), 1.0)  # LSL with empty turns
    assert path.segments_m[0] == 0.0
    assert path.curvature_at(0.0) == 0.0
    assert path.curvature_at(10.0) == 0.0
    assert path.pose_at(10.0) == Pose(10.0, 0.0, 0.0)


def test_duration():
    path = shortest_path(Pose(0, 0, 0), Pose(10, 0, 0), 1.0)
    assert path.duration_s(2.0) == pytest.approx(5.0)


coord = st.floats(-500.0, 500.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
radius = st.floats(0.5, 150.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(coord, coord, angle, coord, coord, angle, radius)
def test_lemma1_bound_and_minimality(x0, y0, h0, x1, y1, h1, rho):
    """Lemma 1 with the distance between the positions (tighter than the bounding box).

    The known sharp bound is |p1 - p0| + kappa*pi*rho with kappa < 2.658, so 4*pi*rho holds
    with room to spare.
    """
    q0, q1 = Pose(x0, y0, h0), Pose(x1, y1, h1)
    path = shortest_path(q0, q1, rho)
    assert path.length_m <= 4 * math.pi * rho + math.hypot(x1 - x0, y1 - y0) + 1e-6
    candidates = all_paths(q0, q1, rho)
    assert path.length_m == min(p.length_m for p in candidates)
    assert shortest_length_m(q0, q1, rho) == pytest.approx(path.length_m, rel=1e-12, abs=1e-9)
    assert _close_pose(path.end, q1, tol=1e-6 * max(1.0, rho))


def test_rejects_bad_radius():
    with pytest.raises(ValueError):
        shortest_path(Pose(0, 0, 0), Pose(1, 0, 0), 0.0)
