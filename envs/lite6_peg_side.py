"""xArm Lite6 side peg insertion (ManiSkill's PegInsertionSide on the Lite6): ``datagen/Lite6PegInsertionSide-v0``.

A box-section peg lies on the table; a box standing on the table has a square through-hole in its
side. The robot grasps the peg top-down ``GRASP_FROM_HEAD_M`` behind its head, lifts it, turns
its axis onto the hole's axis and pushes it in sideways. Sizes and poses are drawn per episode as
ManiSkill does, scaled to the Lite6's reach (0.44 m against the Panda's 0.85 m):

- peg half-length ``L`` ~ U[0.055, 0.075] m, half-width ``r`` ~ U[0.0125, 0.016] m (square section);
- hole half-width ``r + CLEARANCE_M`` (3 mm a side, ManiSkill's clearance; ``clearance_m=`` of the
  env sets another, e.g. 0.001 for a machined fit);
- box: half-extent ``B = 0.8 L`` across the face and along the hole, hole centre offset in the face
  ``0.5 (B - h) U[-1, 1]`` per axis (ManiSkill's rule);
- peg centre x U[0.20, 0.30], y U[-0.20, -0.10], yaw pi/2 + U[-pi/3, pi/3] (head towards +y);
- box centre x U[0.25, 0.31], y U[0.16, 0.24], yaw pi/2 + U[-pi/8, pi/8] (hole facing the peg).

Why this peg: the Gripper Lite's wide fingers (the ones ``lite6.xml`` models) move 8.1 mm each, so
the pad gap runs from 22.2 mm (closed) to 38.4 mm (open). A 25-32 mm peg leaves >= 1.4 mm of
squeeze per finger and >= 3.2 mm of clearance per side on the way down; ManiSkill's 30-50 mm pegs
would not fit past 38 mm, and the narrow fingers open to only ~16 mm.

The hole frame (``task_state().hole``) sits at the centre of the hole's entrance with x pointing
into the box. **Success**: the peg head (its +x end face centre) is at least ``INSERT_DEPTH_M``
(30 mm) past the entrance and within the hole's cross-section. **Reward** (0-5): 0..1 the TCP's
distance to the grasp point, 2 both pads on the peg, 3 held off the table, 4 held with the head
within 10 mm of the hole axis and the peg axis within 5 deg of it (ManiSkill's pre-insertion test),
5 inserted. Action and ``agent_pos`` are the Lite6's (:mod:`envs.lite6`); ``environment_state`` =
peg pose (7), hole frame pose (7), peg half-length and half-width, hole half-width.

Geometry is resized in place on reset (sizes, bounding radii, mass, then ``mj_setConst``), so a
physics state belongs to its episode's seed: reset with the seed before restoring a state. The box
is a mocap body: its pose is part of the physics state. Cameras: ``hand`` (on the gripper) and
``base`` (third person), 128x128 by default, RGB-D through ``pixels_depth_agent_pos``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from operator import attrgetter
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

import assets
from envs.base import MujocoTaskEnv
from envs.errors import TaskConfigError
from envs.lite6 import FINGER_BODIES, LITE6_DISTRACTOR_AREA, SCENE_XML, Lite6Robot
from envs.registry import TaskSpec, WristCamera, register_task
from envs.state import ArmState, Pose, TaskState, pose_names

PEG_HALF_LENGTH_RANGE = (0.055, 0.075)
PEG_HALF_WIDTH_RANGE = (0.0125, 0.016)
CLEARANCE_M = 0.003  # hole half-width = peg half-width + this (the env's default ``clearance_m``)
MIN_CLEARANCE_M, MAX_CLEARANCE_M = 0.0002, 0.006
BOX_SCALE = 0.8  # box half-extent (face and depth) = BOX_SCALE x peg half-length
PEG_DENSITY = 500.0  # kg/m^3 (hardwood): 34-77 g
PEG_X_RANGE, PEG_Y_RANGE, PEG_YAW_SPREAD = (0.20, 0.30), (-0.20, -0.10), np.pi / 3
BOX_X_RANGE, BOX_Y_RANGE, BOX_YAW_SPREAD = (0.25, 0.31), (0.16, 0.24), np.pi / 8
#: Fixed mode: mid-range sizes, centred poses, the hole in the middle of the face (the fields of
#: PegSideLayout in order: peg half length and half width, peg and box x y yaw, hole offset).
FIXED = (0.065, 0.014, (0.25, -0.15, np.pi / 2), (0.28, 0.20, np.pi / 2), (0.0, 0.0))

GRASP_FROM_HEAD_M = 0.085  # the peg's grasp point: this far behind its head, on the axis
INSERT_DEPTH_M = 0.03  # success: head this far past the hole entrance
ALIGNED_M, ALIGNED_RAD = 0.01, np.deg2rad(5.0)  # stage 4: head off the hole axis, peg axis off the hole axis
PRE_INSERT_RANGE_M = 0.06  # stage 4 also needs the head at most this far in front of the entrance
REACH_SCALE_M = 0.2
LIFTED_M = 0.01  # peg centre this much above its resting height (and off the table) = lifted
BASE_CAMERA_EYE, BASE_CAMERA_TARGET, BASE_CAMERA_FOVY = (0.56, -0.34, 0.30), (0.26, 0.0, 0.05), 58.0
#: hand camera, in the gripper body frame (z along the fingers, x towards the held peg's head)
HAND_CAMERA_POS, HAND_CAMERA_TARGET, HAND_CAMERA_FOVY = (0.0, 0.05, 0.035), (0.06, 0.0, 0.075), 90.0
WALLS = ("bottom", "top", "left", "right")
LINER_HALF_M = 0.0005  # half-thickness of the visual hole liners


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)])


def _rotate(quat: np.ndarray, vec: ArrayLike) -> np.ndarray:
    out = np.empty(3)
    mujoco.mju_rotVecQuat(out, np.asarray(vec, dtype=np.float64), quat)
    return out


def look_at_xyaxes(eye: Any, target: Any, up: Any = (0.0, 0.0, 1.0)) -> list[float]:
    """MuJoCo camera ``xyaxes`` for a camera at ``eye`` looking at ``target``, image up towards ``up``."""
    back = np.asarray(eye, float) - np.asarray(target, float)
    back /= np.linalg.norm(back)
    right = np.cross(np.asarray(up, float), back)
    right /= np.linalg.norm(right)
    return [*right, *np.cross(back, right)]


def add_hand_camera_mount(gripper: mujoco.MjsBody, xyaxes: list[float]) -> None:
    """The hand camera's body (its front face 0.5 mm behind the lens) on a bracket from the housing's side.

    Visual only (group 1, no contact, no mass); the bracket leaves the housing behind the camera's
    image plane, so the 90 deg view never sees it."""
    look = np.asarray(HAND_CAMERA_TARGET, float) - np.asarray(HAND_CAMERA_POS, float)
    centre = np.asarray(HAND_CAMERA_POS, float) - 0.0085 * look / np.linalg.norm(look)
    visual = {"contype": 0, "conaffinity": 0, "group": 1, "density": 0.0, "material": "camera_body"}
    body = gripper.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.012, 0.009, 0.008], pos=centre, **visual)
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    body.alt.xyaxes = xyaxes
    gripper.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.003, 0.005, 0.0], fromto=[-0.012, 0.026, 0.02, *centre],
                     **visual)


def wall_boxes(half: float, hole: float, oy: float, oz: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre, half-size) of the four walls around a square hole, in the box frame (x = hole axis)."""
    lo_z, hi_z, lo_y, hi_y = oz - hole, oz + hole, oy - hole, oy + hole
    return [
        (np.array([0.0, 0.0, (-half + lo_z) / 2]), np.array([half, half, (lo_z + half) / 2])),  # bottom
        (np.array([0.0, 0.0, (hi_z + half) / 2]), np.array([half, half, (half - hi_z) / 2])),  # top
        (np.array([0.0, (-half + lo_y) / 2, oz]), np.array([half, (lo_y + half) / 2, hole])),  # left
        (np.array([0.0, (hi_y + half) / 2, oz]), np.array([half, (half - hi_y) / 2, hole])),  # right
    ]


