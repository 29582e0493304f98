"""Bimanual ALOHA experts (insertion, transfer-cube): key poses + min-jerk screw paths + mink IK.

Each arm runs a script of phases (:mod:`experts.script`: approach, grasp, lift, meet/align,
insert or hand over). A phase moves the tool centre point from where the previous phase left it
to a key pose that is recomputed on every tick from ``task_state()`` (object poses, and the
object's measured pose in the gripper once it is held), so a slipped or nudged object is
followed. One IK solve per tick turns both TCP targets into 12 joint targets; the expert acts
only through the env's action (joint targets + gripper opening).
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Callable
from typing import Any, TypeVar, cast

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from mink.lie import SE3, SO3

from envs.aloha import ARM_JOINTS, PEG_HALF_M, SCENE_XML, SIDES, START_ARM_POSE, build_spec
from envs.aloha_socket import SOCKET_MOUTH_X_M
from envs.aloha_state import AlohaInsertionState, AlohaState, AlohaTransferState
from envs.base import qpos_indices
from envs.errors import TaskConfigError
from envs.state import ArmState, Pose
from experts.arm import ArmExpert
from experts.ik import FrameSpec, IKSolver
from experts.paths import pose_of
from experts.script import Phase, Script

# Tool axis 75 deg below the horizontal when picking: steeper than ACT's 60 deg so the wrist angle
# stays clear of the wrist singularity (forearm roll parallel to wrist rotate) at the grasp.
PICK_PITCH_RAD = np.deg2rad(75.0)
PAD_CLEARANCE_M = 0.004  # lowest pad corner this far above the table while grasping
PAD_CORNERS_TCP = np.array(  # pad box corners relative to the TCP in the gripper frame (vx300s.xml)
    [[dx, dy, dz] for dx in (-0.05, 0.01) for dy in (-0.005, 0.005) for dz in (-0.012, 0.012)]
)
PRE_GRASP_HEIGHT_M = 0.08  # approach from this far above the grasp pose
GRIPPER_MOVE_S = 0.35  # open/close within this time at the start of a phase
JOINT_SPEED_RAD_S = np.pi  # velocity limit of every arm joint (mink ALOHA example)
IK_ITERATIONS = 1  # targets move <= ~7 mm per tick: one Gauss-Newton step tracks them to ~0.4 mm (mean)
RETRY_GRACE_S = 0.3  # an object lost for this long into a carrying phase triggers a re-grasp

# Transfer cube: ACT's meet point; the left hand takes the cube from the -x side, fingers vertical.
TRANSFER_MEET = np.array([0.0, 0.5, 0.25])
HANDOVER_STANDOFF_M = 0.10
HANDOVER_TCP_BACK_M = 0.008  # left TCP this far on the -x side of the cube centre (pad tips just past it)
RELEASE_BACK_M = 0.05  # the open right hand backs off along its tool axis (the way it came in) ...
APART_M = 0.04  # ... and both hands move this far apart in x (ACT's scripted hand-over ends so)
# Insertion: socket held at SOCKET_HOLD, axis along +x; the peg enters its +x mouth moving -x.
SOCKET_HOLD = np.array([-0.08, 0.5, 0.2])
PEG_GRASP_OFFSET_M = 0.03  # right hand holds the peg this far behind its centre (tip stays free)
SOCKET_GRASP_OFFSET_M = -0.03  # left hand holds the socket on its -x half
PRE_INSERT_GAP_M = 0.03  # peg tip this far outside the mouth before inserting
PEG_STANDBY_GAP_M = 0.06  # where the peg waits (tip this far from the planned mouth) until the socket is held
INSERT_TIP_X_M = 0.034  # insert until the tip would be here in the socket frame (pin end at 0.04)
MAX_SOCKET_SIGMA_M = 0.005
SOCKET_ESTIMATE_TAG = 0x50C7  # separates the socket estimate's draws from every other stream of the seed
# An estimate off by more than this many sigmas is clipped: the peg would pass beside the socket
# instead of meeting its rim, which a camera estimate that far off would not be trusted to do.
ESTIMATE_CLIP_SIGMAS = 2.5
# The second look is taken with the peg at the mouth (both in the wrist camera's view at ~10 cm,
# not the top camera's ~1 m): its error is this many times smaller.
CLOSER_LOOK_GAIN = 4.0
ENTERED_M = 0.005  # a wall touched with the tip less deep than this is the rim: the aim was off


def rotation_from_axes(approach: np.ndarray, fingers: np.ndarray) -> SO3:
    """Gripper rotation with its x axis along ``approach`` and its finger axis (y) along ``fingers``."""
    x = approach / np.linalg.norm(approach)
    y = fingers - x * np.dot(fingers, x)
    y /= np.linalg.norm(y)
    return SO3.from_matrix(np.column_stack([x, y, np.cross(x, y)]))


def face_heading(side: str, object_quat: np.ndarray, symmetric_faces: int = 2) -> np.ndarray:
    """Horizontal object face axis (x, or x/y for a cube) closest to the arm's forward direction."""
    forward = np.array([1.0, 0.0, 0.0]) if side == "left" else np.array([-1.0, 0.0, 0.0])
    axes = SO3(np.asarray(object_quat)).normalize().as_matrix()
    candidates = [axes[:, 0], -axes[:, 0]] + ([axes[:, 1], -axes[:, 1]] if symmetric_faces == 4 else [])
    heading = max((np.array([c[0], c[1], 0.0]) for c in candidates), key=lambda c: np.dot(c, forward))
    return heading / np.linalg.norm(heading)


