"""mujoco-datagen's factory: task registry, rollout, verification, zarr store, workers, CLI."""

import envs  # noqa: F401  (headless GL default and gym registration before anything renders)