def liner_boxes(half: float, hole: float, oy: float, oz: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre, half-size) of dark visual plates on the hole's four inner faces, so the hole reads in images."""
    t, depth = LINER_HALF_M, half - LINER_HALF_M
    return [
        (np.array([0.0, oy, oz - hole + t]), np.array([depth, hole, t])),
        (np.array([0.0, oy, oz + hole - t]), np.array([depth, hole, t])),
        (np.array([0.0, oy - hole + t, oz]), np.array([depth, t, hole])),
        (np.array([0.0, oy + hole - t, oz]), np.array([depth, t, hole])),
    ]


@dataclass(frozen=True)
class PegSideLayout:
    """One episode's sizes and poses (metres, radians)."""

    peg_half_length: float
    peg_half_width: float
    peg_xy_yaw: tuple[float, float, float]
    box_xy_yaw: tuple[float, float, float]
    hole_offset: tuple[float, float]  # hole centre in the face (box y, box z) from the face centre
    clearance: float = CLEARANCE_M  # hole half-width minus peg half-width

    @property
    def hole_half_width(self) -> float:
        return self.peg_half_width + self.clearance

    @property
    def box_half(self) -> float:
        return BOX_SCALE * self.peg_half_length

    @classmethod
    def sample(cls, rng: np.random.Generator | None, clearance: float = CLEARANCE_M) -> PegSideLayout:
        """The fixed layout (``rng=None``) or one drawn from the ranges of the module doc."""
        if rng is None:
            return cls(*FIXED, clearance=clearance)
        length, width = rng.uniform(*PEG_HALF_LENGTH_RANGE), rng.uniform(*PEG_HALF_WIDTH_RANGE)
        peg = (rng.uniform(*PEG_X_RANGE), rng.uniform(*PEG_Y_RANGE), np.pi / 2 + rng.uniform(-1, 1) * PEG_YAW_SPREAD)
        box = (rng.uniform(*BOX_X_RANGE), rng.uniform(*BOX_Y_RANGE), np.pi / 2 + rng.uniform(-1, 1) * BOX_YAW_SPREAD)
        spread = 0.5 * (BOX_SCALE * length - (width + clearance))
        offset_y, offset_z = spread * rng.uniform(-1.0, 1.0, size=2)
        return cls(float(length), float(width), (float(peg[0]), float(peg[1]), float(peg[2])),
                   (float(box[0]), float(box[1]), float(box[2])), (float(offset_y), float(offset_z)), clearance)


