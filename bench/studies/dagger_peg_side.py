"""BC alone vs DAgger on the Lite6 side peg with the same number of labelled steps (the Lite6 state learner).

    python -m bench.studies.dagger_peg_side --episodes 10 --rounds 4 --eval 50

1. ``datagen dagger``: round 0 executes the expert (beta 1), later rounds the learner mixed with the
   expert (beta halves), every visited state labelled by the expert; the hook below retrains on the
   whole store after each round.
2. ``datagen run``: expert demos until BC has at least as many labelled steps as the DAgger store.
   Both with DART execution noise (``--noise``, default 0.005 rad): with clean demos the learner
   loses the peg a few millimetres off them (2/50 from 100 clean demos, 10/50 from 50 DART demos).
3. The same learner trained on each store, rolled out by ``datagen eval`` on the same unseen seeds.

The learner: ``bench.learners.lite6_grasp``'s action-chunk MLP (joints relative to the measured
ones, gripper snapped to open / close) from ``agent_pos`` + ``environment_state`` (peg and hole
poses, peg and hole sizes), trained on ``expert_action``. State, not the RGB-D images: a DAgger
round retrains the learner, and an image learner's training takes tens of minutes on a CPU.
Needs torch (``pip install -e '.[learn]'``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.learners import lite6_grasp
from bench.studies.dagger_peg_stage import CLI, grow_bc_store
from datagen.store import EpisodeStore

TASK = "lite6_peg_side"
LEARNER = {"relative": True, "hidden": 256, "epochs": 150}


def train_checkpoint(store: str | Path, checkpoint: str | Path) -> Path:
    """Fit the learner to every labelled step of ``store``; the checkpoint path."""
    lite6_grasp.train(str(store), str(checkpoint), **LEARNER)
    return Path(checkpoint)


def train_hook(store_path: str) -> Any:
    """``datagen dagger --train`` hook: retrain on the whole store, return the policy."""
    checkpoint = Path(store_path).with_name(Path(store_path).stem + "_round.pt")
    return lite6_grasp.load(str(train_checkpoint(store_path, checkpoint)))


def evaluate(store: Path, checkpoint: Path, n: int) -> dict:
    train_checkpoint(store, checkpoint)
    out = subprocess.run([*CLI, "eval", "-t", TASK, "--policy", "bench.learners.lite6_grasp:load", "--policy-arg",
                          f"checkpoint={json.dumps(str(checkpoint))}", "--n", str(n), "--json"],
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=10, help="rollouts per DAgger round")
    parser.add_argument("--rounds", type=int, default=4, help="rounds, round 0 being the expert's")
    parser.add_argument("--eval", type=int, default=50, help="unseen evaluation seeds")
    parser.add_argument("--noise", type=float, default=0.005,
                        help="DART execution noise on both stores' executed actions (clean labels kept)")
    parser.add_argument("--dir", type=Path, default=None)
    args = parser.parse_args()
    work = args.dir or Path(tempfile.mkdtemp(prefix="dagger-peg-side-"))
    work.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    hook = "bench.studies.dagger_peg_side:train_hook"
    subprocess.run([*CLI, "dagger", "-t", TASK, "--policy", "random", "--train", hook,
                    "--rounds", str(args.rounds), "--episodes", str(args.episodes), "--cameras", "none",
                    "--noise", str(args.noise),
                    "-o", str(work / "dagger.zarr"), "--overwrite"], check=True, capture_output=True)
    dagger_s = time.perf_counter() - start
    dagger_steps = EpisodeStore.open(work / "dagger.zarr").n_steps
    bc = grow_bc_store(TASK, work / "bc.zarr", dagger_steps, args.episodes, "--noise", str(args.noise))
    rows = {"BC": (work / "bc.zarr", bc.n_episodes, bc.n_steps),
            f"DAgger ({args.rounds - 1} rounds after BC)": (work / "dagger.zarr", args.rounds * args.episodes,
                                                           dagger_steps)}
    print(f"{'data':32s} {'episodes':>8s} {'labelled steps':>14s} {'success':>9s} {'95 % CI':>12s}")
    for name, (store, episodes, steps) in rows.items():
        s = evaluate(store, work / f"{store.stem}.pt", args.eval)
        low, high = s["success_ci95"]
        print(f"{name:32s} {episodes:8d} {steps:14d} {s['successes']:4d}/{s['n']:<4d} "
              f"{100 * low:5.1f}-{100 * high:5.1f} %", flush=True)
    print(f"({time.perf_counter() - start:.0f} s in all, DAgger rounds {dagger_s:.0f} s, data in {work})")


if __name__ == "__main__":
    main()
