"""The Expert protocol: a closed-loop scripted policy driven by the env's ``task_state()``."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import gymnasium as gym


@runtime_checkable
class Expert(Protocol):
    """A scripted policy. ``reset`` once per episode, then ``act`` on every observation.

    ``act`` may read ``env.unwrapped.task_state()`` (privileged state) and must return an
    action in ``env.action_space``. Because it answers from the current state, the same
    expert labels any policy's rollout (a DAgger oracle).
    """

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        """Bind to ``env`` for a new episode (seed for any randomness of the expert)."""

    def act(self, obs: Any) -> Any:
        """The action for the current state."""
