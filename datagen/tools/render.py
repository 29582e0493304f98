"""``datagen render``: new camera streams from stored physics states, without re-simulating."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from datagen.errors import ConfigError
from datagen.pipeline.config import env_from_store
from datagen.pipeline.rollout import FrameRecorder
from datagen.store.format import EpisodeStore, depth_key, image_key, is_frame_key


def render_store(
    source: Path,
    out: Path,
    cameras: tuple[str, ...],
    image_size: tuple[int, int] | None = None,
    depth: bool = False,
    overwrite: bool = False,
    on_episode: Callable[[int], None] | None = None,
) -> EpisodeStore:
    """Copy ``source`` to ``out`` with its images replaced by renders of ``cameras``.

    Each frame comes from ``set_physics_state`` on the stored state (forward kinematics only),
    so the trajectories, actions and rewards are exactly those of the source."""
    src = EpisodeStore.open(source)
    if Path(out).resolve() == Path(source).resolve():
        raise ConfigError("--out must differ from the source store (the source is never modified)")
    attrs = src.attrs
    env = env_from_store(attrs, cameras, image_size)
    base = env.unwrapped
    env_kwargs = dict(attrs["env_kwargs"])
    if image_size is not None:
        env_kwargs["image_size"] = list(image_size)
    new_attrs = {k: v for k, v in attrs.items() if k != "schema"}
    new_attrs.update(cameras=list(cameras), depth=depth, env_kwargs=env_kwargs, image_size=list(base.image_size),
                     rendered_from=str(source))
    dst = EpisodeStore.create(Path(out), new_attrs, zarr_format=src.zarr_format, overwrite=overwrite)
    kept = [k for k in src.data_keys() if not is_frame_key(k)]
    try:
        for index in range(src.n_episodes):
            data = src.get_episode(index, kept)
            env.reset(seed=int(src.episode_meta("seed")[index]))  # the episode's randomised appearance, if any
            frames = FrameRecorder(base, len(data["physics_state"]), depth)
            for t, state in enumerate(data["physics_state"]):
                base.set_physics_state(state)
                frames.capture(t)
            data.update({image_key(c): f for c, f in frames.images.items()})
            data.update({depth_key(c): f for c, f in frames.depth.items()})
            meta = {field: src.episode_meta(field)[index] for field in ("seed", "success", "return", "attempt")}
            dst.add_episode(data, meta)
            if on_episode is not None:
                on_episode(index)
    finally:
        env.close()
    return dst