@dataclass(frozen=True, eq=False)
class PegSideState(TaskState):
    """Arm, fingers, peg and hole frames, the head in the hole frame, contacts, stage 0..5."""

    arm: ArmState
    finger_q: np.ndarray  # finger joint positions (m), left then right
    peg: Pose  # peg centre, x along the peg towards the head
    peg_head: Pose  # centre of the head's end face, same orientation
    peg_half_length: float
    peg_half_width: float
    hole: Pose  # entrance centre, x into the box
    hole_half_width: float
    box: Pose  # box centre (same orientation as the hole)
    box_half: float
    head_in_hole: np.ndarray  # head position in the hole frame (m)
    axis_angle: float  # angle between the peg axis and the hole axis (rad)
    left_pad_contact: bool
    right_pad_contact: bool
    peg_on_table: bool
    peg_touches_box: bool
    stage: float

    @property
    def grasped(self) -> bool:
        """Both pads on the peg."""
        return self.left_pad_contact and self.right_pad_contact

    @property
    def inserted(self) -> bool:
        """The success test: head ``INSERT_DEPTH_M`` deep and inside the hole's cross-section."""
        x, y, z = self.head_in_hole
        return bool(x >= INSERT_DEPTH_M and abs(y) <= self.hole_half_width and abs(z) <= self.hole_half_width)


