"""ALOHA bimanual tasks (two ViperX-300s arms): insertion and transfer-cube, as in ACT's sim.

Action ``Box(14)``: per arm (left, then right) 6 joint position targets (rad, bounded by the
joint limits) and one normalised gripper opening (0 closed, 1 open; ACT's normalisation of the
finger position, clamped to the finger travel). ``agent_pos`` is the same layout, measured.
``environment_state`` is the props' poses (position + w x y z quaternion; insertion: peg then
socket). Rewards are ACT's contact stages 0..4, tested in both geom orders; ``info["is_success"]``
only at stage 4, which is stricter than ACT's: insertion needs the peg touching the pin *and* its
tip inside the socket's cavity; transfer needs a real hand-over: both left pads on the cube, off the
table, and the right gripper released (open, untouched, its pads and palm clear of the cube).
Spawn: ACT's ranges (``random``) or their centres (``fixed``), props resting on the table.

The scene is composed with ``mujoco.MjSpec``: the task file (table, cameras, props) gets the one
arm file attached twice, with prefixes ``left/`` and ``right/``.
"""

from __future__ import annotations

import abc
from operator import attrgetter
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

import assets
from envs.aloha_socket import ACT_CLEARANCE_M, MIN_CLEARANCE_M, PEG_HALF_M, SocketGeometry, tip_in_socket
from envs.aloha_state import AlohaInsertionState, AlohaTransferState, InsertionContacts, TransferContacts
from envs.appearance import DistractorArea
from envs.base import MujocoTaskEnv
from envs.errors import TaskConfigError
from envs.randomization import PhysicsScope
from envs.registry import TaskSpec, WristCamera, register_task
from envs.state import ArmState, Pose, pose_names

SIDES = ("left", "right")
ARM_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
ARM_XML = "aloha/vx300s.xml"
SCENE_XML = "aloha/scene.xml"  # table + cameras, no props (the experts' IK model uses it)
#: ACT START_ARM_POSE per arm (rad); the gripper starts closed.
START_ARM_POSE = np.array([0.0, -0.96, 1.16, 0.0, -0.3, 0.0])
#: ACT PUPPET_GRIPPER_POSITION_OPEN / CLOSE (m of left-finger travel) define the 0..1 scale.
GRIPPER_OPEN_M = 0.058
GRIPPER_CLOSE_M = 0.01844
FINGER_RANGE_M = (0.021, 0.057)  # the scale saturates at both ends of the finger travel (as in ACT)
#: Closed end stop of the finger joint (vx300s.xml): the pads 1 mm apart. The servo target still
#: goes down to FINGER_RANGE_M[0], so a closed gripper presses into the stop.
FINGER_STOP_M = 0.0285
# Soft joint limits give way under violent (e.g. random) commands; agent_pos bounds leave room for it.
JOINT_BOUND_SLACK_RAD = 0.2
GRIPPER_BOUND_SLACK = 1.0  # normalised units (~4 cm of finger travel: a pad jammed against the table)

# Props (m); sizes must match assets/aloha/insertion.xml and transfer_cube.xml.
BOX_HALF_M = 0.02
SOCKET_HALF_M = SocketGeometry(ACT_CLEARANCE_M).outer_half  # the file's socket (``clearance_m`` default)
SOCKET_CAVITY_HALF_M = SocketGeometry(ACT_CLEARANCE_M).cavity_half  # opening, along the socket's x axis
SOCKET_GEOMS = ("socket_bottom", "socket_top", "socket_left", "socket_right")
# ACT spawn ranges (x range, y range); fixed mode uses their centres. Props rest on the table.
BOX_SPAWN = ((0.0, 0.2), (0.4, 0.6))
PEG_SPAWN = ((0.1, 0.2), (0.4, 0.6))
SOCKET_SPAWN = ((-0.2, -0.1), (0.4, 0.6))
#: Transfer success: the right gripper at least this open and its pads / palm this far from the cube
#: (a held 4 cm cube reads ~0.73; free fingers ~0.97).
RELEASED_OPENING = 0.9
RELEASE_CLEARANCE_M = 0.015
#: ``randomize=("start",)``: each arm joint uniform in START_ARM_POSE +- this (rad). ACT starts every
#: episode at START_ARM_POSE exactly; this stays within a few degrees of it, as a human operator's
#: arms do when they put the leaders back between demonstrations.
START_JOINT_NOISE_RAD = 0.05


