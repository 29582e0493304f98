"""``datagen export``: ACT-style ``episode_<k>.hdf5`` files from a store."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from datagen.errors import ConfigError, MissingExtraError
from datagen.store.format import EpisodeStore, image_key

FORMATS = ("hdf5",)


def export_hdf5(store_path: Path, out_dir: Path, on_episode: Callable[[int], None] | None = None) -> int:
    """Write one ACT-layout file per episode; returns the number written.

    Layout (as ACT's ``record_sim_episodes.py``): ``/observations/qpos``, ``/observations/qvel``,
    ``/observations/images/<cam>``, ``/action``; root attrs ``sim=True``. ``qpos`` is
    ``observation.state``; ``qvel`` is its finite difference times fps (ACT reads but never
    trains on it)."""
    try:
        import h5py
    except ImportError:
        raise MissingExtraError("datagen export --format hdf5", "h5py", "export") from None

    store = EpisodeStore.open(store_path)
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.glob("episode_*.hdf5")):
        raise ConfigError(f"{out_dir} already holds episode_*.hdf5 files; choose an empty folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create {out_dir}: {exc.strerror or exc}") from None
    fps = float(store.attrs.get("fps", 1))
    cameras = store.cameras()
    for index in range(store.n_episodes):
        episode = store.get_episode(index, ["observation.state", "action"] +
                                    [image_key(c) for c in cameras])
        qpos = episode["observation.state"]
        qvel = np.diff(qpos, axis=0, prepend=qpos[:1]) * fps
        with h5py.File(out_dir / f"episode_{index}.hdf5", "w") as f:
            f.attrs["sim"] = True
            f.attrs["task"] = store.attrs.get("task", "")
            obs = f.create_group("observations")
            obs.create_dataset("qpos", data=qpos)
            obs.create_dataset("qvel", data=qvel.astype(np.float32))
            images = obs.create_group("images")
            for cam in cameras:
                frames = episode[image_key(cam)]
                images.create_dataset(cam, data=frames, chunks=(1, *frames.shape[1:]), compression="gzip",
                                      compression_opts=1)
            f.create_dataset("action", data=episode["action"].astype(np.float32))
        if on_episode is not None:
            on_episode(index)
    return store.n_episodes