def pick_rotation(heading: np.ndarray) -> SO3:
    """Tool pitched ``PICK_PITCH_RAD`` below the horizontal ``heading``, fingers horizontal across it."""
    up = np.array([0.0, 0.0, 1.0])
    approach = np.cos(PICK_PITCH_RAD) * heading - np.sin(PICK_PITCH_RAD) * up
    return rotation_from_axes(approach, np.cross(up, heading))


def grasp_height(rotation: SO3, centre_z: float) -> float:
    """TCP height that grips an object at ``centre_z`` with every pad corner above the table."""
    lowest = (rotation.as_matrix() @ PAD_CORNERS_TCP.T)[2].min()
    return max(centre_z, PAD_CLEARANCE_M - lowest)


def shifted(target: SE3, offset: np.ndarray) -> SE3:
    """``target`` translated by a world-frame offset."""
    return SE3.from_rotation_and_translation(target.rotation(), target.translation() + offset)


@functools.lru_cache(maxsize=1)
def ik_model() -> mujoco.MjModel:
    """Arms + table (no props) with every collision geom in one collision class, for mink's limits."""
    spec = build_spec(SCENE_XML)
    for geom in spec.geoms:
        if geom.contype or geom.conaffinity:
            geom.contype, geom.conaffinity = 1, 1
    return spec.compile()


def make_bimanual_ik(control_dt: float) -> IKSolver:
    """IK over both arms for one ``control_dt`` tick: TCP frame tasks, posture, joint/velocity/collision limits."""
    model = ik_model()
    arm_geoms = {s: [f"{s}/palm", f"{s}/wrist", f"{s}/lower_forearm", f"{s}/upper_forearm"] for s in SIDES}
    hands = {s: [f"{s}/palm", f"{s}/wrist", f"{s}/lower_forearm"] for s in SIDES}
    posture_cost = np.full(model.nv, 1e-3)
    solver = IKSolver(
        model,
        [FrameSpec(f"{s}/tcp", position_cost=1.0, orientation_cost=0.5) for s in SIDES],
        posture_cost=posture_cost,
        velocity_limits={f"{s}/{j}": JOINT_SPEED_RAD_S for s in SIDES for j in ARM_JOINTS},
        collision_pairs=[(arm_geoms["left"], arm_geoms["right"]), (hands["left"] + hands["right"], ["table"])],
        collision_min_distance=0.01,
        collision_detection_distance=0.05,
        dt=control_dt / IK_ITERATIONS,
        iterations=IK_ITERATIONS,
    )
    q = solver.q
    for s in SIDES:
        q[qpos_indices(model, [f"{s}/{j}" for j in ARM_JOINTS])] = START_ARM_POSE
    solver.sync(q)
    solver.set_posture(q)
    return solver


