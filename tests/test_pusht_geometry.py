"""The T's geometry shared by the PushT env and expert (envs/pusht_geometry.py)."""

from __future__ import annotations

import numpy as np
import pytest

from envs.pusht_geometry import (
    EDGES,
    T_AREA_PX2,
    T_OUTLINE_PX,
    body_to_world,
    coverage,
    point_t_distance,
    segment_t_distance,
    t_polygon,
    world_to_body,
)

#: The outline's edges as the expert once wrote them out by hand: (start, end, outward normal).
HAND_WRITTEN_EDGES = (
    ((-60, 0), (60, 0), (0, -1)),
    ((60, 0), (60, 30), (1, 0)),
    ((60, 30), (15, 30), (0, 1)),
    ((15, 30), (15, 120), (1, 0)),
    ((15, 120), (-15, 120), (0, 1)),
    ((-15, 120), (-15, 30), (-1, 0)),
    ((-15, 30), (-60, 30), (0, 1)),
    ((-60, 30), (-60, 0), (-1, 0)),
)


def test_edges_follow_the_outline_with_outward_normals() -> None:
    for (start, end, normal), (s_ref, e_ref, n_ref) in zip(EDGES, HAND_WRITTEN_EDGES, strict=True):
        np.testing.assert_array_equal(start, s_ref)
        np.testing.assert_array_equal(end, e_ref)
        np.testing.assert_array_equal(normal, n_ref)
        assert not np.any(np.signbit(normal) & (normal == 0.0))  # no negative zeros
        midpoint = (start + end) / 2
        assert point_t_distance((midpoint + normal)[None])[0] == pytest.approx(1.0)  # outward: leaves the T


def test_frames_round_trip_and_the_polygon_has_the_t_area() -> None:
    pose = np.array([210.5, 290.25, 1.25])
    points = np.array([[0.0, 0.0], [12.0, -7.0], [60.0, 30.0]])
    np.testing.assert_allclose(world_to_body(pose, body_to_world(pose, points)), points, atol=1e-12)
    np.testing.assert_allclose(body_to_world(pose, points[1]), body_to_world(pose, points)[1])
    assert t_polygon(pose).area == pytest.approx(T_AREA_PX2)
    assert coverage(pose, t_polygon(pose)) == pytest.approx(1.0)


def test_distances_to_the_t() -> None:
    np.testing.assert_allclose(point_t_distance(np.array([[0.0, 15.0], [0.0, 130.0], [70.0, 0.0]])), [0.0, 10.0, 10.0])
    # a segment passing under the crossbar's end, and one crossing the stem
    np.testing.assert_allclose(segment_t_distance([[70.0, -10.0], [-20.0, 60.0]], [[70.0, 40.0], [20.0, 60.0]]),
                               [10.0, 0.0])
    assert len(T_OUTLINE_PX) == len(EDGES) == 8
