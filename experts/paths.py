"""Time-parameterised trajectory helpers: min-jerk timing, screw-motion (SE3 geodesic) poses.

A move goes from a start pose to an end pose over a fixed duration with a min-jerk time scaling,
along the SE3 geodesic (``mink.lie.SE3.interpolate`` = constant screw). The end pose may be
replaced on every tick (closed loop: the key pose follows the object); the path stays continuous
because the progress ``s(t)`` is a function of time alone. :mod:`experts.script` runs such moves
as phases.
"""

from __future__ import annotations

import numpy as np
from mink.lie import SE3, SO3

from envs.state import Pose

__all__ = [
    "min_jerk",
    "progress",
    "lerp",
    "interpolate_pose",
    "pose",
    "pose_of",
]


def min_jerk(s: float | np.ndarray) -> float | np.ndarray:
    """Min-jerk scaling ``10 s^3 - 15 s^4 + 6 s^5`` of a progress ``s`` clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


def progress(t: float, t0: float, duration: float) -> float:
    """Min-jerk progress in [0, 1] at time ``t`` of a move that starts at ``t0`` and lasts ``duration`` s."""
    if duration <= 0.0:
        return 1.0
    return float(min_jerk((t - t0) / duration))


def lerp(a: np.ndarray | float, b: np.ndarray | float, s: float) -> np.ndarray | float:
    """Linear blend ``a + s (b - a)``."""
    return a + s * (np.asarray(b) - np.asarray(a))


def interpolate_pose(start: SE3, end: SE3, s: float) -> SE3:
    """Pose a fraction ``s`` along the screw motion (SE3 geodesic) from ``start`` to ``end``."""
    return start.interpolate(end, float(np.clip(s, 0.0, 1.0)))


def pose(position: np.ndarray, quat_wxyz: np.ndarray | None = None) -> SE3:
    """SE3 from a position (m) and a MuJoCo quaternion (w x y z; identity if omitted)."""
    rotation = SO3.identity() if quat_wxyz is None else SO3(np.asarray(quat_wxyz, dtype=np.float64)).normalize()
    return SE3.from_rotation_and_translation(rotation, np.asarray(position, dtype=np.float64))


def pose_of(frame: Pose) -> SE3:
    """SE3 of a task-state :class:`~envs.state.Pose`."""
    return pose(frame.pos, frame.quat)
