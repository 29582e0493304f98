"""Lite6 side peg insertion expert: mink IK on min-jerk screw paths, closed loop on the peg and hole frames.

Phases (one :class:`~experts.script.Script`, ``handoff="segment"``, on the expert's own clock):

``approach``  8 cm above the peg's grasp point (``GRASP_FROM_HEAD_M`` behind the head), tool x along
              the peg towards its head, open;
``descend``   down to the grasp point (TCP 2 mm above the peg axis), until the TCP has settled;
``close``     hold and close until both pads touch the peg;
``lift``      straight up to the carry height (peg clear of the box top);
``carry``     at the carry height to above the pre-insertion pose;
``lower``     down to the pre-insertion pose (head ``PRE_INSERT_M`` in front of the entrance, peg axis on
              the hole axis), until the head is on the axis;
``insert``    along the hole axis to ``INSERT_TARGET_M`` past the entrance (success is at 30 mm).

The carry, lower and insert targets come from the peg's pose *measured in the gripper* on every tick:
``T_tcp* = T_peg* inv(T_tcp_peg)``, where ``T_peg*`` puts the peg on the hole axis and
``T_tcp_peg = inv(T_tcp) T_peg`` is read from the simulator, so a peg that slipped or pivoted in the
pads is still inserted straight. If the peg leaves the hand the expert opens, rises and grasps again;
an insertion that stalls backs out to the pre-insertion pose and tries again.

``hole_sigma_m`` (option, default 0: the exact hole frame): the expert aims at a noisy estimate of the
hole's centre instead, off by N(0, sigma) along each of the hole face's axes (drawn from the episode
seed), as a camera's pose estimate would be. When the peg touches the box before its head is past the
entrance (a wrist force sensor's contact), the insertion has hit the face: it backs out to the
pre-insertion pose and looks again, a new estimate with half the previous sigma.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from mink.lie import SE3, SO3

from envs.base import task_env
from envs.errors import TaskConfigError
from envs.lite6_peg_side import Lite6PegInsertionSideEnv, PegSideState
from experts.lite6 import CLOSE_CMD, OPEN_CMD, Lite6ArmExpert, top_down_pose
from experts.paths import pose_of
from experts.script import Phase

PREGRASP_M = 0.08  # TCP above the grasp point before the descent
GRASP_DZ_M = 0.002  # TCP this far above the peg axis: pads 8-11 mm above the table
CARRY_CLEARANCE_M = 0.03  # peg bottom this far above the box top while carried
PRE_INSERT_M = 0.025  # head this far in front of the entrance before the push
INSERT_TARGET_M = 0.042  # head this far past the entrance at the end of the push
APPROACH_SPEED_MPS, CARRY_SPEED_MPS = 0.35, 0.3  # mean Cartesian speeds (min-jerk peak is 1.9x)
TURN_SPEED_RADPS = 1.5  # mean tool rotation speed of the carry
MIN_MOVE_S = 0.8
DESCEND_S, LIFT_S, LOWER_S = 0.6, 0.6, 0.6
INSERT_SPEED_MPS = 0.05
SETTLE_TOL_M = 0.003  # measured TCP within this of the grasp pose before closing
SETTLE_TIMEOUT_S = 0.5
ALIGN_TOL_M = 0.0015  # head within this of the hole axis before the push
ALIGN_TIMEOUT_S = 1.0
CLOSE_MIN_S, CLOSE_TIMEOUT_S = 0.2, 0.6
INSERT_TIMEOUT_S = 2.5  # then back out and re-align
LOST_M = 0.03  # grasp point this far from the TCP while carrying = dropped
RETREAT_S, RETREAT_DZ_M = 0.6, 0.1
ENTERED_M = 0.002  # head this far past the entrance: a box contact is the walls guiding it, not the face
ESTIMATE_SEED_TAG = 0x5EED  # separates the hole estimate's draws from every other stream of the seed
#: The peg's square section looks the same after quarter turns about its axis.
QUARTER_TURNS = [SO3.from_x_radians(k * np.pi / 2) for k in range(4)]


def with_height(pose: SE3, z: float) -> SE3:
    """``pose`` moved vertically to height ``z``."""
    position = pose.translation().copy()
    position[2] = z
    return SE3.from_rotation_and_translation(pose.rotation(), position)


def peg_in_tcp(state: PegSideState) -> SE3:
    """The peg centre's pose in the TCP frame, as measured now."""
    return pose_of(state.arm.tcp).inverse() @ pose_of(state.peg)