def gripper_normalize(finger_m: np.ndarray | float) -> np.ndarray | float:
    """Left-finger position (m) -> ACT's normalised opening (0 closed, 1 open)."""
    return (finger_m - GRIPPER_CLOSE_M) / (GRIPPER_OPEN_M - GRIPPER_CLOSE_M)


def gripper_unnormalize(opening: np.ndarray | float) -> np.ndarray | float:
    """Normalised opening -> left-finger target (m), clamped to the finger travel."""
    finger = GRIPPER_CLOSE_M + np.asarray(opening) * (GRIPPER_OPEN_M - GRIPPER_CLOSE_M)
    return np.clip(finger, *FINGER_RANGE_M)


def build_spec(task_xml: str = SCENE_XML) -> mujoco.MjSpec:
    """The task scene with the ViperX arm attached at the ``left_base`` and ``right_base`` frames."""
    scene = mujoco.MjSpec.from_file(str(assets.path(task_xml)))
    scene.copy_during_attach = True  # one arm spec, attached (copied) twice
    arm = mujoco.MjSpec.from_file(str(assets.path(ARM_XML)))
    for side in SIDES:
        scene.attach(arm, prefix=f"{side}/", frame=scene.frame(f"{side}_base"))
        scene.camera(f"{side}/wrist").name = f"{side}_wrist"  # ACT's camera names
    return scene


def build_model(task_xml: str = SCENE_XML) -> mujoco.MjModel:
    """Compiled bimanual scene (``SCENE_XML`` alone is the arms and table without props)."""
    return build_spec(task_xml).compile()


def wrist_camera(side: str, target: str, contact: str) -> WristCamera:
    """ACT's ``<side>_wrist`` camera: sees that arm's fingers and ``target``, held when ``contacts.<contact>``."""
    return WristCamera((f"{side}/left_finger_link", f"{side}/right_finger_link"), target,
                       attrgetter(f"contacts.{contact}"))


TOP_STAGE = 4  # ACT's reward scale: 0..4, success only at 4