def build_peg_side_spec() -> mujoco.MjSpec:
    """The Lite6 scene with the cube swapped for a peg, a mocap box with a hole, and two cameras."""
    spec = mujoco.MjSpec.from_file(str(assets.path(SCENE_XML)))
    spec.delete(spec.body("cube"))
    for key in list(spec.keys):
        spec.delete(key)
    # Geoms are resized every reset: the compile-time bounding-volume trees would go stale.
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_MIDPHASE
    spec.add_material(name="peg", rgba=[0.90, 0.55, 0.15, 1.0])
    spec.add_material(name="peg_head", rgba=[0.85, 0.10, 0.10, 1.0])
    spec.add_material(name="box", rgba=[0.25, 0.45, 0.75, 1.0])
    spec.add_material(name="hole", rgba=[0.06, 0.06, 0.08, 1.0])
    box_geom = mujoco.mjtGeom.mjGEOM_BOX
    peg = spec.worldbody.add_body(name="peg", pos=[0.25, -0.15, 0.014])
    peg.add_freejoint(name="peg")
    peg.add_geom(name="peg", type=box_geom, size=[0.065, 0.014, 0.014], material="peg", condim=4,
                 friction=[0.5, 0.005, 0.0001], solref=[0.005, 1.0], contype=1, conaffinity=3, density=PEG_DENSITY)
    # The head's last 15 mm in red, a hair proud of the peg so it draws over it; no collision, no mass.
    peg.add_geom(name="peg_head", type=box_geom, size=[0.0075, 0.0142, 0.0142], pos=[0.0575, 0, 0],
                 material="peg_head", contype=0, conaffinity=0, density=0.0)
    box = spec.worldbody.add_body(name="box", mocap=True, pos=[0.28, 0.2, 0.05])
    for wall in WALLS:
        box.add_geom(name=f"box_{wall}", type=box_geom, size=[0.05, 0.05, 0.01], material="box",
                     friction=[0.5, 0.005, 0.0001], contype=1, conaffinity=3)
        box.add_geom(name=f"hole_liner_{wall}", type=box_geom, size=[0.05, 0.01, 0.0005], material="hole",
                     contype=0, conaffinity=0)
    # hand: beside the gripper housing, outside the right finger's stroke, looking down and forward along
    # tool +x (where the held peg's head points): the right finger, the peg and the hole ahead are in view
    # (the housing hides the pads from a camera in front of it, the peg hides the hole from one above it).
    # base: third person from the peg's side of the table, facing the hole's side of the box.
    hand_axes = look_at_xyaxes(HAND_CAMERA_POS, HAND_CAMERA_TARGET, (1, 0, 0))
    spec.body("gripper_body").add_camera(name="hand", pos=HAND_CAMERA_POS, fovy=HAND_CAMERA_FOVY, xyaxes=hand_axes)
    add_hand_camera_mount(spec.body("gripper_body"), hand_axes)
    spec.worldbody.add_camera(name="base", pos=BASE_CAMERA_EYE, fovy=BASE_CAMERA_FOVY,
                              xyaxes=look_at_xyaxes(BASE_CAMERA_EYE, BASE_CAMERA_TARGET))
    return spec


