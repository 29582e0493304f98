"""Geometry of the PushT T block, shared by the env (coverage, keypoints) and the expert (planning).

Units are gym-pusht pixels (x right, y down the image, angles positive from +x towards +y). The T
is two axis-aligned rectangles in its body frame, whose origin is the middle of the crossbar's
top edge; a pose is ``(x, y, angle)`` of that origin. Everything here is pure numpy / shapely.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

__all__ = [
    "BAR_PX", "STEM_PX", "RECTS", "T_AREA_PX2", "T_COG_PX", "T_MASS", "T_MOMENT_PX2", "T_KEYPOINTS_PX",
    "T_OUTLINE_PX", "EDGES", "rotation", "body_to_world", "world_to_body", "t_polygon", "keypoints",
    "coverage", "point_t_distance", "segment_t_distance",
]

#: Rectangles of the T in its body frame, (x_min, y_min, x_max, y_max) px.
BAR_PX = (-60.0, 0.0, 60.0, 30.0)
STEM_PX = (-15.0, 30.0, 15.0, 120.0)
RECTS = np.array([BAR_PX, STEM_PX])
T_AREA_PX2 = 120.0 * 30.0 + 30.0 * 90.0  # 6300
#: pymunk centre of gravity: mean of the two rectangle centroids (not area weighted).
T_COG_PX = np.array([0.0, 45.0])
T_MASS = 1.0
T_MOMENT_PX2 = 3000.0  # gym-pusht's moment about the CoG (mass * px^2)
#: The 8 keypoints of the env's ``environment_state``, body frame, gym-pusht's vertex order.
T_KEYPOINTS_PX = np.array(
    [[-60, 30], [60, 30], [60, 0], [-60, 0], [-15, 30], [-15, 120], [15, 120], [15, 30]], dtype=np.float64
)
#: The T's outline, body frame, one loop (clockwise on screen: the outward normal is to the left).
T_OUTLINE_PX = np.array(
    [[-60, 0], [60, 0], [60, 30], [15, 30], [15, 120], [-15, 120], [-15, 30], [-60, 30]], dtype=np.float64
)


def _outline_edges(outline: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]:
    """(start, end, outward unit normal) of every outline edge, body frame px."""
    edges = []
    for i, start in enumerate(outline):
        end = outline[(i + 1) % len(outline)]
        d = end - start
        normal = np.array([d[1], -d[0]]) / np.linalg.norm(d) + 0.0  # + 0.0: no negative zeros
        edges.append((start.copy(), end.copy(), normal))
    return tuple(edges)


#: Edges of :data:`T_OUTLINE_PX`: (start, end, outward normal), body frame px.
EDGES = _outline_edges(T_OUTLINE_PX)


def rotation(angle: float) -> np.ndarray:
    """2x2 rotation matrix (positive angle turns +x towards +y, gym-pusht's sense)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def body_to_world(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Body-frame points (N, 2) or one point (2,) px of a T at ``pose`` (x, y, angle) -> world px."""
    return np.asarray(points) @ rotation(pose[2]).T + np.asarray(pose[:2])


def world_to_body(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """World points (N, 2) or one point (2,) px -> the body frame of a T at ``pose``."""
    return (np.asarray(points) - pose[:2]) @ rotation(pose[2])


def t_polygon(pose: np.ndarray) -> Polygon:
    """The T at ``pose`` (body origin x, y px, angle rad) as one shapely polygon."""
    return Polygon(body_to_world(pose, T_OUTLINE_PX))


def keypoints(pose: np.ndarray) -> np.ndarray:
    """The (8, 2) gym-pusht keypoints of a T at ``pose``."""
    return body_to_world(pose, T_KEYPOINTS_PX)


def coverage(pose: np.ndarray, goal: Polygon) -> float:
    """Fraction of the ``goal`` polygon covered by the T at ``pose``."""
    return float(shapely.intersection(t_polygon(pose), goal).area / goal.area)


# ----------------------------------------------------------------- distances (body frame)
def point_t_distance(points: np.ndarray) -> np.ndarray:
    """Distance (px) from body-frame points (N, 2) to the T (0 inside)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 1, 2)
    lo, hi = RECTS[None, :, :2], RECTS[None, :, 2:]
    gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    return np.linalg.norm(gap, axis=2).min(axis=1)


def _segments_cross_rects(a: np.ndarray, b: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Whether each segment a_i-b_i meets each axis-aligned rectangle (Liang-Barsky): (rects, N)."""
    d = b - a
    t0, t1 = np.zeros((len(rects), len(a))), np.ones((len(rects), len(a)))
    for axis in (0, 1):
        lo, hi = rects[:, axis, None], rects[:, axis + 2, None]
        p, s = d[None, :, axis], a[None, :, axis]
        parallel = np.abs(p) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (lo - s) / p, (hi - s) / p
        inside = (s >= lo) & (s <= hi)
        tmin = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb))
        tmax = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb))
        t0, t1 = np.maximum(t0, tmin), np.minimum(t1, tmax)
    return t0 <= t1


#: Corners of both rectangles of the T (8, 2), body frame px.
_CORNERS_PX = np.array([[r[0], r[1]] for r in RECTS] + [[r[2], r[1]] for r in RECTS]
                       + [[r[2], r[3]] for r in RECTS] + [[r[0], r[3]] for r in RECTS])


def _corner_segment_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from every corner of the T to each segment a_i-b_i: (8, N)."""
    d = b - a
    length2 = np.maximum((d * d).sum(axis=1), 1e-12)
    offset = _CORNERS_PX[:, None] - a[None]  # (8, N, 2)
    t = np.clip((offset * d[None]).sum(axis=2) / length2, 0.0, 1.0)
    return np.linalg.norm(a[None] + t[:, :, None] * d[None] - _CORNERS_PX[:, None], axis=2)


def segment_t_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Clearance (px) between body-frame segments a_i-b_i (N, 2) and the T."""
    a, b = np.atleast_2d(a).astype(np.float64), np.atleast_2d(b).astype(np.float64)
    a, b = np.broadcast_arrays(a, b)
    # One broadcast over all corners and both rectangles (not a loop over them): the expert calls this hundreds of
    # times per step. Element by element it is the same arithmetic, so the same bits.
    best = np.minimum(np.minimum(point_t_distance(a), point_t_distance(b)), _corner_segment_distance(a, b).min(axis=0))
    crosses = _segments_cross_rects(a, b, RECTS).any(axis=0)
    return np.where(crosses, 0.0, best)
