"""ALOHA's typed task states: what ``task_state()`` of the envs in envs/aloha.py returns.

A module of their own only to keep envs/aloha.py within the module size limit; experts import
them from either module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.aloha_socket import SOCKET_MOUTH_X_M
from envs.state import ArmState, Pose, TaskState


@dataclass(frozen=True, eq=False)
class AlohaState(TaskState):
    """Both arms (keys ``"left"``, ``"right"``) at simulation time ``time`` (s)."""

    time: float
    arms: dict[str, ArmState]


@dataclass(frozen=True)
class InsertionContacts:
    """Contacts of the insertion task (pads and props in either geom order)."""

    left_touch_socket: bool
    right_touch_peg: bool
    peg_touch_table: bool
    socket_touch_table: bool
    peg_touch_socket: bool
    peg_touch_pin: bool


@dataclass(frozen=True, eq=False)
class AlohaInsertionState(AlohaState):
    """Arms, peg and socket poses, the peg tip in the socket frame (m), contacts, stage 0..4."""

    peg: Pose
    socket: Pose
    peg_tip_in_socket: np.ndarray
    contacts: InsertionContacts
    stage: int

    @property
    def tip_depth(self) -> float:
        """How far (m) the peg's tip is past the socket's mouth (negative: still outside)."""
        return float(SOCKET_MOUTH_X_M - self.peg_tip_in_socket[0])


@dataclass(frozen=True)
class TransferContacts:
    """Contacts of the transfer task; ``left_grasp_box``: both left pads on the cube;
    ``right_released``: the right gripper open, off the cube and clear of it (``envs.aloha``)."""

    right_touch_box: bool
    left_touch_box: bool
    left_grasp_box: bool
    box_touch_table: bool
    right_released: bool


@dataclass(frozen=True, eq=False)
class AlohaTransferState(AlohaState):
    """Arms, cube pose, contacts, stage 0..4."""

    box: Pose
    contacts: TransferContacts
    stage: int
