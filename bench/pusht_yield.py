"""PushT expert yield: closed-loop rollout, then open-loop replay in a fresh env must match exactly.

    python bench/pusht_yield.py --n 200 [--noise 0.0] [--mode random] [--seed 0]

Per seed: env A (``environment_state_agent_pos``) runs the expert and records actions and physics
states; env B (``--replay-obs``, pixels by default, as the factory stores) replays the actions from
the same seed. An attempt is verified when B succeeds and every physics state is bit-identical.
Prints verified/attempted, steps to success (median, p90, max) and seconds per episode.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers datagen/PushT-v0)
from experts.pusht import PushTExpert

ENV_ID = "datagen/PushT-v0"


def rollout(env: gym.Env, expert: PushTExpert, seed: int) -> tuple[list[np.ndarray], list[np.ndarray], bool]:
    """Run the expert from ``reset(seed)``; (actions, physics states after each step, success)."""
    obs, _ = env.reset(seed=seed)
    expert.reset(env, seed)
    actions, states, success = [], [], False
    for _ in range(env.spec.max_episode_steps):
        action = expert.act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        actions.append(action)
        states.append(env.unwrapped.get_physics_state())
        success = bool(info["is_success"])
        if terminated or truncated:
            break
    return actions, states, success


def replay(env: gym.Env, seed: int, actions: list[np.ndarray], states: list[np.ndarray]) -> tuple[bool, bool]:
    """Replay ``actions`` open loop from ``reset(seed)``; (success, states identical)."""
    env.reset(seed=seed)
    identical, success = True, False
    for action, state in zip(actions, states):
        _, _, _, _, info = env.step(action)
        identical &= bool(np.array_equal(env.unwrapped.get_physics_state(), state))
        success = bool(info["is_success"])
    return success, identical


def main() -> None:
    """Measure and print the yield."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200, help="number of seeds (attempts)")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--noise", type=float, default=0.0, help="expert score noise (log-normal sigma)")
    parser.add_argument("--mode", choices=("random", "fixed"), default="random")
    parser.add_argument("--replay-obs", default="pixels_agent_pos", help="obs_type of the replay env")
    args = parser.parse_args()

    expert = PushTExpert(noise=args.noise)
    steps, failures, episode_s, step_s = [], [], [], []
    for seed in range(args.seed, args.seed + args.n):
        env_a = gym.make(ENV_ID, obs_type="environment_state_agent_pos", mode=args.mode)
        env_b = gym.make(ENV_ID, obs_type=args.replay_obs, mode=args.mode)
        start = time.perf_counter()
        actions, states, success = rollout(env_a, expert, seed)
        episode_s.append(time.perf_counter() - start)
        step_s.append(episode_s[-1] / len(actions))
        replay_success, identical = replay(env_b, seed, actions, states)
        env_a.close()
        env_b.close()
        if success and replay_success and identical:
            steps.append(len(actions))
        else:
            failures.append((seed, success, replay_success, identical, len(actions)))
    n_ok = len(steps)
    print(f"PushT expert yield ({args.mode}, noise {args.noise}): {n_ok}/{args.n} verified = {n_ok / args.n:.1%}")
    if steps:
        print(f"steps to success: median {np.median(steps):.0f}, mean {np.mean(steps):.1f}, "
              f"p90 {np.percentile(steps, 90):.0f}, max {max(steps)}")
    print(f"rollout time per episode: mean {np.mean(episode_s):.3f} s "
          f"({1e3 * np.mean(step_s):.2f} ms per step, expert + physics, no rendering)")
    for seed, success, replay_success, identical, length in failures:
        print(f"  failed seed {seed}: rollout success {success}, replay success {replay_success}, "
              f"states identical {identical}, {length} steps")


if __name__ == "__main__":
    main()
