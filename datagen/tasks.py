"""Task registry: CLI name -> gym id, expert, default cameras and a one-line description."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

import envs  # noqa: F401  (registers the gym ids)
from datagen.errors import UnknownTaskError


@dataclass(frozen=True)
class TaskSpec:
    """Everything the factory needs to know about one task."""

    name: str
    env_id: str
    expert: str  # "module:Class", imported only when used
    robot: str
    default_cameras: tuple[str, ...]

    def make_env(self, **kwargs: Any) -> gym.Env:
        """A new environment instance (kwargs go to the env constructor)."""
        return gym.make(self.env_id, **kwargs)

    def make_expert(self) -> Any:
        """A new expert instance."""
        module_name, class_name = self.expert.split(":")
        return getattr(importlib.import_module(module_name), class_name)()


TASKS: dict[str, TaskSpec] = {
    spec.name: spec
    for spec in [
        TaskSpec("insertion", "datagen/AlohaInsertion-v0", "experts.aloha:AlohaInsertionExpert",
                 "ALOHA: two ViperX-300 arms, peg into socket", ("top",)),
        TaskSpec("transfer_cube", "datagen/AlohaTransferCube-v0", "experts.aloha:AlohaTransferCubeExpert",
                 "ALOHA: two ViperX-300 arms, hand a cube over", ("top",)),
        TaskSpec("lite6_grasp", "datagen/Lite6Grasp-v0", "experts.lite6:Lite6Expert",
                 "xArm Lite6 + pneumatic gripper, grasp a cube", ("side", "wrist")),
        TaskSpec("lite6_lift", "datagen/Lite6Lift-v0", "experts.lite6:Lite6Expert",
                 "xArm Lite6 + pneumatic gripper, lift a cube 20 cm", ("side", "wrist")),
        TaskSpec("peg_stage", "datagen/PegStage-v0", "experts.peg_stage:PegStageExpert",
                 "3-axis Cartesian stage, 10 mm peg into 12.5 mm hole, 1.5 mm moves", ("front",)),
        TaskSpec("pusht", "datagen/PushT-v0", "experts.pusht:PushTExpert",
                 "planar pusher and T block (gym-pusht geometry)", ("top",)),
    ]
}


def get_task(name: str) -> TaskSpec:
    """The spec of task ``name``; the error lists the known tasks."""
    try:
        return TASKS[name]
    except KeyError:
        raise UnknownTaskError(f"unknown task {name!r}; known tasks: {', '.join(TASKS)}") from None
