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

import json
import subprocess
from pathlib import Path
from typing import Any

from bench.learners import lite6_grasp
from bench.studies.dagger_peg_stage import CLI, bc_vs_dagger, study_args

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
    noise = {"type": float, "default": 0.005, "help": "DART execution noise on both stores (clean labels kept)"}
    args = study_args(__doc__.split("\n")[0], 10, "dagger-peg-side-", noise=noise)
    bc_vs_dagger(TASK, "bench.studies.dagger_peg_side:train_hook", args.dir, args.rounds, args.episodes, args.eval,
                 evaluate, ("--noise", str(args.noise)))


if __name__ == "__main__":
    main()
