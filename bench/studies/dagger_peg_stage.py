"""BC alone vs DAgger on the peg stage with the same number of labelled samples (a small state MLP).

    python -m bench.studies.dagger_peg_stage --episodes 5 --rounds 4 --eval 50

1. ``datagen dagger``: round 0 executes the expert (beta 1), later rounds the learner mixed with the
   expert (beta halves), every visited state labelled by the expert; the hook below retrains on the
   whole store after each round.
2. ``datagen run``: expert demos until BC has at least as many labelled steps as the DAgger store.
3. The same learner trained on each store, rolled out by ``datagen eval`` on the same 50 unseen seeds.

The learner: an MLP (2 x 128, ReLU) from ``agent_pos`` + ``environment_state`` (stage and hole
positions, normalised) to three 3-class heads, one per axis, trained on ``expert_action``.
Needs torch (``pip install -e '.[learn]'``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from datagen.store import EpisodeStore

HIDDEN = 128
EPOCHS = 400
LEARNING_RATE = 3e-3
BATCH = 256
CLI = [sys.executable, "-m", "datagen"]
HERE = Path(__file__).resolve()


class AxisClassifier(nn.Module):
    """Observation -> logits of the three per-axis move classes, (B, 3, 3)."""

    def __init__(self, mean: np.ndarray, std: np.ndarray) -> None:
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))
        self.net = nn.Sequential(nn.Linear(len(mean), HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, HIDDEN), nn.ReLU(),
                                 nn.Linear(HIDDEN, 9))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net((x - self.mean) / self.std).view(-1, 3, 3)


def load_samples(store_path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(observations, expert labels) of every committed step."""
    store = EpisodeStore.open(Path(store_path))
    rows = slice(0, store.n_steps)
    obs = np.concatenate([store.array("observation.state")[rows], store.array("observation.environment_state")[rows]],
                         axis=1)
    return obs.astype(np.float32), store.array("expert_action")[rows].astype(np.int64)


def train(store_path: str | Path, seed: int = 0) -> AxisClassifier:
    """Fit the classifier to every labelled step of a store (deterministic for a seed)."""
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    obs, labels = load_samples(store_path)
    model = AxisClassifier(obs.mean(0), obs.std(0) + 1e-6)
    optimiser = torch.optim.Adam(model.parameters(), lr=LEARNING_RATE)
    x, y = torch.as_tensor(obs), torch.as_tensor(labels)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(EPOCHS):
        for batch in torch.randperm(len(x), generator=generator).split(BATCH):
            loss = nn.functional.cross_entropy(model(x[batch]).reshape(-1, 3), y[batch].reshape(-1))
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return model.eval()


class MLPPolicy:
    """``datagen eval`` policy: per-axis argmax of the classifier."""

    def __init__(self, model: AxisClassifier) -> None:
        self.model = model

    def reset(self, env, seed=None) -> None:
        pass

    @torch.no_grad()
    def act(self, obs) -> np.ndarray:
        x = torch.as_tensor(np.concatenate([obs["agent_pos"], obs["environment_state"]])[None], dtype=torch.float32)
        return self.model(x).argmax(-1)[0].numpy().astype(np.int64)


def train_hook(store_path: str) -> MLPPolicy:
    """``datagen dagger --train`` hook: retrain on the whole store."""
    return MLPPolicy(train(store_path))


def load(checkpoint: str) -> MLPPolicy:
    """``datagen eval --policy`` factory: a saved classifier."""
    state = torch.load(checkpoint)
    model = AxisClassifier(state["mean"].numpy(), state["std"].numpy())
    model.load_state_dict(state)
    return MLPPolicy(model.eval())


