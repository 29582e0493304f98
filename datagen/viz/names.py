"""Readable names for plotted dimensions, found from the model and the stored trajectories.

A dimension is named after a joint (state) or an actuator (action) when the model says so:
the action has exactly one entry per actuator, or a dimension's trajectory over the episode
equals exactly one joint's ``qpos`` (state) or one actuator's next-step ``ctrl`` (action).
Anything else keeps its index, e.g. ``action[6]`` for a normalised gripper command.
"""

from __future__ import annotations

import mujoco
import numpy as np

#: float32 observations of float64 qpos / ctrl agree to about 1e-7 relative; allow some slack.
MATCH_TOLERANCE = 1e-5


def actuator_names(model: mujoco.MjModel) -> list[str]:
    """Every actuator's name ('' when unnamed)."""
    return [model.actuator(i).name for i in range(model.nu)]


def scalar_joints(model: mujoco.MjModel) -> list[tuple[str, int]]:
    """(name, qpos address) of the named hinge and slide joints."""
    scalar = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))  # pybind enums != numpy ints
    return [(model.joint(j).name, int(model.jnt_qposadr[j])) for j in range(model.njnt)
            if int(model.jnt_type[j]) in scalar and model.joint(j).name]


def match_columns(values: np.ndarray, candidates: dict[str, np.ndarray]) -> list[str | None]:
    """For each column of ``values`` (T, D), the one candidate trajectory (T,) it equals, else None."""
    names: list[str | None] = []
    for column in values.T:
        hits = [name for name, traj in candidates.items()
                if np.allclose(column, traj, rtol=MATCH_TOLERANCE, atol=MATCH_TOLERANCE)]
        names.append(hits[0] if len(hits) == 1 else None)
    return names


def _with_fallback(names: list[str | None], prefix: str) -> list[str]:
    return [name or f"{prefix}[{i}]" for i, name in enumerate(names)]


def action_names(model: mujoco.MjModel, actions: np.ndarray, ctrl: np.ndarray, prefix: str = "action") -> list[str]:
    """Names of action dimensions; ``ctrl`` (T, nu) is the control stored with each step's state."""
    dim = actions.shape[1]
    if dim == model.nu and all(actuator_names(model)):
        return actuator_names(model)
    if len(actions) < 2:
        return _with_fallback([None] * dim, prefix)
    # The state of step t+1 holds the ctrl that action t produced.
    candidates = {name: ctrl[1:, i] for i, name in enumerate(actuator_names(model)) if name}
    return _with_fallback(match_columns(actions[:-1], candidates), prefix)


def state_names(model: mujoco.MjModel, state: np.ndarray, qpos: np.ndarray, agent_dim: int) -> list[str]:
    """Names of ``observation.state`` = agent_pos (matched to joints) then environment_state (``env[i]``)."""
    agent_dim = min(agent_dim, state.shape[1])
    candidates = {name: qpos[:, adr] for name, adr in scalar_joints(model)}
    agent = _with_fallback(match_columns(state[:, :agent_dim], candidates), "agent")
    return agent + [f"env[{i}]" for i in range(state.shape[1] - agent_dim)]
