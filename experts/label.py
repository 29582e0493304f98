"""Gymnasium wrappers that plug an expert into any policy's rollout."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class ExpertLabel(gym.Wrapper):
    """DAgger oracle: ``info["expert_action"]`` is the expert's action for the returned observation.

    The expert answers from the current simulator state (``task_state()``), so the label is
    valid whatever policy chose the actions that led there."""

    def __init__(self, env: gym.Env, expert: Any) -> None:
        super().__init__(env)
        self.expert = expert

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset the env and the expert; label the first observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.expert.reset(self.env, seed)
        return obs, {**info, "expert_action": np.asarray(self.expert.act(obs))}

    def step(self, action: Any):
        """Step with ``action`` (anyone's) and label the new observation."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "expert_action": np.asarray(self.expert.act(obs))}
