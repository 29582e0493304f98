"""Load a ``datagen export --format lerobot`` folder with LeRobot's own LeRobotDataset; print JSON.

Run with the python of a venv that has lerobot (never ours):
    HF_HUB_OFFLINE=1 /tmp/lerobot-venv/bin/python tests/learners/lerobot_load.py DIR REF.npz
REF.npz (written by tests/test_export.py from the store): ``state``, ``action``, ``episode_ends``,
``fps``, ``frame_rows`` and ``frames_<cam>`` (the stored frames at those rows).
"""

from __future__ import annotations

import json
import sys

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset


def main(root: str, ref_path: str) -> None:
    ref = np.load(ref_path)
    fps = int(ref["fps"])
    ds = LeRobotDataset("local/x", root=root, video_backend="pyav")
    out = {"lerobot_len": len(ds), "lerobot_episodes": ds.num_episodes, "lerobot_fps": ds.fps,
           "camera_keys": list(ds.meta.camera_keys), "stats_keys": sorted(ds.meta.stats)}
    columns = ds.hf_dataset.with_format("numpy")
    out["state_equal"] = bool(np.array_equal(np.stack(columns["observation.state"]), ref["state"]))
    out["action_equal"] = bool(np.array_equal(np.stack(columns["action"]), ref["action"]))
    psnr = {}
    for cam in ds.meta.camera_keys:
        stored = ref[f"frames_{cam.split('.')[-1]}"].astype(np.float64)
        decoded = np.stack([ds[int(i)][cam].numpy().transpose(1, 2, 0) for i in ref["frame_rows"]]) * 255.0
        mse = ((decoded - stored) ** 2).reshape(len(stored), -1).mean(axis=1)
        per_frame = 10 * np.log10(255.0**2 / np.maximum(mse, 1e-10))
        psnr[cam] = {"mean_db": float(10 * np.log10(255.0**2 / max(mse.mean(), 1e-10))),
                     "min_frame_db": float(per_frame.min()),
                     "mean_abs_error": float(np.abs(decoded - stored).mean() / 255.0)}
    out["psnr"] = psnr
    # A chunked-action query: 10 future actions from 3 steps before the end of episode 0, padded past it.
    chunked = LeRobotDataset("local/x", root=root, video_backend="pyav",
                             delta_timestamps={"action": [i / fps for i in range(10)]})
    end0 = int(ref["episode_ends"][0])
    item = chunked[end0 - 3]
    actions, pad = item["action"].numpy(), item["action_is_pad"].numpy()
    expected = ref["action"][np.minimum(np.arange(end0 - 3, end0 + 7), end0 - 1)]
    out["delta_action_shape"] = list(actions.shape)
    out["delta_action_equal"] = bool(np.array_equal(actions, expected))
    out["delta_pad"] = pad.astype(int).tolist()
    out["task"] = item["task"]
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