def phase(
    name: str, duration: float, target: Callable[[Any], SE3] | None, gripper: float,
    until: Callable[[Any], bool] | None = None, live: bool = True,
) -> Phase:
    """An ALOHA phase: the gripper moves within ``GRIPPER_MOVE_S`` (or the phase, if shorter).

    ``until`` gates the hand-off: the phase lasts at least ``duration`` and ends once it holds
    (e.g. the other hand is ready). ``target=None`` keeps the outgoing target; ``live=False``
    reads the target once, on entry.
    """
    return Phase(name, duration, target, gripper, until=until, live=live, gripper_s=min(GRIPPER_MOVE_S, duration))


def arm_script(phases: list[Phase], start: SE3) -> Script:
    """One arm's script: each phase starts from the last commanded pose, at nominal times (1 ns slack)."""
    return Script(phases, start, handoff="command", time_tolerance=1e-9)


AlohaStateT = TypeVar("AlohaStateT", bound=AlohaState)


class AlohaExpert(ArmExpert[AlohaStateT]):
    """Shared bimanual machinery: IK, timing, action assembly. Subclasses write the arm scripts."""

    frames = {s: f"{s}/tcp" for s in SIDES}
    arm_joints = {s: tuple(f"{s}/{j}" for j in ARM_JOINTS) for s in SIDES}

    def __init__(self) -> None:
        super().__init__()
        self._grasp_rotation: dict[str, SO3] = {}

    def _make_ik(self, control_dt: float) -> IKSolver:
        return make_bimanual_ik(control_dt)

    def _arms(self, state: AlohaStateT) -> dict[str, ArmState]:
        return state.arms

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        """Bind to ``env``; the expert is deterministic, so ``seed`` is unused."""
        state = self._bind(env)
        self._sync_ik(state)
        self._grasp_rotation = {}
        start = {s: pose_of(state.arms[s].tcp) for s in SIDES}
        self.scripts = self._make_scripts(start)

    @abc.abstractmethod
    def _make_scripts(self, start: dict[str, SE3]) -> dict[str, Script]:
        """One script per arm (left first), starting at the measured TCP poses ``start``."""

    def act(self, obs: Any) -> np.ndarray:
        """Joint targets and gripper openings (``Box(14)``) for the current state."""
        state = self._task_state()
        q, grippers = self._tick(state.time, state)
        action = np.concatenate([np.r_[self._arm_q_of(q, s), grippers[s]] for s in SIDES])
        space = cast(spaces.Box, self._bound_env.action_space)  # ALOHA's Box(14)
        return np.clip(action, space.low, space.high).astype(np.float32)

    # ------------------------------------------------------------ key-pose helpers
    @staticmethod
    def _pick_pose(
        state: AlohaState, side: str, obj: Pose, offset: np.ndarray, faces: int, along_reach: bool = False
    ) -> SE3:
        """Grasp pose on an object: TCP at ``pos + R offset``, pads above the table, tool across a face pair.

        ``along_reach`` heads the tool along the base-to-object line instead (no yaw relative to the
        arm's plane): used for the long approach, which crosses the wrist singularity (forearm roll
        parallel to wrist rotate), where any relative yaw makes the two rolls spin against each other.
        """
        pos, quat = obj.pos, obj.quat
        point = pos + SO3(np.asarray(quat)).normalize().as_matrix() @ offset
        if along_reach:
            reach = point - state.arms[side].base_pos
            heading = np.array([reach[0], reach[1], 0.0]) / np.linalg.norm(reach[:2])
        else:
            heading = face_heading(side, quat, faces)
        rotation = pick_rotation(heading)
        point[2] = grasp_height(rotation, point[2])
        return SE3.from_rotation_and_translation(rotation, point)

    @staticmethod
    def _held_tcp(state: AlohaState, side: str, obj: Pose, object_goal: SE3) -> SE3:
        """TCP pose that puts a held object at ``object_goal``, using its measured pose in the hand."""
        tcp = pose_of(state.arms[side].tcp)
        held = pose_of(obj)
        return object_goal @ (held.inverse() @ tcp)


