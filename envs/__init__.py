"""Gymnasium tasks of mujoco-datagen; importing this package registers every id.

    import gymnasium as gym, envs
    env = gym.make("datagen/PegStage-v0")
    # or, without the import: gym.make("envs:datagen/PegStage-v0")
"""

from __future__ import annotations

import os

# Headless rendering out of the box: EGL (through Mesa here) when no display is set.
# Must happen before anything imports mujoco's GL layer.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from gymnasium.envs.registration import register, registry  # noqa: E402

#: gym id -> (entry point, max episode steps)
ENV_SPECS: dict[str, tuple[str, int]] = {
    "datagen/PegStage-v0": ("envs.peg_stage:PegStageEnv", 100),
    "datagen/AlohaInsertion-v0": ("envs.aloha:AlohaInsertionEnv", 400),
    "datagen/AlohaTransferCube-v0": ("envs.aloha:AlohaTransferCubeEnv", 400),
    "datagen/Lite6Grasp-v0": ("envs.lite6:Lite6GraspEnv", 150),
    "datagen/Lite6Lift-v0": ("envs.lite6:Lite6LiftEnv", 150),
    "datagen/PushT-v0": ("envs.pusht:PushTEnv", 300),
}


def _register_all() -> None:
    for env_id, (entry_point, max_steps) in ENV_SPECS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps)


_register_all()
