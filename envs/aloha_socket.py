"""The insertion socket's geometry for a chosen peg-to-wall clearance, and the peg tip in its frame.

ACT's socket (assets/aloha/insertion.xml) leaves 8 mm between the 20 mm peg and each wall of its
36 mm opening: a peg aimed anywhere near the axis slides in without touching. ``clearance_m`` of
the insertion env narrows the opening (walls 4 mm thick, as in the file) so that a peg aimed from
an estimate of the socket's pose, not the exact one, meets the rim or a wall.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

PEG_HALF_M = np.array([0.06, 0.01, 0.01])  # assets/aloha/insertion.xml
SOCKET_MOUTH_X_M = PEG_HALF_M[0]  # the socket is as long as the peg: its mouths at x = +-60 mm
WALL_HALF_THICKNESS_M = 0.002
#: ACT's clearance (the file's geometry): cavity half-width 18 mm minus the peg's 10 mm.
ACT_CLEARANCE_M = 0.008
MIN_CLEARANCE_M = 0.0005
WALLS = ("bottom", "top", "left", "right")


@dataclass(frozen=True)
class SocketGeometry:
    """Cavity and outer half-extents (m, socket frame: x along the axis) for one clearance."""

    clearance_m: float

    @property
    def cavity_half(self) -> np.ndarray:
        """Half-extents of the opening: the peg's plus the clearance on each side."""
        # Rounded to the nanometre, so that ACT's clearance gives the file's numbers exactly (0.01 + 0.008
        # is 0.018000000000000002 in floats: a socket placed 1 ulp higher would change every state).
        return np.round(PEG_HALF_M + np.array([0.0, self.clearance_m, self.clearance_m]), 9)

    @property
    def outer_half(self) -> np.ndarray:
        """Half-extents of the whole socket (the walls around the cavity)."""
        return np.round(self.cavity_half + np.array([0.0, 2 * WALL_HALF_THICKNESS_M, 2 * WALL_HALF_THICKNESS_M]), 9)

    def wall_boxes(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """(centre, half-size) of each wall geom, as insertion.xml lays them out."""
        length, inner = PEG_HALF_M[0], self.cavity_half[1]
        t, mid = WALL_HALF_THICKNESS_M, self.cavity_half[1] + WALL_HALF_THICKNESS_M
        plate = np.array([length, inner, t])  # bottom / top span the cavity's width
        side = np.array([length, t, inner + 2 * t])  # left / right span the full height
        return {"bottom": (np.array([0, 0, -mid]), plate), "top": (np.array([0, 0, mid]), plate),
                "left": (np.array([0, mid, 0]), side), "right": (np.array([0, -mid, 0]), side)}

    def apply(self, spec: mujoco.MjSpec) -> None:
        """Resize the socket walls of ``spec`` to this clearance (the file's are ACT's 8 mm)."""
        for wall, (pos, half) in self.wall_boxes().items():
            geom = spec.geom(f"socket_{wall}")
            geom.pos, geom.size = pos, half


def tip_in_socket(peg_pos: np.ndarray, peg_quat: np.ndarray, socket_pos: np.ndarray,
                  socket_quat: np.ndarray) -> np.ndarray:
    """Position (m) of the peg end nearer the socket centre, in the socket's frame."""
    peg_axis = np.empty(3)
    mujoco.mju_rotVecQuat(peg_axis, np.array([PEG_HALF_M[0], 0.0, 0.0]), peg_quat)
    inverse = np.empty(4)
    mujoco.mju_negQuat(inverse, socket_quat)
    ends = []
    for sign in (1.0, -1.0):
        local = np.empty(3)
        mujoco.mju_rotVecQuat(local, peg_pos + sign * peg_axis - socket_pos, inverse)
        ends.append(local)
    return min(ends, key=lambda p: abs(p[0]))
