"""One generation attempt: expert rollout, open-loop verification, the episode to store."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from datagen.rollout import Rollout, compare_states, replay_actions, run_expert
from datagen.store import depth_key, image_key
from datagen.tasks import get_task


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


@dataclass
class AttemptResult:
    """Outcome of attempt ``attempt`` (seed ``seed``); ``data`` is set when it was verified."""

    attempt: int
    seed: int
    verified: bool
    reason: str = ""
    n_steps: int = 0
    episode_return: float = 0.0
    data: dict[str, np.ndarray] | None = None
    timings: dict[str, float] = field(default_factory=dict)


class AttemptRunner:
    """Owns a rollout env, a separate replay env and the expert of one worker."""

    def __init__(self, config: GenerationConfig) -> None:
        spec = get_task(config.task)
        self.config = config
        self._rollout_env = spec.make_env(obs_type="environment_state_agent_pos", camera_names=(), **config.env_kwargs)
        self._replay_env = spec.make_env(
            obs_type="environment_state_agent_pos", camera_names=config.cameras, **config.env_kwargs
        )
        self._expert = spec.make_expert()

    def run(self, attempt: int) -> AttemptResult:
        """Roll out, replay open loop, and return the verified episode (or why it failed)."""
        seed = self.config.base_seed + attempt
        t0 = time.perf_counter()
        rollout = run_expert(self._rollout_env, self._expert, seed, self.config.noise)
        t1 = time.perf_counter()
        timings = {"rollout_s": t1 - t0}
        if not rollout.success:
            return AttemptResult(attempt, seed, False, "expert did not succeed", len(rollout.actions), timings=timings)
        replay = replay_actions(self._replay_env, seed, rollout.actions, depth=self.config.depth)
        timings["replay_s"] = time.perf_counter() - t1
        mismatch = compare_states(rollout.physics_states, replay.physics_states)
        if mismatch is None and not replay.success:
            mismatch = "open-loop replay did not succeed"
        if mismatch is not None:
            return AttemptResult(attempt, seed, False, mismatch, len(rollout.actions), timings=timings)
        return AttemptResult(
            attempt, seed, True, "", len(rollout.actions), float(replay.rewards.sum()),
            data=episode_arrays(rollout, replay), timings=timings,
        )

    @property
    def expert(self) -> Any:
        """The expert instance (benchmarks read its IK timing)."""
        return self._expert

    def close(self) -> None:
        """Close both environments."""
        self._rollout_env.close()
        self._replay_env.close()


def episode_arrays(rollout: Rollout, replay) -> dict[str, np.ndarray]:
    """The store's per-step arrays for one verified episode (LeRobot key names)."""
    data = {
        "action": rollout.actions,
        "expert_action": rollout.expert_actions,
        "observation.state": replay.agent_pos,
        "observation.environment_state": replay.environment_state,
        "reward": replay.rewards,
        "physics_state": replay.physics_states,
    }
    data.update({image_key(cam): frames for cam, frames in replay.images.items()})
    data.update({depth_key(cam): frames for cam, frames in replay.depth.items()})
    return data
