"""ALOHA expert yield: expert rollout in env A, open-loop replay of its actions in a fresh env B.

An attempt is verified when the replay succeeds and its physics states equal the rollout's
bit for bit. Prints verified/attempted per task and mode, and the time per expert step split
into IK and the rest (physics + task readings).

    python bench/aloha_yield.py --n 50 --mode random [--task insertion|transfer_cube|both]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the ids)
from experts.aloha import AlohaInsertionExpert, AlohaTransferCubeExpert

TASKS = {
    "insertion": ("datagen/AlohaInsertion-v0", AlohaInsertionExpert),
    "transfer_cube": ("datagen/AlohaTransferCube-v0", AlohaTransferCubeExpert),
}


def rollout(env: gym.Env, expert, seed: int) -> tuple[np.ndarray, np.ndarray, bool, float, float]:
    """Expert episode: actions, physics states before each step, success, IK seconds, step seconds."""
    obs, _ = env.reset(seed=seed)
    expert.reset(env, seed)
    actions, states = [], []
    ik_before, step_s, done, info = expert.ik.solve_seconds, 0.0, False, {}
    while not done:
        states.append(env.unwrapped.get_physics_state())
        action = expert.act(obs)
        start = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(action)
        step_s += time.perf_counter() - start
        actions.append(action)
        done = terminated or truncated
    states.append(env.unwrapped.get_physics_state())
    return np.stack(actions), np.stack(states), bool(info["is_success"]), expert.ik.solve_seconds - ik_before, step_s


def replay(env: gym.Env, actions: np.ndarray, seed: int) -> tuple[np.ndarray, bool]:
    """Open-loop replay of recorded actions: physics states and success."""
    env.reset(seed=seed)
    states, info = [], {}
    for action in actions:
        states.append(env.unwrapped.get_physics_state())
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    states.append(env.unwrapped.get_physics_state())
    return np.stack(states), bool(info.get("is_success", False))


def measure(task: str, mode: str, n: int, base_seed: int) -> None:
    """Print the yield of ``n`` attempts of one task in one mode."""
    env_id, expert_cls = TASKS[task]
    make = lambda: gym.make(env_id, obs_type="environment_state_agent_pos", mode=mode)  # noqa: E731
    env_a, expert = make(), expert_cls()
    verified, rollout_ok, steps, ik_s, step_s, wall = 0, 0, 0, 0.0, 0.0, time.perf_counter()
    failures = []
    for seed in range(base_seed, base_seed + n):
        actions, states, success, ik, st = rollout(env_a, expert, seed)
        env_b = make()  # a fresh instance: nothing carried over but the seed and the actions
        replay_states, replay_success = replay(env_b, actions, seed)
        env_b.close()
        identical = replay_states.shape == states.shape and np.array_equal(replay_states, states)
        rollout_ok += success
        verified += success and replay_success and identical
        if not (success and replay_success and identical):
            failures.append((seed, success, replay_success, identical))
        steps, ik_s, step_s = steps + len(actions), ik_s + ik, step_s + st
    wall = time.perf_counter() - wall
    print(
        f"{task:14s} {mode:6s} verified {verified}/{n} ({100 * verified / n:.0f} %)  rollout success {rollout_ok}/{n}  "
        f"steps/episode {steps / n:.0f}  per expert step: IK {1e3 * ik_s / steps:.2f} ms, env.step (physics) "
        f"{1e3 * step_s / steps:.2f} ms  wall {wall:.0f} s"
    )
    if failures:
        print("  failed (seed, rollout success, replay success, states identical):", failures)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--mode", choices=["fixed", "random", "both"], default="random")
    parser.add_argument("--task", choices=[*TASKS, "both"], default="both")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    args = parser.parse_args()
    for task in TASKS if args.task == "both" else [args.task]:
        for mode in ["fixed", "random"] if args.mode == "both" else [args.mode]:
            measure(task, mode, args.n, args.seed)


if __name__ == "__main__":
    main()
