"""Lite6 grasp (random cube) from ``side`` + ``wrist`` images and joint angles, with action chunks.

The image learner of ``image_chunks`` on the Lite6 layout: the last two ``agent_pos`` (6 joint
angles + gripper one-hot, 9 each), the latest ``side`` and ``wrist`` frames; actions are 6 joint
targets relative to the latest measured joints + the gripper command, snapped to the expert's open
-1 / close +1. The training-only pose target is the cube's x, y, z, sin 4 yaw, cos 4 yaw::

    datagen run --task lite6_grasp --n 200 --cameras side,wrist --image-size 96x128 --workers 2 \\
        --out data/l6img/l6_sw96.zarr
    python -m bench.learners.lite6_grasp_images train --data data/l6img/l6_sw96.zarr \\
        --out data/l6img/sw.pt --steps 6000 --time-budget 1200
    datagen eval --task lite6_grasp --policy bench.learners.lite6_grasp_images:load \\
        --policy-arg checkpoint=data/l6img/sw.pt --obs-type pixels_agent_pos --cameras side,wrist \\
        --image-size 96x128 --n 50 --workers 2 --json
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.learners import image_chunks as core

N_JOINTS = 6


def cube_pose_target(env_state: np.ndarray) -> np.ndarray:
    """(N, 7) cube position + quaternion wxyz -> (N, 5) x, y, z, sin 4 yaw, cos 4 yaw.

    The cube only turns about z on the table and a face grasp is symmetric every 90 deg, so
    4 x yaw is what the grasp needs (and what the state learner's yaw features use)."""
    q = env_state[:, 3:7]
    yaw = 2.0 * np.arctan2(q[:, 3], q[:, 0])
    return np.concatenate([env_state[:, :3], np.sin(4 * yaw)[:, None], np.cos(4 * yaw)[:, None]], 1).astype(np.float32)


@dataclass(frozen=True)
class Lite6Layout(core.Layout):
    """The Lite6's agent_pos (6 joints + gripper one-hot) and action (6 joints + a gripper command)."""

    def describe_error(self, err: np.ndarray) -> str:
        if self.pose_dim == 5:
            return f"cube xy error {1000 * err[:, :2].mean():.1f} mm, sin/cos 4yaw error {err[:, 3:].mean():.3f}"
        return super().describe_error(err)

    def command(self, action: np.ndarray) -> np.ndarray:
        """The Lite6 gripper is open -1 / close +1: snap it."""
        action[N_JOINTS] = 1.0 if action[N_JOINTS] > 0.0 else -1.0
        return action


LITE6 = Lite6Layout(("side", "wrist"), 9, tuple(range(N_JOINTS)), cube_pose_target, 5)


def load(checkpoint: str, n_action_steps: int | None = None, threads: int = 1) -> core.ImageChunkPolicy:
    """Policy factory for ``datagen eval --policy bench.learners.lite6_grasp_images:load``."""
    return core.ImageChunkPolicy(checkpoint, LITE6, n_action_steps, threads)


def main(argv: list[str] | None = None) -> None:
    core.main(argv, {"lite6_grasp": LITE6}, __doc__)


if __name__ == "__main__":
    main()