class AlohaTransferCubeExpert(AlohaExpert[AlohaTransferState]):
    """Right hand picks the cube and lifts it to the meet point; the left hand takes it from -x; the
    right hand opens and backs off, and both hands move apart with the cube in the left alone."""

    def _make_scripts(self, start: dict[str, SE3]) -> dict[str, Script]:
        def grasp(state: AlohaTransferState) -> SE3:
            return self._pick_pose(state, "right", state.box, np.zeros(3), faces=4)

        def above(state: AlohaTransferState) -> SE3:
            pose_ = self._pick_pose(state, "right", state.box, np.zeros(3), faces=4, along_reach=True)
            return shifted(pose_, np.array([0, 0, PRE_GRASP_HEIGHT_M]))

        def lift(state: AlohaTransferState) -> SE3:
            # Cube to the meet point, hand in the orientation it grasped with (cube may sit lower if it slipped).
            offset = state.arms["right"].tcp.pos - state.box.pos
            return SE3.from_rotation_and_translation(self._grasp_rotation["right"], TRANSFER_MEET + offset)

        handover_rotation = rotation_from_axes(np.array([1.0, 0, 0]), np.array([0, 0, 1.0]))

        def standoff(state: AlohaTransferState) -> SE3:
            point = TRANSFER_MEET + np.array([-HANDOVER_TCP_BACK_M - HANDOVER_STANDOFF_M, 0.0, 0.0])
            return SE3.from_rotation_and_translation(handover_rotation, point)

        def handover(state: AlohaTransferState) -> SE3:
            point = state.box.pos + np.array([-HANDOVER_TCP_BACK_M, 0.0, 0.0])
            return SE3.from_rotation_and_translation(handover_rotation, point)

        def back_off(state: AlohaTransferState) -> SE3:
            # Out along the tool axis (the pads slide off the cube, not across it), then away in +x.
            held = self.scripts["right"].target
            axis = held.rotation().as_matrix()[:, 0]
            return shifted(held, -RELEASE_BACK_M * axis + np.array([APART_M, 0.0, 0.0]))

        def apart(state: AlohaTransferState) -> SE3:
            return shifted(self.scripts["left"].target, np.array([-APART_M, 0.0, 0.0]))

        def cube_presented(state: AlohaTransferState) -> bool:
            c = state.contacts
            return self.scripts["right"].phase == "hold" and c.right_touch_box and not c.box_touch_table

        def left_has_cube(state: AlohaTransferState) -> bool:
            return self.scripts["left"].phase == "hold" and state.contacts.left_grasp_box

        def right_backing_off(state: AlohaTransferState) -> bool:
            return self.scripts["right"].phase in ("back_off", "rest")

        right = [
            phase("approach", 1.4, above, 1.0),
            phase("descend", 0.8, grasp, 1.0),
            phase("close", 0.5, grasp, 0.0),
            phase("lift", 1.4, lift, 0.0),
            # Held still where the lift ended (a live target would push back on the left hand taking it),
            # then opened in place.
            phase("hold", 0.1, None, 0.0, until=left_has_cube, live=False),
            phase("release", 0.4, None, 1.0, live=False),
            phase("back_off", 0.8, back_off, 1.0, live=False),
            phase("rest", 10.0, None, 1.0, live=False),
        ]
        left = [
            phase("wait", 1.0, lambda s: start["left"], 0.0),
            phase("prepare", 3.1, standoff, 1.0, until=cube_presented),
            phase("approach", 0.9, handover, 1.0),
            phase("close", 0.6, handover, 0.0),
            # Frozen from here: a target read from the held cube would chase its own sag.
            phase("hold", 0.1, None, 0.0, until=right_backing_off, live=False),
            phase("apart", 0.8, apart, 0.0, live=False),
            phase("rest", 10.0, None, 0.0, live=False),
        ]
        return {"left": arm_script(left, start["left"]), "right": arm_script(right, start["right"])}

    def _supervise(self, t: float, state: AlohaTransferState) -> None:
        """Re-grasp a cube that fell back to the table; back the left hand off after a missed take."""
        right, left, c = self.scripts["right"], self.scripts["left"], state.contacts
        if right.phase == "close":
            self._grasp_rotation["right"] = right.pose.rotation()
        # Lost = back on the table with no hand on it (a contact flicker in the air is not a loss).
        lost = c.box_touch_table and not c.right_touch_box and not c.left_touch_box
        carrying = right.phase not in ("approach", "descend", "close")
        if carrying and right.elapsed(t) > RETRY_GRACE_S and lost:
            right.goto("approach", t, state)
            if left.phase not in ("wait", "prepare"):
                left.goto("prepare", t, state)
        elif right.phase == left.phase == "hold" and left.elapsed(t) > RETRY_GRACE_S and not c.left_grasp_box:
            left.goto("prepare", t, state)  # a missed take: the right hand still holds the cube