class AlohaEnv(MujocoTaskEnv):
    """Shared bimanual ALOHA machinery: arms, grippers, action/observation layout, contacts."""

    task_xml: str = SCENE_XML
    control_dt = 0.02  # 50 Hz, 10 substeps of 2 ms
    default_cameras = ("top",)
    default_image_size = (480, 640)
    # ALOHA 2's rig has RealSense D405s on the frame as well as on the wrists (``sensor`` group).
    sensor_models = {"top": "d405", "angle": "d405"}
    # LeRobot's ALOHA names: per arm (left first) 6 joints then the gripper.
    state_names = action_names = tuple(f"{s}_{j}" for s in SIDES for j in (*ARM_JOINTS, "gripper"))
    action_space: spaces.Box  # what _make_action_space builds

    # The table's back and front strips, beyond the props' spawn area and the arms' sweep.
    distractor_area = DistractorArea(((-0.3, 0.3, 0.86, 0.97), (-0.3, 0.3, 0.23, 0.3)), z=0.0)

    def _build_spec(self) -> mujoco.MjSpec:
        return build_spec(self.task_xml)

    def _setup_task(self) -> None:
        m = self.model
        self._arm_qpos = {s: self.qpos_indices([f"{s}/{j}" for j in ARM_JOINTS]) for s in SIDES}
        self._arm_ctrl = {s: np.array([m.actuator(f"{s}/{j}").id for j in ARM_JOINTS]) for s in SIDES}
        self._finger_qpos = {s: tuple(self.qpos_indices([f"{s}/left_finger", f"{s}/right_finger"])) for s in SIDES}
        self._finger_ctrl = {
            s: (m.actuator(f"{s}/left_finger").id, m.actuator(f"{s}/right_finger").id) for s in SIDES
        }
        self._pads = {s: (m.geom(f"{s}/left_pad").id, m.geom(f"{s}/right_pad").id) for s in SIDES}
        self._table = m.geom("table").id
        self._setup_props()

    @abc.abstractmethod
    def _setup_props(self) -> None:
        """Look up the task's prop ids."""

    @abc.abstractmethod
    def _place_props(self, rng: np.random.Generator) -> None:
        """Put the props at their initial poses."""

    # ------------------------------------------------------------ action
    def _make_action_space(self) -> spaces.Box:
        low, high = [], []
        for s in SIDES:
            ranges = self.model.jnt_range[[self.model.joint(f"{s}/{j}").id for j in ARM_JOINTS]]
            low += [*ranges[:, 0], 0.0]
            high += [*ranges[:, 1], 1.0]
        return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)

    def _apply_action(self, action: Any) -> None:
        action = np.asarray(action, dtype=np.float64).reshape(14)
        action = np.clip(action, self.action_space.low, self.action_space.high)
        for i, s in enumerate(SIDES):
            part = action[7 * i : 7 * i + 7]
            self.data.ctrl[self._arm_ctrl[s]] = part[:6]
            finger = gripper_unnormalize(part[6])
            left, right = self._finger_ctrl[s]
            self.data.ctrl[left] = finger
            self.data.ctrl[right] = -finger

    # ------------------------------------------------------------ episode
    def _initialize_episode(self, rng: np.random.Generator) -> None:
        closed = gripper_unnormalize(0.0)
        for s in SIDES:
            self.data.qpos[self._arm_qpos[s]] = START_ARM_POSE
            self.data.ctrl[self._arm_ctrl[s]] = START_ARM_POSE
            left, right = self._finger_qpos[s]
            self.data.qpos[left], self.data.qpos[right] = FINGER_STOP_M, -FINGER_STOP_M
            cl, cr = self._finger_ctrl[s]
            self.data.ctrl[cl], self.data.ctrl[cr] = closed, -closed
        self._place_props(rng)

    def _randomize_start(self, rng: np.random.Generator) -> dict[str, Any]:
        """Both arms' joints (and their servo targets) uniform within START_JOINT_NOISE_RAD of the start pose."""
        out = {}
        for s in SIDES:
            q = START_ARM_POSE + rng.uniform(-START_JOINT_NOISE_RAD, START_JOINT_NOISE_RAD, len(ARM_JOINTS))
            self.data.qpos[self._arm_qpos[s]] = q
            self.data.ctrl[self._arm_ctrl[s]] = q
            out[s] = [round(float(v), 6) for v in q]
        return out

    def _spawn_xy(self, rng: np.random.Generator, ranges: tuple[tuple[float, float], ...]) -> np.ndarray:
        """A spawn point: uniform in ``ranges`` (random mode) or their centre (fixed mode)."""
        lows, highs = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
        if self.mode == "fixed":
            return (lows + highs) / 2
        return rng.uniform(lows, highs)

    def _set_free_pose(self, joint: str, pos: np.ndarray, quat: np.ndarray = np.array([1.0, 0, 0, 0])) -> None:
        adr = self.model.joint(joint).qposadr[0]
        self.data.qpos[adr : adr + 3] = pos
        self.data.qpos[adr + 3 : adr + 7] = quat

    # ------------------------------------------------------------ readings
    def joint_positions(self, side: str) -> np.ndarray:
        """Measured arm joint angles of one arm (rad)."""
        return self.data.qpos[self._arm_qpos[side]].copy()

    def gripper_opening(self, side: str) -> float:
        """Measured normalised gripper opening of one arm."""
        return float(gripper_normalize(self.data.qpos[self._finger_qpos[side][0]]))

    def agent_pos(self) -> np.ndarray:
        """Per arm: 6 joint angles (rad) + normalised gripper opening; left arm first."""
        parts = [np.append(self.joint_positions(s), self.gripper_opening(s)) for s in SIDES]
        return np.concatenate(parts).astype(np.float32)

    def _agent_pos_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        slack = np.tile(np.r_[np.full(6, JOINT_BOUND_SLACK_RAD), GRIPPER_BOUND_SLACK], 2)
        low = self.action_space.low.astype(np.float64) - slack
        high = self.action_space.high.astype(np.float64) + slack
        return low.astype(np.float32), high.astype(np.float32)

    def tcp_pose(self, side: str) -> Pose:
        """World pose of one gripper's tool centre point."""
        return self.site_pose(f"{side}/tcp")

    def arm_state(self, side: str) -> ArmState:
        """Joints, gripper opening, TCP pose and base position of one arm."""
        return ArmState(
            joints=self.joint_positions(side),
            gripper=self.gripper_opening(side),
            tcp=self.tcp_pose(side),
            base_pos=self.body_pose(f"{side}/base_link").pos,
        )

    def arm_states(self) -> dict[str, ArmState]:
        """:meth:`arm_state` of both arms, left first."""
        return {s: self.arm_state(s) for s in SIDES}

    @abc.abstractmethod
    def stage(self, contacts: Any = None) -> int:
        """Contact stage 0..4 of the task (ACT's staged reward), from ``contacts`` when given."""

    def _evaluate(self) -> tuple[float, bool]:
        """Reward = stage; success only at the top stage, as ACT."""
        stage = self.stage()
        return float(stage), stage == TOP_STAGE


