"""Lite6 grasp / lift expert: mink IK along min-jerk screw paths, closed loop on the cube pose.

Phases: ``approach`` (to 8 cm above the cube, gripper yaw aligned with a cube face — of the four
yaws the gripper x cube symmetry allows, the one closest to the current TCP yaw), ``descend``
(straight down to the grasp pose, open), ``close`` (hold, close, wait for both pads), ``lift``
(straight up to ``LIFT_TCP_Z_M``), ``hold``. If the cube is lost during the lift the expert opens,
rises and starts over from the cube's new pose. One class serves both tasks: the Grasp env
simply ends the episode earlier (stage 4).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from mink.lie import SE3, SO3

from envs.lite6 import ARM_JOINTS, CLOSE, GRIPPER_CTRL, HOME_QPOS, OPEN, robot_model
from experts.ik import FrameSpec, IKSolver
from experts.paths import PoseSegment

PREGRASP_M = 0.08  # TCP above the cube centre before the descent
GRASP_DZ_M = 0.0  # TCP at the cube centre: pads 4 mm above the table, housing 5 mm above the cube
LIFT_TCP_Z_M = 0.27  # TCP height at the end of the lift (stage 5 needs the cube centre > 0.20 m)
APPROACH_SPEED_MPS = 0.35  # mean Cartesian speed of the approach (min-jerk peak is 1.9x)
MIN_APPROACH_S = 0.8
DESCEND_S = 0.6
LIFT_S = 1.0
SETTLE_TOL_M = 0.003  # measured TCP within this of the grasp pose before closing
SETTLE_TIMEOUT_S = 0.5
CLOSE_MIN_S = 0.2  # fingers need ~0.1 s for the stroke; then both pads must touch
CLOSE_TIMEOUT_S = 0.6
LOST_M = 0.04  # cube centre this far from the TCP during the lift = dropped
#: IK joint-speed cap (rad/s): below the Lite6's 180 deg/s joint limit, so the servo lag stays small.
JOINT_SPEED_RADPS = 2.5
#: Posture cost keeps the elbow-up, wrist-down branch of the home pose; 1e-2 biased the TCP by 4 mm near the base.
POSTURE_COST = 1e-3
IK_ITERATIONS = 20
#: The IK runs on from its own last solution (smooth targets); it restarts from the measured joints
#: when they are this far from it (rad), e.g. when the expert labels another policy's rollout.
RESYNC_RAD = 0.3
TOP_DOWN = SO3.from_matrix(np.diag([1.0, -1.0, -1.0]))  # tool z down, tool x = world x (home)


def grasp_yaw(cube_yaw: float, current_yaw: float) -> float:
    """Tool yaw aligned with a cube face (every 90 deg) closest to ``current_yaw``."""
    k = np.round((current_yaw - cube_yaw) / (np.pi / 2.0))
    return float(cube_yaw + k * np.pi / 2.0)


def tool_yaw(quat_wxyz: np.ndarray) -> float:
    """Yaw of the tool x axis of a top-down-ish TCP orientation."""
    x_axis = SO3(np.asarray(quat_wxyz, dtype=np.float64)).as_matrix()[:, 0]
    return float(np.arctan2(x_axis[1], x_axis[0]))


def top_down_pose(position: np.ndarray, yaw: float) -> SE3:
    """TCP pose pointing down at ``position`` with the tool x axis at ``yaw``."""
    return SE3.from_rotation_and_translation(SO3.from_z_radians(yaw) @ TOP_DOWN, np.asarray(position, float))


class Lite6Expert:
    """Top-down grasp of the cube, then lift; joint targets from mink IK every control step."""

    def __init__(self) -> None:
        self._ik: IKSolver | None = None
        self._env: gym.Env | None = None

    @property
    def ik(self) -> IKSolver | None:
        """The IK solver (created on the first reset); its ``solve_seconds`` feeds the benchmarks."""
        return self._ik

    # ----------------------------------------------------------- protocol
    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        """Bind to ``env`` for a new episode (deterministic policy: the seed is unused)."""
        self._env = env
        base = env.unwrapped
        self._dt = base.control_dt
        if self._ik is None:
            model = robot_model()
            self._ik = IKSolver(
                model,
                [FrameSpec("tcp", position_cost=1.0, orientation_cost=0.5)],
                posture_cost=POSTURE_COST,
                velocity_limits={name: JOINT_SPEED_RADPS for name in ARM_JOINTS},
                dt=self._dt / IK_ITERATIONS,
                iterations=IK_ITERATIONS,
            )
            self._arm_qpos = np.array([model.joint(n).qposadr[0] for n in ARM_JOINTS])
        posture = self._ik.q
        posture[self._arm_qpos] = HOME_QPOS
        self._ik.set_posture(posture)
        self._t = 0.0
        self._phase = ""
        self._phase_t0 = 0.0
        self._yaw = 0.0
        self._segment: PoseSegment | None = None
        state = base.task_state()
        self._sync_ik(state["q"])
        self._start_approach(state)

    def act(self, obs: Any) -> np.ndarray:
        """Joint targets (rad) + gripper command for the current state."""
        state = self._env.unwrapped.task_state()
        if np.max(np.abs(state["q"] - self._ik.q[self._arm_qpos])) > RESYNC_RAD:
            self._sync_ik(state["q"])
        gripper = self._update_phase(state)
        target = self._segment.sample(self._t)
        q = self._ik.solve({"tcp": target})
        self._t += self._dt
        return np.append(q[self._arm_qpos], GRIPPER_CTRL[gripper]).astype(np.float32)

    # ------------------------------------------------------------- phases
    def _sync_ik(self, q_arm: np.ndarray) -> None:
        q = self._ik.q
        q[self._arm_qpos] = q_arm
        self._ik.sync(q)

    def _enter(self, phase: str, end: SE3, duration: float) -> None:
        self._phase, self._phase_t0 = phase, self._t
        start = self._segment.sample(self._t) if self._segment is not None else self._ik.frame_pose("tcp")
        self._segment = PoseSegment(start, end, self._t, duration)

    def _cube_pose(self, state: dict[str, Any], dz: float) -> SE3:
        """Top-down pose ``dz`` above the cube centre, yaw kept continuous with the chosen face."""
        self._yaw = grasp_yaw(state["cube_yaw"], self._yaw)
        return top_down_pose(state["cube_pos"] + [0.0, 0.0, dz], self._yaw)

    def _start_approach(self, state: dict[str, Any]) -> None:
        self._yaw = tool_yaw(state["tcp_quat"])
        end = self._cube_pose(state, PREGRASP_M)
        distance = float(np.linalg.norm(end.translation() - state["tcp_pos"]))
        self._enter("approach", end, max(MIN_APPROACH_S, distance / APPROACH_SPEED_MPS))

    def _elapsed(self) -> float:
        return self._t - self._phase_t0

    def _update_phase(self, state: dict[str, Any]) -> int:
        """Advance the phase machine on the measured state; return the gripper state to command."""
        phase = self._phase
        if phase == "approach":
            self._segment.end = self._cube_pose(state, PREGRASP_M)
            if self._segment.done(self._t):
                self._enter("descend", self._cube_pose(state, GRASP_DZ_M), DESCEND_S)
            return OPEN
        if phase == "descend":
            self._segment.end = self._cube_pose(state, GRASP_DZ_M)
            settled = np.linalg.norm(state["tcp_pos"] - self._segment.end.translation()) < SETTLE_TOL_M
            if self._segment.done(self._t) and (settled or self._elapsed() > DESCEND_S + SETTLE_TIMEOUT_S):
                self._enter("close", self._segment.end, 0.0)
            return OPEN
        if phase == "close":
            both = state["left_pad_contact"] and state["right_pad_contact"]
            if (both and self._elapsed() >= CLOSE_MIN_S) or self._elapsed() > CLOSE_TIMEOUT_S:
                end = self._segment.end
                lifted = top_down_pose([*end.translation()[:2], LIFT_TCP_Z_M], self._yaw)
                self._enter("lift", lifted, LIFT_S)
            return CLOSE
        if phase in ("lift", "hold"):
            if np.linalg.norm(state["cube_pos"] - state["tcp_pos"]) > LOST_M:
                self._enter("retreat", self._cube_pose(state, PREGRASP_M + 0.05), 0.6)
                return OPEN
            if phase == "lift" and self._segment.done(self._t):
                self._enter("hold", self._segment.end, 0.0)
            return CLOSE
        if phase == "retreat":
            if self._segment.done(self._t):
                self._start_approach(state)
            return OPEN
        raise AssertionError(f"unknown phase {phase!r}")

