"""Lite6 expert yield: expert rollout in env A, open-loop replay of its actions in a fresh env B.

Uses the factory's own rollout / replay / state comparison (datagen.rollout). An attempt is
verified when the rollout and the replay both succeed and the replay's physics states equal the
rollout's bit for bit. Prints verified/attempted, time per episode, and the time per expert step
split into IK and the rest (physics + task readings).

    python bench/lite6_yield.py --task lift --mode random --n 50   # --task grasp|lift|both, --mode fixed|random|both
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

import envs  # noqa: F401  (registers the ids)
from datagen.rollout import compare_states, replay_actions, run_expert
from experts.lite6 import Lite6Expert

TASKS = {"grasp": "datagen/Lite6Grasp-v0", "lift": "datagen/Lite6Lift-v0"}


def measure(task: str, mode: str, n: int, base_seed: int, render: bool = False) -> float:
    """Print and return the verified yield of ``n`` attempts of one task in one mode."""
    def make(cameras: tuple[str, ...] = ()) -> gym.Env:
        return gym.make(TASKS[task], obs_type="environment_state_agent_pos", mode=mode, camera_names=cameras)

    env_a, expert = make(), Lite6Expert()
    verified, rollout_ok, steps, ik_s, rollout_s, replay_s = 0, 0, 0, 0.0, 0.0, 0.0
    failures = []
    for seed in range(base_seed, base_seed + n):
        start = time.perf_counter()
        ik_before = expert.ik.solve_seconds if expert.ik is not None else 0.0
        rollout = run_expert(env_a, expert, seed)
        rollout_s += time.perf_counter() - start
        ik_s += expert.ik.solve_seconds - ik_before
        start = time.perf_counter()
        # A fresh instance: nothing carried over but the seed and the actions. Rendering (as the
        # factory's replay does) never changes the physics, so it is off unless --render.
        env_b = make(("side", "wrist") if render else ())
        replay = replay_actions(env_b, seed, rollout.actions)
        env_b.close()
        replay_s += time.perf_counter() - start
        mismatch = compare_states(rollout.physics_states, replay.physics_states)
        ok = rollout.success and replay.success and mismatch is None
        rollout_ok += rollout.success
        verified += ok
        steps += len(rollout.actions)
        if not ok:
            failures.append((seed, rollout.success, replay.success, mismatch or "identical"))
    print(
        f"lite6 {task:5s} {mode:6s} verified {verified}/{n} ({100 * verified / n:.0f} %)  "
        f"rollout success {rollout_ok}/{n}  steps/episode {steps / n:.0f}  "
        f"per episode: rollout {rollout_s / n:.2f} s, replay {replay_s / n:.2f} s  "
        f"per expert step: IK {1e3 * ik_s / steps:.2f} ms, "
        f"rest (physics, readings) {1e3 * (rollout_s - ik_s) / steps:.2f} ms"
    )
    if failures:
        print("  failed (seed, rollout success, replay success, states):", failures)
    return verified / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=[*TASKS, "both"], default="both")
    parser.add_argument("--mode", choices=["fixed", "random", "both"], default="both")
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--render", action="store_true", help="render side + wrist in the replay, as the factory")
    args = parser.parse_args()
    for task in TASKS if args.task == "both" else [args.task]:
        for mode in ["fixed", "random"] if args.mode == "both" else [args.mode]:
            measure(task, mode, args.n, args.seed, args.render)


if __name__ == "__main__":
    main()
