"""Insertions with a tight fit and an expert aiming from a noisy estimate: how often the peg meets the
hole's walls, how often the expert backs out, and the verified yield.

    python -m bench.studies.insertion_contact --task lite6_peg_side [--n 50] [--clearance 0.001] [--sigma 0.001]
    python -m bench.studies.insertion_contact --task insertion [--n 50] [--clearance 0.002] [--sigma 0.002]

Per seed: the task's expert with its estimate option (side peg ``hole_sigma_m``, ALOHA insertion
``socket_sigma_m``) = SIGMA on the task's env with ``clearance_m`` = CLEARANCE. "wall contact" = the
peg touched the box / socket walls at any step; "before entry" = it touched them while its tip was
still outside the hole (the rim or the face); "backed out" = insertions the expert aborted and aimed
again. The yield counts an episode when it succeeds and an open-loop replay of its actions from
``reset(seed)`` gives bit-identical physics states (what the factory verifies).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from envs.registry import get_task, load_task_modules
from experts import make_expert
from experts.aloha import ENTERED_M


@dataclass(frozen=True)
class Probe:
    """What the study reads of one task: the estimate option, contacts, and the expert's back-out count."""

    sigma_option: str
    wall_contact: Callable[[Any], bool]  # the task state -> peg touches the hole's walls
    tip_in: Callable[[Any], bool]  # the task state -> the peg's tip is inside the hole
    backed_out: str  # the expert's counter of aborted insertions


PROBES = {
    "lite6_peg_side": Probe("hole_sigma_m", lambda s: s.peg_touches_box, lambda s: s.inserted, "face_hits"),
    "insertion": Probe("socket_sigma_m", lambda s: s.contacts.peg_touch_socket, lambda s: s.tip_depth >= ENTERED_M,
                       "rim_hits"),
}


def episode(task: str, env: gym.Env, seed: int, sigma: float) -> dict[str, Any]:
    """One expert episode: success, contacts, back-outs, and its actions and physics states."""
    probe = PROBES[task]
    expert = make_expert(get_task(task), {probe.sigma_option: sigma})
    obs, _ = env.reset(seed=seed)
    expert.reset(env, seed)
    base = env.unwrapped
    out: dict[str, Any] = {"actions": [], "states": [], "contact": False, "before_entry": False, "success": False}
    for _ in range(env.spec.max_episode_steps):
        out["actions"].append(expert.act(obs))
        obs, _, terminated, truncated, info = env.step(out["actions"][-1])
        out["states"].append(base.get_physics_state())
        state = base.task_state()
        touching = probe.wall_contact(state)
        out["contact"] |= touching
        out["before_entry"] |= touching and not probe.tip_in(state)
        if terminated or truncated:
            out["success"] = bool(info["is_success"])
            break
    out["backed_out"] = getattr(expert, probe.backed_out)
    return out


def replays(env: gym.Env, seed: int, actions: list[np.ndarray], states: list[np.ndarray]) -> bool:
    """Whether the actions alone, from ``reset(seed)``, give the same physics states bit for bit."""
    env.reset(seed=seed)
    for action, state in zip(actions, states, strict=True):
        env.step(action)
        if not np.array_equal(env.unwrapped.get_physics_state(), state):
            return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", choices=sorted(PROBES), default="lite6_peg_side")
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--clearance", type=float, default=None,
                        help="gap between peg and wall per side (m); default 1 mm side peg, 2 mm insertion")
    parser.add_argument("--sigma", type=float, default=None, help="estimate's error per axis (m); default = clearance")
    args = parser.parse_args()
    load_task_modules()
    clearance = args.clearance if args.clearance is not None else {"lite6_peg_side": 0.001}.get(args.task, 0.002)
    sigma = clearance if args.sigma is None else args.sigma
    env_id = get_task(args.task).env_id
    env = gym.make(env_id, obs_type="state", clearance_m=clearance)
    replay_env = gym.make(env_id, obs_type="state", clearance_m=clearance)
    rows = []
    for seed in range(args.seed, args.seed + args.n):
        run = episode(args.task, env, seed, sigma)
        kept = run["success"] and replays(replay_env, seed, run["actions"], run["states"])
        rows.append((kept, run["contact"], run["before_entry"], run["backed_out"], len(run["actions"])))
    kept, contact, before, backed, steps = (np.array(c) for c in zip(*rows))
    print(f"{args.task} clearance {clearance * 1e3:.2f} mm, estimate sigma {sigma * 1e3:.2f} mm, "
          f"{args.n} seeds from {args.seed}:")
    print(f"  peg-wall contact {contact.mean():.0%} of episodes ({before.mean():.0%} before the tip was in); "
          f"insertions backed out of: {backed.sum()} (in {np.mean(backed > 0):.0%} of episodes)")
    print(f"  verified yield {kept.mean():.0%}, mean length {steps.mean():.1f} steps")


if __name__ == "__main__":
    main()
