"""Settings of one ``datagen run`` and the environments every stage builds from them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import gymnasium as gym

from envs.registry import TaskSpec, get_task

#: The one observation type the pipeline records with: ``agent_pos`` and ``environment_state``
#: as arrays; camera frames are rendered separately into per-episode buffers.
RECORDING_OBS_TYPE = "environment_state_agent_pos"


@dataclass(frozen=True)
class GenerationConfig:
    """Settings shared by every attempt of one ``datagen run``."""

    task: str
    env_kwargs: dict[str, Any]  # mode, image_size, image_quality
    cameras: tuple[str, ...]
    depth: bool = False
    noise: float = 0.0
    base_seed: int = 0
    image_codec: str = "lz4"
    expert_options: dict[str, Any] = field(default_factory=dict)
    record_until: str = "success"  # or "max-steps" (see rollout.RECORD_UNTIL)

    @property
    def until_max_steps(self) -> bool:
        """Whether episodes run on to the step limit after success."""
        return self.record_until == "max-steps"

    @property
    def spec(self) -> TaskSpec:
        """The task's registry entry."""
        return get_task(self.task)


def recording_env(spec: TaskSpec, cameras: Sequence[str] = (), env_kwargs: Mapping[str, Any] | None = None) -> gym.Env:
    """An env of ``spec``'s task in the pipeline's observation type, rendering ``cameras`` only."""
    return spec.make_env(obs_type=RECORDING_OBS_TYPE, camera_names=tuple(cameras), **dict(env_kwargs or {}))


def env_from_store(attrs: Mapping[str, Any], cameras: Sequence[str] = (),
                   image_size: Sequence[int] | None = None) -> gym.Env:
    """The env a store was recorded with (task and env kwargs from its attributes), rendering ``cameras``."""
    env_kwargs = dict(attrs["env_kwargs"])
    if image_size is not None:
        env_kwargs["image_size"] = list(image_size)
    return recording_env(get_task(attrs["task"]), cameras, env_kwargs)