class Lite6PegInsertionSideEnv(Lite6Robot, MujocoTaskEnv):
    """Grasp a peg lying on the table and insert it sideways into a hole in a box (see the module doc)."""

    control_dt = 1.0 / 30.0
    default_cameras = ("hand", "base")
    default_image_size = (128, 128)
    terminate_on_success = True
    environment_state_names = (*pose_names("peg"), *pose_names("hole"), "peg_half_length", "peg_half_width",
                               "hole_half_width")

    distractor_area = LITE6_DISTRACTOR_AREA

    def __init__(self, *args: Any, clearance_m: float = CLEARANCE_M, **kwargs: Any) -> None:
        """``clearance_m``: hole half-width minus peg half-width (default ManiSkill's 3 mm)."""
        if not MIN_CLEARANCE_M <= clearance_m <= MAX_CLEARANCE_M:
            raise TaskConfigError(f"clearance_m must be in [{MIN_CLEARANCE_M}, {MAX_CLEARANCE_M}] m, got {clearance_m}")
        self.clearance_m = float(clearance_m)
        super().__init__(*args, **kwargs)

    def _build_spec(self) -> mujoco.MjSpec:
        return build_peg_side_spec()

    def _setup_task(self) -> None:
        m = self.model
        self._setup_robot()
        self._peg_qpos = m.joint("peg").qposadr[0]
        self._peg_body, self._box_mocap = m.body("peg").id, m.body("box").mocapid[0]
        self._peg_geom, self._head_geom = m.geom("peg").id, m.geom("peg_head").id
        self._wall_geoms = tuple(m.geom(f"box_{w}").id for w in WALLS)
        self._liner_geoms = tuple(m.geom(f"hole_liner_{w}").id for w in WALLS)
        self.layout = PegSideLayout.sample(None, self.clearance_m)
        self._apply_layout(self.layout)

    # --------------------------------------------------------------- layout
    def _set_box_geom(self, geom: int, pos: np.ndarray, half: np.ndarray) -> None:
        self.model.geom_pos[geom] = pos
        self.model.geom_size[geom] = half
        self.model.geom_aabb[geom] = np.concatenate([np.zeros(3), half])
        self.model.geom_rbound[geom] = float(np.linalg.norm(half))

    def _apply_layout(self, layout: PegSideLayout) -> None:
        """Resize peg and walls to ``layout`` and refresh the model's derived constants."""
        m, length, width = self.model, layout.peg_half_length, layout.peg_half_width
        self._set_box_geom(self._peg_geom, np.zeros(3), np.array([length, width, width]))
        head = np.array([0.0075, width + 2e-4, width + 2e-4])
        self._set_box_geom(self._head_geom, np.array([length - head[0], 0.0, 0.0]), head)
        mass = PEG_DENSITY * 8.0 * length * width * width
        m.body_mass[self._peg_body] = mass
        m.body_inertia[self._peg_body] = mass / 3.0 * np.array(
            [2 * width**2, length**2 + width**2, length**2 + width**2])
        hole = (layout.box_half, layout.hole_half_width, *layout.hole_offset)
        for geoms, boxes in ((self._wall_geoms, wall_boxes(*hole)), (self._liner_geoms, liner_boxes(*hole))):
            for geom, (pos, half) in zip(geoms, boxes):
                self._set_box_geom(geom, pos, half)
        mujoco.mj_setConst(m, self.data)  # invweights (constraint scaling) follow the new mass

    # ---------------------------------------------------------------- hooks
    def _initialize_episode(self, rng: np.random.Generator) -> None:
        self.layout = PegSideLayout.sample(rng if self.mode == "random" else None, self.clearance_m)
        self._apply_layout(self.layout)
        mujoco.mj_resetData(self.model, self.data)  # mj_setConst used the data as scratch
        lay = self.layout
        x, y, yaw = lay.peg_xy_yaw
        self.data.qpos[self._peg_qpos: self._peg_qpos + 7] = [x, y, lay.peg_half_width, *_yaw_quat(yaw)]
        bx, by, byaw = lay.box_xy_yaw
        self.data.mocap_pos[self._box_mocap] = [bx, by, lay.box_half]
        self.data.mocap_quat[self._box_mocap] = _yaw_quat(byaw)
        self._place_robot_home()

    # ------------------------------------------------------------- readings
    def hole_pose(self) -> Pose:
        """The hole frame: entrance centre, x into the box."""
        box_pos, quat = self.data.mocap_pos[self._box_mocap], self.data.mocap_quat[self._box_mocap].copy()
        local = np.array([-self.layout.box_half, *self.layout.hole_offset])
        return Pose(box_pos + _rotate(quat, local), quat)

    def environment_state(self) -> np.ndarray:
        """Peg pose (7), hole frame pose (7), peg half-length, peg half-width, hole half-width."""
        peg = self.data.qpos[self._peg_qpos: self._peg_qpos + 7]
        hole = self.hole_pose()
        sizes = [self.layout.peg_half_length, self.layout.peg_half_width, self.layout.hole_half_width]
        return np.concatenate([peg, hole.pos, hole.quat, sizes]).astype(np.float32)

    def task_state(self) -> PegSideState:
        """Arm, peg, head and hole frames, head in the hole frame, contacts, stage."""
        lay, peg, hole = self.layout, self.body_pose("peg"), self.hole_pose()
        head = Pose(peg.pos + _rotate(peg.quat, [lay.peg_half_length, 0.0, 0.0]), peg.quat)
        hole_inv = np.empty(4)
        mujoco.mju_negQuat(hole_inv, hole.quat)
        head_in_hole = _rotate(hole_inv, head.pos - hole.pos)
        cos_axis = _rotate(peg.quat, [1.0, 0.0, 0.0]) @ _rotate(hole.quat, [1.0, 0.0, 0.0])
        left, right = (self.touching((pad,), (self._peg_geom,)) for pad in self._pads)
        box = self.data.mocap_pos[self._box_mocap].copy()
        state = PegSideState(
            arm=ArmState(joints=self.joint_positions(), gripper=float(self.data.ctrl[self._gripper_actuator]),
                         tcp=self.site_pose("tcp"), base_pos=self.body_pose("link_base").pos),
            finger_q=self.data.qpos[self._finger_qpos].copy(),
            peg=peg, peg_head=head, peg_half_length=lay.peg_half_length, peg_half_width=lay.peg_half_width,
            hole=hole, hole_half_width=lay.hole_half_width, box=Pose(box, hole.quat), box_half=lay.box_half,
            head_in_hole=head_in_hole, axis_angle=float(np.arccos(np.clip(cos_axis, -1.0, 1.0))),
            left_pad_contact=left, right_pad_contact=right,
            peg_on_table=self.touching((self._peg_geom,), (self._table_geom,)),
            peg_touches_box=self.touching((self._peg_geom,), self._wall_geoms),
            stage=0.0,
        )
        return replace(state, stage=self._stage(state))

    def grasp_point(self, state: PegSideState) -> np.ndarray:
        """World position of the peg's grasp point (``GRASP_FROM_HEAD_M`` behind the head)."""
        return state.peg_head.pos - GRASP_FROM_HEAD_M * _rotate(state.peg.quat, [1.0, 0.0, 0.0])

    def _stage(self, s: PegSideState) -> float:
        if s.inserted:
            return 5.0
        lifted = s.grasped and not s.peg_on_table and s.peg.pos[2] > s.peg_half_width + LIFTED_M
        x, y, z = s.head_in_hole
        aligned = (max(abs(y), abs(z)) < ALIGNED_M and s.axis_angle < ALIGNED_RAD
                   and -PRE_INSERT_RANGE_M <= x < INSERT_DEPTH_M)
        if lifted:
            return 4.0 if aligned else 3.0
        if s.grasped:
            return 2.0
        distance = float(np.linalg.norm(s.arm.tcp.pos - self.grasp_point(s)))
        return float(1.0 - np.tanh(distance / REACH_SCALE_M))

    def _evaluate(self) -> tuple[float, bool]:
        state = self.task_state()
        return state.stage, state.inserted


register_task(TaskSpec("lite6_peg_side", "datagen/Lite6PegInsertionSide-v0", Lite6PegInsertionSideEnv,
                       max_episode_steps=300, robot="xArm Lite6 + pneumatic gripper, side peg insertion (ManiSkill)",
                       expert="experts.lite6_peg_side:Lite6PegSideExpert", expert_options={"hole_sigma_m": 0.0},
                       task_options={"clearance_m": CLEARANCE_M},
                       description="Grasp the peg and insert it sideways into the hole in the box.",
                       robot_type="lite6", grasped=attrgetter("grasped"),
                       wrist_cameras={"hand": WristCamera(FINGER_BODIES, "peg", attrgetter("grasped"))}))