class AlohaInsertionExpert(AlohaExpert[AlohaInsertionState]):
    """Right hand picks the peg, left the socket; meet, align the peg with the socket axis, insert.

    ``socket_sigma_m`` (option, default 0: the exact socket axis): the peg is aimed at an estimate of
    the socket's axis off by a normal error of this sigma per axis across it (what a camera's pose
    estimate gives); when the peg meets the rim or a wall before its tip is in (what contact
    sensing gives), the hand backs out to the mouth and aims at a new estimate, CLOSER_LOOK_GAIN
    times more precise (a closer look).
    """

    def __init__(self, socket_sigma_m: float = 0.0) -> None:
        super().__init__()
        if not 0.0 <= socket_sigma_m <= MAX_SOCKET_SIGMA_M:
            raise TaskConfigError(f"socket_sigma_m must be in [0, {MAX_SOCKET_SIGMA_M}] m, got {socket_sigma_m}")
        self.socket_sigma_m = float(socket_sigma_m)
        self.rim_hits = 0  # insertions that met the rim or a wall and backed out
        self._rng = np.random.default_rng()
        self._sigma = 0.0
        self._aim_error = np.zeros(2)

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        """Bind to ``env``; the seed draws the socket estimates (``socket_sigma_m``)."""
        self._rng = np.random.default_rng([0 if seed is None else int(seed), SOCKET_ESTIMATE_TAG])
        self._sigma, self.rim_hits = self.socket_sigma_m, 0
        self._estimate_socket()
        super().reset(env, seed)

    def _estimate_socket(self) -> None:
        """A new estimate of the socket axis: its (y, z) error in the socket frame."""
        limit = ESTIMATE_CLIP_SIGMAS * self._sigma
        self._aim_error = np.clip(self._rng.normal(0.0, self._sigma, 2), -limit, limit) if limit else np.zeros(2)

    def _make_scripts(self, start: dict[str, SE3]) -> dict[str, Script]:
        peg_offset = np.array([PEG_GRASP_OFFSET_M, 0, 0])
        socket_offset = np.array([SOCKET_GRASP_OFFSET_M, 0, 0])
        up = np.array([0, 0, PRE_GRASP_HEIGHT_M])

        def peg_grasp(state: AlohaInsertionState) -> SE3:
            return self._pick_pose(state, "right", state.peg, peg_offset, 2)

        def socket_grasp(state: AlohaInsertionState) -> SE3:
            return self._pick_pose(state, "left", state.socket, socket_offset, 2)

        def above(
            side: str, obj: Callable[[AlohaInsertionState], Pose], offset: np.ndarray
        ) -> Callable[[AlohaInsertionState], SE3]:
            return lambda state: shifted(self._pick_pose(state, side, obj(state), offset, 2, along_reach=True), up)

        def socket_hold(state: AlohaInsertionState) -> SE3:
            goal = SE3.from_rotation_and_translation(SO3.identity(), SOCKET_HOLD)
            return self._held_tcp(state, "left", state.socket, goal)

        def peg_standby(state: AlohaInsertionState) -> SE3:
            # Peg level, on the socket's planned axis, clear of the mouth: safe while the socket is not ready.
            centre = SOCKET_HOLD + np.array([SOCKET_MOUTH_X_M + PEG_STANDBY_GAP_M + PEG_HALF_M[0], 0.0, 0.0])
            return self._held_tcp(state, "right", state.peg, SE3.from_rotation_and_translation(SO3.identity(), centre))

        def peg_at(tip_x: float) -> Callable[[AlohaInsertionState], SE3]:
            def target(state: AlohaInsertionState) -> SE3:
                aim = np.array([tip_x + PEG_HALF_M[0], *self._aim_error])  # the estimated axis
                goal = pose_of(state.socket) @ SE3.from_translation(aim)
                return self._held_tcp(state, "right", state.peg, goal)

            return target

        def socket_ready(state: AlohaInsertionState) -> bool:
            held = state.contacts.left_touch_socket and not state.contacts.socket_touch_table
            return self.scripts["left"].phase == "hold" and held

        right = [
            phase("approach", 1.4, above("right", lambda s: s.peg, peg_offset), 1.0),
            phase("descend", 0.8, peg_grasp, 1.0),
            phase("close", 0.5, peg_grasp, 0.0),
            phase("lift", 1.3, peg_standby, 0.0, until=socket_ready),
            phase("align", 0.6, peg_at(SOCKET_MOUTH_X_M + PRE_INSERT_GAP_M), 0.0),
            phase("insert", 1.2, peg_at(INSERT_TIP_X_M), 0.0),
            phase("hold", 10.0, peg_at(INSERT_TIP_X_M), 0.0),
        ]
        left = [
            phase("approach", 1.4, above("left", lambda s: s.socket, socket_offset), 1.0),
            phase("descend", 0.8, socket_grasp, 1.0),
            phase("close", 0.5, socket_grasp, 0.0),
            phase("lift", 1.3, socket_hold, 0.0),
            phase("hold", 10.0, socket_hold, 0.0),
        ]
        return {"left": arm_script(left, start["left"]), "right": arm_script(right, start["right"])}

    def _supervise(self, t: float, state: AlohaInsertionState) -> None:
        """Re-grasp a peg / socket that is back on the table; park the peg while the socket is re-grasped;
        back out of a rim hit (``socket_sigma_m``)."""
        right, left, c = self.scripts["right"], self.scripts["left"], state.contacts
        peg_lost = c.peg_touch_table and not c.right_touch_peg
        socket_lost = c.socket_touch_table and not c.left_touch_socket
        if right.phase not in ("approach", "descend", "close") and right.elapsed(t) > RETRY_GRACE_S and peg_lost:
            right.goto("approach", t, state)
        if right.phase == "insert" and self.socket_sigma_m > 0 and c.peg_touch_socket and state.tip_depth < ENTERED_M:
            self.rim_hits += 1  # the peg met the rim: back out to the mouth, look again, aim again
            self._sigma /= CLOSER_LOOK_GAIN
            self._estimate_socket()
            right.goto("align", t, state)
        if left.phase in ("lift", "hold") and left.elapsed(t) > RETRY_GRACE_S and socket_lost:
            left.goto("approach", t, state)
            if right.phase in ("align", "insert", "hold"):
                right.goto("lift", t, state)
