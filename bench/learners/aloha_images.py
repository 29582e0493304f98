"""ALOHA transfer-cube and insertion from camera images and joint angles (no object pose as input),
with action chunks.

The image learner of ``image_chunks`` (per-camera CNN -> soft-argmax keypoints, an auxiliary
object-position head, a chunk MLP) on the ALOHA layout: ``agent_pos`` is 14 values (per arm,
left first, 6 joints + gripper opening), the action 14 (per arm 6 joint targets, predicted relative
to the measured joints, + a gripper command in [0, 1]). The object positions from the store's
``observation.environment_state`` (transfer-cube: the cube's x, y, z; insertion: the peg's and the
socket's) are a **training-only** target of the auxiliary head, never an input. Trained on DART
data (``--noise 0.02``: what made the state learner work, README), evaluated only with ``datagen
eval`` on unseen seeds::

    datagen run --task transfer_cube --n 50 --noise 0.02 --cameras top \\
        --image-size 120x160 --out data/tcimg/tc50.zarr
    python -m bench.learners.aloha_images train --task transfer_cube --data data/tcimg/tc50.zarr \\
        --cameras top --out data/tcimg/top.pt --steps 12000 --time-budget 1800 --agent-steps 1 \\
        --detach-pose --pose-images-only --aux-weight 3 --shift 1
    datagen eval --task transfer_cube --policy bench.learners.aloha_images:load \\
        --policy-arg checkpoint=data/tcimg/top.pt --obs-type pixels_agent_pos --cameras top \\
        --image-size 120x160 --n 50 --workers 2 --json
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.learners import image_chunks as core

ARM_JOINTS = (*range(0, 6), *range(7, 13))  # agent_pos and action dims of the arm joints
GRIPPERS = [6, 13]


def cube_position(env_state: np.ndarray) -> np.ndarray:
    """(N, 7) cube position + quaternion -> (N, 3) position: the grasp needs where, not how it is turned."""
    return env_state[:, :3].astype(np.float32)


def peg_and_socket_positions(env_state: np.ndarray) -> np.ndarray:
    """(N, 14) peg pose + socket pose (position + quaternion each) -> (N, 6) their positions."""
    return np.concatenate([env_state[:, 0:3], env_state[:, 7:10]], 1).astype(np.float32)


@dataclass(frozen=True)
class AlohaLayout(core.Layout):
    """ALOHA's 14-D agent_pos and action; grippers are commands in [0, 1]."""

    def command(self, action: np.ndarray) -> np.ndarray:
        action[GRIPPERS] = np.clip(action[GRIPPERS], 0.0, 1.0)
        return action


LAYOUTS = {
    "transfer_cube": AlohaLayout(("top",), 14, ARM_JOINTS, cube_position, 3),
    "insertion": AlohaLayout(("top",), 14, ARM_JOINTS, peg_and_socket_positions, 6),
}


def load(checkpoint: str, n_action_steps: int | None = None, threads: int = 1) -> core.ImageChunkPolicy:
    """Policy factory for ``datagen eval --policy bench.learners.aloha_images:load`` (either task: they
    act alike; the checkpoint holds the size of its pose target)."""
    return core.ImageChunkPolicy(checkpoint, LAYOUTS["transfer_cube"], n_action_steps, threads)


def main(argv: list[str] | None = None) -> None:
    """``train --task transfer_cube|insertion ...``: the task picks the training-only pose target."""
    core.main(argv, LAYOUTS, __doc__)


if __name__ == "__main__":
    main()