class AlohaInsertionEnv(AlohaEnv):
    """Right arm picks the peg, left arm the socket; insert the peg until it touches the pin."""

    task_xml = "aloha/insertion.xml"
    randomization_physics = PhysicsScope(bodies=("peg", "socket"))
    environment_state_names = pose_names("peg") + pose_names("socket")

    def __init__(self, *args: Any, clearance_m: float = ACT_CLEARANCE_M, **kwargs: Any) -> None:
        """``clearance_m``: gap between the peg and each socket wall (default ACT's 8 mm; real fits ~1-2 mm)."""
        if not MIN_CLEARANCE_M <= clearance_m <= ACT_CLEARANCE_M:
            raise TaskConfigError(f"clearance_m must be in [{MIN_CLEARANCE_M}, {ACT_CLEARANCE_M}] m, got {clearance_m}")
        self.socket_geometry = SocketGeometry(float(clearance_m))
        super().__init__(*args, **kwargs)

    def _build_spec(self) -> mujoco.MjSpec:
        spec = build_spec(self.task_xml)
        if self.socket_geometry.clearance_m != ACT_CLEARANCE_M:  # the file's walls otherwise: same bytes
            self.socket_geometry.apply(spec)
        return spec

    def _setup_props(self) -> None:
        m = self.model
        self._peg = (m.geom("peg").id,)
        self._socket_walls = tuple(m.geom(g).id for g in SOCKET_GEOMS)
        self._pin = (m.geom("pin").id,)

    def _place_props(self, rng: np.random.Generator) -> None:
        peg_xy = self._spawn_xy(rng, PEG_SPAWN)
        socket_xy = self._spawn_xy(rng, SOCKET_SPAWN)
        self._set_free_pose("peg", np.array([*peg_xy, PEG_HALF_M[2]]))
        self._set_free_pose("socket", np.array([*socket_xy, self.socket_geometry.outer_half[2]]))

    def environment_state(self) -> np.ndarray:
        """Peg then socket pose: position (m) and quaternion (w x y z)."""
        peg, socket = self.body_pose("peg"), self.body_pose("socket")
        return np.concatenate([peg.pos, peg.quat, socket.pos, socket.quat]).astype(np.float32)

    def peg_tip_in_socket(self) -> np.ndarray:
        """Position (m) of the peg end nearer the socket centre, in the socket's frame."""
        peg, socket = self.body_pose("peg"), self.body_pose("socket")
        return tip_in_socket(peg.pos, peg.quat, socket.pos, socket.quat)

    def peg_inside_socket(self) -> bool:
        """Whether the peg's leading end lies inside the socket's cavity."""
        return bool(np.all(np.abs(self.peg_tip_in_socket()) <= self.socket_geometry.cavity_half))

    def contacts(self) -> InsertionContacts:
        """The task's contacts now."""
        socket = self._socket_walls + self._pin
        return InsertionContacts(
            left_touch_socket=self.touching(self._pads["left"], socket),
            right_touch_peg=self.touching(self._pads["right"], self._peg),
            peg_touch_table=self.touching(self._peg, (self._table,)),
            socket_touch_table=self.touching(socket, (self._table,)),
            peg_touch_socket=self.touching(self._peg, self._socket_walls),
            peg_touch_pin=self.touching(self._peg, self._pin),
        )

    def stage(self, contacts: InsertionContacts | None = None) -> int:
        """ACT's insertion stages. Stage 3 also counts a peg that entered the mouth without grazing a
        wall (ACT's wall contact is a proxy for that); stage 4 also needs the peg's tip inside."""
        c = contacts if contacts is not None else self.contacts()
        lifted = not c.peg_touch_table and not c.socket_touch_table
        stage = 0
        if c.left_touch_socket and c.right_touch_peg:
            stage = 1
        if c.left_touch_socket and c.right_touch_peg and lifted:
            stage = 2
        if (c.peg_touch_socket or self.peg_inside_socket()) and lifted:
            stage = 3
        if c.peg_touch_pin and self.peg_inside_socket():
            stage = 4
        return stage

    def task_state(self) -> AlohaInsertionState:
        """Robot state, peg/socket poses, peg tip in the socket frame, contacts and stage."""
        contacts = self.contacts()  # read once, for the state and the stage
        return AlohaInsertionState(
            time=float(self.data.time),
            arms=self.arm_states(),
            peg=self.body_pose("peg"),
            socket=self.body_pose("socket"),
            peg_tip_in_socket=self.peg_tip_in_socket(),
            contacts=contacts,
            stage=self.stage(contacts),
        )


