"""One generation attempt: expert rollout, open-loop verification, the episode to store."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from datagen.pipeline.config import GenerationConfig, recording_env
from datagen.pipeline.rollout import Rollout, compare_states, replay_actions, run_expert
from datagen.pipeline.sinks import EpisodeHandle, EpisodeSink, Streamed
from datagen.store.format import depth_key, image_key
from experts import make_expert

__all__ = ["AttemptResult", "AttemptRunner", "GenerationConfig", "episode_arrays"]


@dataclass
class AttemptResult:
    """Outcome of attempt ``attempt`` (seed ``seed``); ``data`` is set when it was verified."""

    attempt: int
    seed: int
    verified: bool
    reason: str = ""
    n_steps: int = 0
    episode_return: float = 0.0
    data: dict[str, np.ndarray] | None = None  # per-step arrays (frames too unless ``episode`` holds them)
    episode: EpisodeHandle | None = None  # where a sink put the frames (or the whole episode)
    timings: dict[str, float] = field(default_factory=dict)


class AttemptRunner:
    """Owns a rollout env, a separate replay env and the expert of one worker.

    With a ``sink`` the replay streams its frames there (bounded memory) and a verified result
    carries the sink's handle; without one the result holds the whole episode."""

    def __init__(self, config: GenerationConfig, sink: EpisodeSink | None = None) -> None:
        spec = config.spec
        self.config = config
        self._sink = sink
        self._rollout_env = recording_env(spec, (), config.env_kwargs)
        self._replay_env = recording_env(spec, config.cameras, config.env_kwargs)
        self._expert = make_expert(spec, config.expert_options)

    def run(self, attempt: int) -> AttemptResult:
        """Roll out, replay open loop, and return the verified episode (or why it failed)."""
        seed = self.config.base_seed + attempt
        t0 = time.perf_counter()
        rollout = run_expert(self._rollout_env, self._expert, seed, self.config.noise, self.config.until_max_steps)
        t1 = time.perf_counter()
        timings = {"rollout_s": t1 - t0}
        if not rollout.success:
            return AttemptResult(attempt, seed, False, "expert did not succeed", len(rollout.actions), timings=timings)
        frames = self._sink.begin(attempt) if self._sink is not None else None
        replay = replay_actions(self._replay_env, seed, rollout.actions, depth=self.config.depth,
                                until_max_steps=self.config.until_max_steps, sink=frames)
        timings["replay_s"] = time.perf_counter() - t1
        mismatch = compare_states(rollout.physics_states, replay.physics_states)
        if mismatch is None and not replay.success:
            mismatch = "open-loop replay did not succeed"
        if mismatch is not None:
            if self._sink is not None:
                self._sink.discard()
            return AttemptResult(attempt, seed, False, mismatch, len(rollout.actions), timings=timings)
        data, episode = episode_arrays(rollout, replay), None
        episode_return = float(replay.rewards.sum())
        if self._sink is not None:
            meta = {"seed": seed, "success": True, "return": episode_return, "attempt": attempt}
            episode = self._sink.keep(data, meta)
            data = data if isinstance(episode, Streamed) else None  # else the worker's store has it
        return AttemptResult(attempt, seed, True, "", len(rollout.actions), episode_return,
                             data=data, episode=episode, timings=timings)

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
