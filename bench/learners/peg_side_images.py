"""Lite6 side peg from the ``hand`` + ``base`` RGB-D cameras (128x128) and joint angles, with action chunks.

The image learner of ``image_chunks`` on the Lite6 layout with depth: each camera's depth image
(metres, quantised to 1/255 m up to 1 m; 0 where the sensor gives none) is a 4th input channel
beside RGB. Inputs: the latest ``hand`` and ``base`` RGB-D frames and the last two ``agent_pos``
(6 joints + gripper one-hot); no peg or hole pose. The training-only pose target is the peg's and
the hole's position and yaw (x, y, z, sin yaw, cos yaw each) from the store's
``observation.environment_state``. Actions: 6 joint targets relative to the measured joints + the
gripper command snapped to open -1 / close +1::

    datagen run --task lite6_peg_side --n 50 --noise 0.005 --cameras hand,base --depth \\
        --image-size 128x128 --out data/peg_side_rgbd50.zarr
    python -m bench.learners.peg_side_images train --data data/peg_side_rgbd50.zarr \\
        --out data/peg_side_rgbd.pt --steps 8000 --time-budget 1800
    datagen eval --task lite6_peg_side --policy bench.learners.peg_side_images:load \\
        --policy-arg checkpoint=data/peg_side_rgbd.pt --obs-type pixels_depth_agent_pos \\
        --cameras hand,base --image-size 128x128 --n 50 --json
"""

from __future__ import annotations

import numpy as np

from bench.learners import image_chunks as core
from bench.learners.lite6_grasp_images import N_JOINTS, Lite6Layout

PEG, HOLE = slice(0, 7), slice(7, 14)  # environment_state: peg pose, hole frame pose (position + wxyz)


def position_and_yaw(pose: np.ndarray) -> np.ndarray:
    """(N, 7) position + quaternion wxyz -> (N, 5) x, y, z, sin yaw, cos yaw (yaw about the vertical)."""
    q = pose[:, 3:7]
    yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    return np.concatenate([pose[:, :3], np.sin(yaw)[:, None], np.cos(yaw)[:, None]], 1)


def peg_and_hole(env_state: np.ndarray) -> np.ndarray:
    """(N, 17) side-peg environment state -> (N, 10) the peg's and the hole's position and yaw."""
    return np.concatenate([position_and_yaw(env_state[:, PEG]), position_and_yaw(env_state[:, HOLE])],
                          1).astype(np.float32)


PEG_SIDE = Lite6Layout(("hand", "base"), 9, tuple(range(N_JOINTS)), peg_and_hole, 10, depth=True)


def load(checkpoint: str, n_action_steps: int | None = None, threads: int = 1) -> core.ImageChunkPolicy:
    """Policy factory for ``datagen eval --policy bench.learners.peg_side_images:load``."""
    return core.ImageChunkPolicy(checkpoint, PEG_SIDE, n_action_steps, threads)


def main(argv: list[str] | None = None) -> None:
    core.main(argv, {"lite6_peg_side": PEG_SIDE}, __doc__)


if __name__ == "__main__":
    main()