class AlohaTransferCubeEnv(AlohaEnv):
    """Right arm picks the cube and hands it to the left arm, which holds it in the air."""

    task_xml = "aloha/transfer_cube.xml"
    randomization_physics = PhysicsScope(bodies=("box",), resizable_geoms=("box",))
    environment_state_names = pose_names("box")

    def _setup_props(self) -> None:
        self._box = (self.model.geom("box").id,)
        self._right_hand = tuple(self.model.geom(f"right/{g}").id for g in ("left_pad", "right_pad", "palm"))

    def _place_props(self, rng: np.random.Generator) -> None:
        xy = self._spawn_xy(rng, BOX_SPAWN)
        half = self.model.geom_size[self._box[0], 2]  # BOX_HALF_M unless randomize resized it
        self._set_free_pose("box", np.array([*xy, half]))

    def environment_state(self) -> np.ndarray:
        """Cube pose: position (m) and quaternion (w x y z)."""
        box = self.body_pose("box")
        return np.concatenate([box.pos, box.quat]).astype(np.float32)

    def right_clearance(self) -> float:
        """Distance (m) from the right gripper's pads and palm to the cube (negative: penetrating)."""
        box, far = self._box[0], 0.1  # beyond ``far`` MuJoCo reports ``far``: released either way
        return min(mujoco.mj_geomDistance(self.model, self.data, g, box, far, None) for g in self._right_hand)

    def contacts(self) -> TransferContacts:
        """The task's contacts now."""
        left_pads = [self.touching((p,), self._box) for p in self._pads["left"]]
        right_touch = self.touching(self._pads["right"], self._box)
        released = (not right_touch and self.gripper_opening("right") >= RELEASED_OPENING
                    and self.right_clearance() >= RELEASE_CLEARANCE_M)
        return TransferContacts(
            right_touch_box=right_touch,
            left_touch_box=any(left_pads),
            left_grasp_box=all(left_pads),
            box_touch_table=self.touching(self._box, (self._table,)),
            right_released=released,
        )

    def stage(self, contacts: TransferContacts | None = None) -> int:
        """ACT's transfer stages; stage 4 ("left holds it in the air") needs both left pads on the cube
        and the right gripper released (ACT's stage 4 lets both hands hold it)."""
        c = contacts if contacts is not None else self.contacts()
        stage = 0
        if c.right_touch_box:
            stage = 1
        if c.right_touch_box and not c.box_touch_table:
            stage = 2
        if c.left_touch_box:
            stage = 3
        if c.left_grasp_box and not c.box_touch_table and c.right_released:
            stage = 4
        return stage

    def task_state(self) -> AlohaTransferState:
        """Robot state, cube pose, contacts and stage."""
        contacts = self.contacts()  # read once, for the state and the stage
        return AlohaTransferState(
            time=float(self.data.time), arms=self.arm_states(), box=self.body_pose("box"),
            contacts=contacts, stage=self.stage(contacts),
        )


register_task(TaskSpec(
    "insertion", "datagen/AlohaInsertion-v0", AlohaInsertionEnv, max_episode_steps=400,
    robot="ALOHA: two ViperX-300 arms, peg into socket", expert="experts.aloha:AlohaInsertionExpert",
    expert_options={"socket_sigma_m": 0.0}, task_options={"clearance_m": ACT_CLEARANCE_M},
    description="Insert the peg into the socket.", robot_type="aloha", act_task_prefixes=("sim_insertion",),
    wrist_cameras={"left_wrist": wrist_camera("left", "socket", "left_touch_socket"),
                   "right_wrist": wrist_camera("right", "peg", "right_touch_peg")},
    grasped=attrgetter("contacts.right_touch_peg")))
register_task(TaskSpec(
    "transfer_cube", "datagen/AlohaTransferCube-v0", AlohaTransferCubeEnv, max_episode_steps=400,
    robot="ALOHA: two ViperX-300 arms, hand a cube over", expert="experts.aloha:AlohaTransferCubeExpert",
    description="Pick up the cube with the right arm and hand it over to the left arm.", robot_type="aloha",
    act_task_prefixes=("sim_transfer_cube",),
    wrist_cameras={"left_wrist": wrist_camera("left", "box", "left_grasp_box"),
                   "right_wrist": wrist_camera("right", "box", "right_touch_box")},
    grasped=attrgetter("contacts.right_touch_box")))
