"""Read a ``datagen export --format hdf5`` folder with ACT's own utils (get_norm_stats, EpisodicDataset).

Run with a python that has torch, h5py and IPython (ACT's utils.py imports it), never ours:
    python tests/learners/act_norm_stats.py ACT_SRC DIR N_EPISODES CAMERA [CAMERA ...]
Prints JSON: the stats' shapes and one EpisodicDataset sample's shapes.
"""

from __future__ import annotations

import json
import sys


def main(act_src: str, root: str, n: int, cameras: list[str]) -> None:
    sys.path.insert(0, act_src)
    import numpy as np
    from utils import EpisodicDataset, get_norm_stats

    stats = get_norm_stats(root, n)
    image, qpos, action, is_pad = EpisodicDataset(list(range(n)), root, cameras, stats)[0]
    print(json.dumps({"stats": {k: list(np.shape(v)) for k, v in stats.items()},
                      "action_mean": np.asarray(stats["action_mean"]).tolist(),
                      "sample": {"image": list(image.shape), "qpos": list(qpos.shape), "action": list(action.shape),
                                 "is_pad": list(is_pad.shape)}}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:])
