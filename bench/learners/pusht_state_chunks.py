"""PushT from state with action chunking: MLP over 2 observation steps -> 16 future xy targets.

Inputs: ``observation.state`` (agent xy) + ``observation.environment_state`` (the T's 8
keypoints, 16 numbers) per frame, the same as ``datagen eval --obs-type
environment_state_agent_pos`` gives (``agent_pos``, ``environment_state``).

    python bench/learners/pusht_state_chunks.py train --data data/pusht.zarr --out data/pusht_chunks.pt
    datagen eval --task pusht --policy bench/learners/pusht_state_chunks.py:load \\
        --policy-arg checkpoint=data/pusht_chunks.pt --n 50 --json
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from state_chunks import ChunkPolicy, Config, cli, train as train_core  # noqa: E402


class PushTChunkPolicy(ChunkPolicy):
    def _postprocess(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, 0.0, 512.0).astype(np.float32)


def load(checkpoint: str, n_action_steps: int | None = None, ensemble: float | None = None) -> PushTChunkPolicy:
    """Policy factory for ``datagen eval --policy bench/learners/pusht_state_chunks.py:load``."""
    return PushTChunkPolicy(checkpoint, n_action_steps=n_action_steps, ensemble=ensemble)


def train(data: str, out: str, **overrides) -> dict:
    """Train the PushT chunk MLP on a ``datagen run --task pusht`` store."""
    cfg = Config(rel_dims=2, **overrides)
    return train_core(data, out, cfg)


def main(argv: list[str] | None = None) -> None:
    cli(argv, train, __doc__, "data/pusht.zarr", "data/pusht_chunks.pt")


if __name__ == "__main__":
    main()
