"""Load a PushT ``datagen export --format diffusion-policy`` zarr with Diffusion Policy's own dataset classes.

Run with a python that has zarr 2.x, numcodecs, torch and numba (never ours), pointing at a checkout
of real-stanford/diffusion_policy (its dataset modules are imported from there, not copied):
    /tmp/dp-venv/bin/python tests/learners/dp_pusht_datasets.py DP_SRC OUT.zarr
Builds ``PushTImageDataset`` and ``PushTLowdimDataset`` exactly as DP's configs do (horizon 16,
pad_before 1, pad_after 7), takes one sample and the normalizer of each, and prints JSON facts.
"""

from __future__ import annotations

import json
import sys


def main(dp_src: str, path: str) -> None:
    sys.path.insert(0, dp_src)
    from diffusion_policy.dataset.pusht_dataset import PushTLowdimDataset
    from diffusion_policy.dataset.pusht_image_dataset import PushTImageDataset

    image = PushTImageDataset(path, horizon=16, pad_before=1, pad_after=7, val_ratio=0.0)
    lowdim = PushTLowdimDataset(path, horizon=16, pad_before=1, pad_after=7, val_ratio=0.0)
    image_sample, lowdim_sample = image[0], lowdim[0]
    print(json.dumps({
        "image_len": len(image), "lowdim_len": len(lowdim),
        "image_obs_shapes": {k: list(v.shape) for k, v in image_sample["obs"].items()},
        "image_action_shape": list(image_sample["action"].shape),
        "image_agent_pos_0": [float(v) for v in image_sample["obs"]["agent_pos"][1]],
        "lowdim_obs_shape": list(lowdim_sample["obs"].shape),
        "image_normalizer": sorted(image.get_normalizer().params_dict.keys()),
        "lowdim_normalizer": sorted(lowdim.get_normalizer().params_dict.keys()),
    }))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