def grow_bc_store(task: str, out: Path, labelled_steps: int, first_n: int, *run_args: str) -> EpisodeStore:
    """Expert demos (``datagen run``) into ``out`` until it holds at least ``labelled_steps`` steps:
    behaviour cloning's data with DAgger's labelling budget."""
    n = first_n
    while True:
        subprocess.run([*CLI, "run", "-t", task, "--n", str(n), "--cameras", "none", "-o", str(out), "--resume",
                        *run_args], check=True, capture_output=True)
        store = EpisodeStore.open(out)
        if store.n_steps >= labelled_steps:
            return store
        n += max(1, int(np.ceil((labelled_steps - store.n_steps) / store.episode_lengths().mean())))


def evaluate(store: Path, checkpoint: Path, n: int) -> dict:
    torch.save(train(store).state_dict(), checkpoint)
    out = subprocess.run([*CLI, "eval", "-t", "peg_stage", "--policy", f"{HERE}:load", "--policy-arg",
                          f"checkpoint={json.dumps(str(checkpoint))}", "--n", str(n), "--json"],
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def bc_vs_dagger(task: str, hook: str, work: Path, rounds: int, episodes: int, n_eval: int,
                 evaluate: Callable[[Path, Path, int], dict], run_args: Sequence[str] = ()) -> None:
    """``datagen dagger`` with the training ``hook`` into ``work``, a BC store grown to the same number of
    labelled steps, both evaluated by ``evaluate(store, checkpoint, n_eval)``; prints the table.
    ``run_args``: env options both stores are made with (e.g. ``--noise``)."""
    start = time.perf_counter()
    subprocess.run([*CLI, "dagger", "-t", task, "--policy", "random", "--train", hook, "--rounds", str(rounds),
                    "--episodes", str(episodes), "--cameras", "none", "-o", str(work / "dagger.zarr"), "--overwrite",
                    *run_args], check=True, capture_output=True)
    dagger_s = time.perf_counter() - start
    dagger_steps = EpisodeStore.open(work / "dagger.zarr").n_steps
    bc = grow_bc_store(task, work / "bc.zarr", dagger_steps, episodes, *run_args)
    rows = {"BC": (work / "bc.zarr", bc.n_episodes, bc.n_steps),
            f"DAgger ({rounds - 1} rounds after BC)": (work / "dagger.zarr", rounds * episodes, dagger_steps)}
    print(f"{'data':32s} {'episodes':>8s} {'labelled steps':>14s} {'success':>9s} {'95 % CI':>12s}")
    for name, (store, n_episodes, steps) in rows.items():
        s = evaluate(store, work / f"{store.stem}.pt", n_eval)
        low, high = s["success_ci95"]
        print(f"{name:32s} {n_episodes:8d} {steps:14d} {s['successes']:4d}/{s['n']:<4d} "
              f"{100 * low:5.1f}-{100 * high:5.1f} %", flush=True)
    print(f"({time.perf_counter() - start:.0f} s in all, DAgger rounds {dagger_s:.0f} s, data in {work})")


def study_args(description: str, episodes: int, prefix: str, **extra: dict) -> argparse.Namespace:
    """The studies' command line: rollouts per round, rounds, evaluation seeds, work folder (+ ``extra``)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--episodes", type=int, default=episodes, help="rollouts per DAgger round")
    parser.add_argument("--rounds", type=int, default=4, help="rounds, round 0 being the expert's")
    parser.add_argument("--eval", type=int, default=50, help="unseen evaluation seeds")
    parser.add_argument("--dir", type=Path, default=None)
    for name, options in extra.items():
        parser.add_argument(f"--{name}", **options)
    args = parser.parse_args()
    args.dir = args.dir or Path(tempfile.mkdtemp(prefix=prefix))
    args.dir.mkdir(parents=True, exist_ok=True)
    return args


def main() -> None:
    args = study_args(__doc__.split("\n")[0], 5, "dagger-peg-")
    bc_vs_dagger("peg_stage", f"{HERE}:train_hook", args.dir, args.rounds, args.episodes, args.eval, evaluate)


if __name__ == "__main__":
    main()
