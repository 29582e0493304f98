"""One declaration per task feeds the gymnasium registry, ``datagen list``, the factory and the docs.

Each task family declares its tasks once, at the bottom of its env module::

    register_task(TaskSpec("peg_stage", "datagen/PegStage-v0", PegStageEnv, max_episode_steps=100,
                           robot="3-axis Cartesian stage ...", expert="experts.peg_stage:PegStageExpert",
                           description="Insert the peg into the hole.", robot_type="cartesian_stage"))

Every per-task fact that generic code needs lives here or on the env class (the names of the
state and action dimensions), never in a table keyed by task name elsewhere: the exports, the
image audit, ``envs.act_sim`` and the viewer read them from the spec.

Task modules are found without a list to keep in sync: every module of the ``envs`` package, every
module named in ``DATAGEN_TASK_MODULES`` (comma-separated) and every entry point of the group
``mujoco_datagen.tasks`` is imported once by :func:`load_task_modules`. Adding a task edits
nothing generic. The expert is *named*, never imported here: envs do not depend on experts.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import TYPE_CHECKING, Any

import gymnasium as gym
from gymnasium.envs.registration import register, registry

from envs.errors import UnknownTaskError

if TYPE_CHECKING:
    from envs.base import MujocoTaskEnv

#: Environment variable naming extra task modules (plugins, test-only tasks).
TASK_MODULES_ENV = "DATAGEN_TASK_MODULES"
ENTRY_POINT_GROUP = "mujoco_datagen.tasks"
#: Modules of the ``envs`` package that declare no task.
_INFRASTRUCTURE = {"base", "errors", "registry", "rendering", "act_sim"}


#: A test on a task state (the frozen dataclass ``task_state()`` returns). Declare named functions
#: or ``operator.attrgetter``, not lambdas, so a spec stays picklable.
StatePredicate = Callable[[Any], bool]


@dataclass(frozen=True)
class WristCamera:
    """A camera riding on a gripper: the finger bodies it should see and the object that arm grasps."""

    fingers: tuple[str, ...]  # body names
    target: str  # body name
    grasped: StatePredicate  # this arm holds the target


@dataclass(frozen=True)
class TaskSpec:
    """Everything the factory, the CLI, the exports and the tools need to know about one task."""

    name: str  # CLI name, e.g. "insertion"
    env_id: str  # gym id, e.g. "datagen/AlohaInsertion-v0"
    env_class: type[MujocoTaskEnv]
    max_episode_steps: int
    robot: str  # one line for `datagen list`
    expert: str  # "module:Class" of the scripted expert, imported only by whoever runs it
    #: Default keyword arguments of the expert; ``--expert-option key=value`` overrides them.
    expert_options: Mapping[str, Any] = field(default_factory=dict)
    #: Keyword options of the env constructor and their defaults; ``--task-option key=value`` sets them.
    task_options: Mapping[str, Any] = field(default_factory=dict)
    #: One sentence saying what success is: the LeRobot task string of every exported frame.
    description: str = ""
    #: LeRobot's ``robot_type`` (``info.json``), e.g. "aloha"; None when there is no such robot.
    robot_type: str | None = None
    #: Cameras on a gripper, by camera name (the image audit measures what they see).
    wrist_cameras: Mapping[str, WristCamera] = field(default_factory=dict)
    #: The state that counts as "grasp" (the first step it holds): a key frame of the image audit.
    grasped: StatePredicate | None = None
    #: ACT's names of this task (``sim_insertion`` matches ``sim_insertion_scripted``), for envs.act_sim.
    act_task_prefixes: tuple[str, ...] = ()

    @property
    def default_cameras(self) -> tuple[str, ...]:
        """The env class's default cameras (declared once, on the class)."""
        return tuple(self.env_class.default_cameras)

    @property
    def state_names(self) -> tuple[str, ...]:
        """A name per dimension of ``agent_pos()`` (stored as ``observation.state``), from the env class."""
        return tuple(self.env_class.state_names)

    @property
    def environment_state_names(self) -> tuple[str, ...]:
        """A name per dimension of ``environment_state()``, from the env class."""
        return tuple(self.env_class.environment_state_names)

    @property
    def action_names(self) -> tuple[str, ...]:
        """A name per dimension of the action (per axis of a MultiDiscrete), from the env class."""
        return tuple(self.env_class.action_names)

    @property
    def entry_point(self) -> str:
        """``module:Class`` of the env, as gymnasium's registry stores it."""
        return f"{self.env_class.__module__}:{self.env_class.__qualname__}"

    def make_env(self, **kwargs: Any) -> gym.Env:
        """A new environment instance through gymnasium (kwargs go to the env constructor)."""
        return gym.make(self.env_id, **kwargs)


TASKS: dict[str, TaskSpec] = {}


def register_task(spec: TaskSpec) -> TaskSpec:
    """Add ``spec`` to the task table and to gymnasium's registry (idempotent for the same spec)."""
    known = TASKS.get(spec.name)
    if known is not None and known.env_id != spec.env_id:
        raise ValueError(f"task name {spec.name!r} is already declared for {known.env_id}")
    TASKS[spec.name] = spec
    if spec.env_id not in registry:
        register(id=spec.env_id, entry_point=spec.entry_point, max_episode_steps=spec.max_episode_steps)
    return spec


def load_task_modules() -> None:
    """Import every module that declares tasks: the ``envs`` package, the env variable, entry points."""
    import envs

    names = [f"envs.{m.name}" for m in pkgutil.iter_modules(envs.__path__) if m.name not in _INFRASTRUCTURE]
    names += [n.strip() for n in os.environ.get(TASK_MODULES_ENV, "").split(",") if n.strip()]
    for name in names:
        importlib.import_module(name)
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        entry.load()


def get_task(name: str) -> TaskSpec:
    """The spec of task ``name``; the error lists the known tasks."""
    try:
        return TASKS[name]
    except KeyError:
        raise UnknownTaskError(f"unknown task {name!r}; known tasks: {', '.join(TASKS)}") from None


def task_of_env_id(env_id: str) -> TaskSpec:
    """The spec registered under gym id ``env_id``."""
    for spec in TASKS.values():
        if spec.env_id == env_id:
            return spec
    raise UnknownTaskError(f"no task has gym id {env_id!r}")