def tcp_for_head_at(state: PegSideState, depth: float, hole_error: np.ndarray | None = None) -> SE3:
    """TCP pose that puts the peg head ``depth`` past the entrance on the hole axis, for the measured grasp.

    ``hole_error``: the estimate's offset of the hole centre along the hole frame's y and z (m).
    Of the peg orientations its square section allows, the one that keeps the tool most nearly pointing down.
    """
    hole = pose_of(state.hole)
    grip = peg_in_tcp(state).inverse()  # TCP in the peg frame
    axes = hole.rotation().as_matrix()
    error = np.zeros(2) if hole_error is None else hole_error
    centre = hole.translation() + axes[:, 0] * (depth - state.peg_half_length) + axes[:, 1:] @ error
    best, best_down = None, -np.inf
    for turn in QUARTER_TURNS:
        peg = SE3.from_rotation_and_translation(hole.rotation() @ turn, centre)
        tcp = peg @ grip
        down = -tcp.rotation().as_matrix()[2, 2]
        if down > best_down:
            best, best_down = tcp, down
    assert best is not None  # four turns were tried
    return best


class Lite6PegSideExpert(Lite6ArmExpert[PegSideState]):
    """Grasp the peg behind its head, carry it onto the hole axis and push it in; joint targets from mink IK."""

    def __init__(self, hole_sigma_m: float = 0.0) -> None:
        super().__init__()
        if not 0.0 <= hole_sigma_m <= 0.01:
            raise TaskConfigError(f"hole_sigma_m must be in [0, 0.01] m, got {hole_sigma_m}")
        self.hole_sigma_m = float(hole_sigma_m)
        self._seed = 0

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        """Bind to ``env``; the seed draws the hole estimates (``hole_sigma_m``)."""
        self._seed = 0 if seed is None else int(seed)
        super().reset(env, seed)

    def _reset_episode(self) -> None:
        self.regrasps = 0
        self.reinsertions = 0
        self.face_hits = 0  # insertions that hit the box face and backed out
        self._rng = np.random.default_rng([self._seed, ESTIMATE_SEED_TAG])
        self._sigma = self.hole_sigma_m
        self._hole_error = self._rng.normal(0.0, self._sigma, 2) if self._sigma > 0 else np.zeros(2)

    def _look_again(self) -> None:
        """A closer look after a face hit: a new estimate with half the previous sigma."""
        self._sigma /= 2.0
        self._hole_error = self._rng.normal(0.0, self._sigma, 2) if self._sigma > 0 else np.zeros(2)

    # ------------------------------------------------------------- phases
    def _phases(self) -> list[Phase[PegSideState]]:
        """approach -> descend -> close -> lift -> carry -> lower -> insert -> hold; retreat on a drop."""
        return [
            Phase("approach", self._move_s(APPROACH_SPEED_MPS), lambda s: self._grasp_pose(s, PREGRASP_M), OPEN_CMD),
            Phase("descend", DESCEND_S, lambda s: self._grasp_pose(s, 0.0), OPEN_CMD,
                  until=self._settled, timeout=DESCEND_S + SETTLE_TIMEOUT_S),
            Phase("close", 0.0, None, CLOSE_CMD, until=self._gripped, timeout=CLOSE_TIMEOUT_S, live=False,
                  gripper_s=self._dt / 2),
            Phase("lift", LIFT_S, self._lift_pose, CLOSE_CMD, live=False),
            Phase("carry", self._move_s(CARRY_SPEED_MPS), self._carry_pose, CLOSE_CMD),
            Phase("lower", LOWER_S, lambda s: tcp_for_head_at(s, -PRE_INSERT_M, self._hole_error), CLOSE_CMD,
                  until=self._aligned, timeout=LOWER_S + ALIGN_TIMEOUT_S),
            Phase("insert", (PRE_INSERT_M + INSERT_TARGET_M) / INSERT_SPEED_MPS,
                  lambda s: tcp_for_head_at(s, INSERT_TARGET_M, self._hole_error), CLOSE_CMD, next="hold"),
            Phase("retreat", RETREAT_S, self._retreat_pose, OPEN_CMD, live=False, next="approach"),
            Phase("hold", 0.0, None, CLOSE_CMD),
        ]

    def _supervise(self, t: float, state: PegSideState) -> None:
        """Re-grasp a peg that left the hand; back out of an insertion that stalls."""
        script = self.scripts["arm"]
        held = script.phase in ("lift", "carry", "lower", "insert", "hold")
        grasp_point = self._grasp_point(state)
        if held and np.linalg.norm(grasp_point - state.arm.tcp.pos) > LOST_M and not state.inserted:
            self.regrasps += 1
            script.goto("retreat", t, state)
        elif script.phase == "insert" and self._hit_the_face(state):
            self.face_hits += 1  # the wrist feels the face: back out and look again
            self._look_again()
            script.goto("lower", t, state)
        elif script.phase == "insert" and script.elapsed(t) > INSERT_TIMEOUT_S and not state.inserted:
            self.reinsertions += 1
            script.goto("lower", t, state)

    # ------------------------------------------------------------ targets
    def _grasp_pose(self, state: PegSideState, dz: float) -> SE3:
        """Top-down over the grasp point, tool x towards the head, ``dz`` above the grasp height."""
        point = self._grasp_point(state)
        axis = state.peg_head.pos - state.peg.pos
        return top_down_pose([point[0], point[1], point[2] + GRASP_DZ_M + dz], float(np.arctan2(axis[1], axis[0])))

    def _grasp_point(self, state: PegSideState) -> np.ndarray:
        return task_env(self._bound_env, Lite6PegInsertionSideEnv).grasp_point(state)

    def _carry_height(self, state: PegSideState) -> float:
        """TCP height that keeps the held peg ``CARRY_CLEARANCE_M`` above the box top."""
        return 2.0 * state.box_half + CARRY_CLEARANCE_M + state.peg_half_width

    def _lift_pose(self, state: PegSideState) -> SE3:
        grasp = self.scripts["arm"].target  # the outgoing (close) target, on entry
        return with_height(grasp, self._carry_height(state))

    def _carry_pose(self, state: PegSideState) -> SE3:
        return with_height(tcp_for_head_at(state, -PRE_INSERT_M), self._carry_height(state))

    def _retreat_pose(self, state: PegSideState) -> SE3:
        tcp = pose_of(state.arm.tcp)
        return with_height(tcp, tcp.translation()[2] + RETREAT_DZ_M)

    def _move_s(self, speed: float):
        """Duration rule of a move: distance at ``speed``, rotation at ``TURN_SPEED_RADPS``, at least ``MIN_MOVE_S``."""
        def duration(state: PegSideState, target: SE3) -> float:
            distance = float(np.linalg.norm(target.translation() - state.arm.tcp.pos))
            turn = float(np.linalg.norm((pose_of(state.arm.tcp).rotation().inverse() @ target.rotation()).log()))
            return max(MIN_MOVE_S, distance / speed, turn / TURN_SPEED_RADPS)
        return duration

    # -------------------------------------------------------------- gates
    def _settled(self, state: PegSideState) -> bool:
        return bool(np.linalg.norm(state.arm.tcp.pos - self.scripts["arm"].target.translation()) < SETTLE_TOL_M)

    def _gripped(self, state: PegSideState) -> bool:
        return state.grasped and self.scripts["arm"].elapsed(self._t) >= CLOSE_MIN_S

    def _hit_the_face(self, state: PegSideState) -> bool:
        """Aiming at an estimate, the peg touches the box before its head is in: it hit the face."""
        return self.hole_sigma_m > 0 and state.peg_touches_box and state.head_in_hole[0] < ENTERED_M

    def _aligned(self, state: PegSideState) -> bool:
        return bool(np.max(np.abs(state.head_in_hole[1:] - self._hole_error)) < ALIGN_TOL_M)
