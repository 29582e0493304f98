"""Load a ``datagen export --format diffusion-policy`` zarr with Diffusion Policy's own ReplayBuffer.

Run with a python that has zarr 2.x + numcodecs (never ours), pointing at a checkout of
real-stanford/diffusion_policy (its replay_buffer.py is imported from there, not copied):
    /tmp/dp-venv/bin/python tests/learners/dp_replay_buffer.py DP_SRC OUT.zarr LOADED.npz KEY [KEY ...]
Saves what ``ReplayBuffer.copy_from_path(OUT.zarr, keys=KEYS)`` returned (every key, episode_ends)
to LOADED.npz for the caller to compare with the source store, and prints JSON facts.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def main(dp_src: str, path: str, out: str, keys: list[str]) -> None:
    sys.path.insert(0, dp_src)
    import zarr
    from diffusion_policy.common.replay_buffer import ReplayBuffer

    buffer = ReplayBuffer.copy_from_path(path, keys=keys)  # into memory, as PushTImageDataset does
    opened = ReplayBuffer.create_from_path(path, mode="r")  # on disk, as the robomimic datasets do
    arrays = {key: np.asarray(buffer[key]) for key in keys}
    np.savez(out, episode_ends=np.asarray(buffer.episode_ends[:]), **arrays)
    first = buffer.get_episode(0)
    print(json.dumps({
        "zarr": zarr.__version__, "n_episodes": int(buffer.n_episodes), "n_steps": int(buffer.n_steps),
        "episode_lengths": [int(v) for v in buffer.episode_lengths],
        "keys": sorted(buffer.keys()), "on_disk_keys": sorted(opened.keys()),
        "episode_0_shapes": {k: list(v.shape) for k, v in first.items()},
    }))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:])
