"""Diffusion Policy's ReplayBuffer layout: a zarr v2 store ``ReplayBuffer.copy_from_path`` reads.

    OUT.zarr/.zgroup, .zattrs       attrs: the source store's task, env_id, fps, ... and ``keys`` (ours -> DP's)
    OUT.zarr/data/<key>             (T, ...) episodes back to back
    OUT.zarr/meta/episode_ends      (N,) int64 exclusive cumulative ends

DP's policies put observation keys into a ``torch.nn.ModuleDict`` (a dot raises ``KeyError``), and
its dataset classes hard-code names, so keys are renamed: ``action``, ``state``
(``observation.state``), ``environment_state``, ``expert_action``, ``reward``; frames are ``img``
when there is one camera (``PushTImageDataset``) and ``<cam>_image`` otherwise (the robomimic
image datasets' convention), depth ``<cam>_depth``.

PushT follows DP's own PushT data: ``state`` is the 5-D ``[agent_x, agent_y, block_x, block_y,
angle]`` (px, angle in [0, 2 pi)) that ``PushTImageDataset`` slices ``state[:, :2]`` from, and
``keypoint`` (T, 9, 2) holds DP's 9 block keypoints (``PushTLowdimDataset``). Both come from the
stored physics state (``mj_getState(mjSTATE_INTEGRATION)`` = time, qpos, qvel, ...) with numpy,
never by re-simulating; the env is built once only to read the joints' qpos addresses.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from datagen.store.format import EpisodeStore, chunk_rows, depth_key, image_key, is_store
from datagen.tools.export import Advance, ExportOptions, export_cameras, iter_rows

#: Store key -> DP key for the low-dimensional arrays.
LOW_DIM = {"action": "action", "observation.state": "state", "observation.environment_state": "environment_state",
           "expert_action": "expert_action", "reward": "reward"}
#: DP's 9 PushT block keypoints in the T's body frame (px): ``PymunkKeypointManager.create_from_pusht_env``
#: (farthest-point sampling of the rendered T with seed 0, plus a uniform sub-pixel shift), computed by
#: running diffusion_policy @5ba07ac's own code once; ordered as DP orders them.
PUSHT_KEYPOINTS_PX = np.array([
    [9.269786713763871, 90.04097352393619], [-60.983472364471474, -1.1867297607997276],
    [60.91275557727772, -1.3933642242328201], [-0.2705034390160016, 25.54362499146542],
    [-14.064927576212233, 122.81585355412153], [39.002738500170146, 32.857404276587566],
    [-39.966414424694534, 32.729655446429945], [-16.82434437939744, 62.86317892234989],
    [23.54146122024909, -1.7002881094626152],
], dtype=np.float64)
PX_TO_M = 1e-3  # the PushT scene's 1 px = 1 mm (envs.pusht.PX_TO_M)
QPOS_OFFSET = 1  # mjSTATE_INTEGRATION starts with time, then qpos


def check(store: EpisodeStore, options: ExportOptions) -> None:
    """Every store exports (state-only stores too); the cameras were checked by the caller."""
    export_cameras(store, options)


def looks_like(path: Path) -> bool:
    """A zarr group with ``data/`` and ``meta/episode_ends`` that is not a mujoco-datagen store."""
    if is_store(path):
        return False
    try:
        root = zarr.open_group(str(path), mode="r")
        return "data" in root and "episode_ends" in root["meta"]
    except Exception:  # unreadable: not ours to replace
        return False


def frame_keys(cameras: list[str], depth_cameras: list[str]) -> dict[str, str]:
    """Store frame key -> DP key (``img`` for a single camera, else ``<cam>_image``; ``<cam>_depth``)."""
    out = {image_key(cameras[0]): "img"} if len(cameras) == 1 else {image_key(c): f"{c}_image" for c in cameras}
    out.update({depth_key(c): f"{c}_depth" for c in depth_cameras})
    return out


def pusht_qpos_addresses(env_id: str) -> dict[str, int]:
    """qpos addresses of the PushT joints, read from the env's model."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids)

    env = gym.make(env_id, obs_type="state")
    model = env.unwrapped.model
    names = ("agent_x", "agent_y", "block_x", "block_y", "block_theta")
    addresses = {name: int(model.joint(name).qposadr[0]) for name in names}
    env.close()
    return addresses


def pusht_state_and_keypoints(physics: np.ndarray, addresses: dict[str, int]) -> tuple[np.ndarray, np.ndarray]:
    """Physics states (T, S) -> DP's 5-D state (T, 5) and 9 block keypoints (T, 9, 2), px."""
    qpos = physics[:, QPOS_OFFSET:]
    agent = np.stack([qpos[:, addresses["agent_x"]], qpos[:, addresses["agent_y"]]], axis=1) / PX_TO_M
    block = np.stack([qpos[:, addresses["block_x"]], qpos[:, addresses["block_y"]]], axis=1) / PX_TO_M
    angle = qpos[:, addresses["block_theta"]]
    state = np.concatenate([agent, block, (angle % (2 * np.pi))[:, None]], axis=1)
    c, s = np.cos(angle), np.sin(angle)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], axis=-2)  # (T, 2, 2), +x towards +y
    keypoints = np.einsum("tij,kj->tki", rot, PUSHT_KEYPOINTS_PX) + block[:, None, :]
    return state.astype(np.float32), keypoints.astype(np.float32)


def _create(data: zarr.Group, key: str, row_shape: tuple[int, ...], dtype: np.dtype, n_rows: int,
            image: bool) -> zarr.Array:
    import numcodecs

    compressor = numcodecs.Blosc(cname="zstd", clevel=1 if image else 3,
                                 shuffle=numcodecs.Blosc.NOSHUFFLE if image else numcodecs.Blosc.BITSHUFFLE)
    return data.create_array(key, shape=(n_rows, *row_shape), chunks=(chunk_rows(row_shape, dtype.itemsize),
                                                                        *row_shape),
                             dtype=dtype, compressors=compressor)


def write(store: EpisodeStore, out: Path, options: ExportOptions, advance: Advance) -> None:
    """Write the ReplayBuffer ``out`` (zarr v2)."""
    n = store.n_steps
    cameras = export_cameras(store, options)
    depth = [c for c in store.cameras(depth=True) if options.cameras is None or c in options.cameras]
    frames = frame_keys(cameras, depth) if cameras or depth else {}
    root = zarr.open_group(str(out), mode="w-", zarr_format=2)
    data, meta = root.create_group("data"), root.create_group("meta")
    pusht = store.attrs.get("task") == "pusht"
    names: dict[str, str] = {}
    for key, name in LOW_DIM.items():
        if key not in store.data_keys() or (pusht and name == "state"):
            continue
        array = _create(data, name, store.array(key).shape[1:], np.dtype(np.float32), n, image=False)
        array[:] = np.asarray(store.array(key)[:n], dtype=np.float32)
        names[key] = name
    if pusht:
        state, keypoints = pusht_state_and_keypoints(store.array("physics_state")[:n],
                                                     pusht_qpos_addresses(store.attrs["env_id"]))
        _create(data, "state", (5,), state.dtype, n, image=False)[:] = state
        _create(data, "keypoint", (9, 2), keypoints.dtype, n, image=False)[:] = keypoints
        names["observation.state"] = "agent_pos (state[:, :2]); state = [agent_x, agent_y, block_x, block_y, angle]"
        names["physics_state"] = "keypoint (DP's 9 PushT block keypoints)"
    for key, name in frames.items():
        source = store.array(key)
        array = _create(data, name, source.shape[1:], source.dtype, n, image=True)
        at = 0
        for block in iter_rows(store, key, slice(0, n)):
            array[at:at + len(block)] = block
            at += len(block)
        names[key] = name
    ends = meta.create_array("episode_ends", shape=(store.n_episodes,), chunks=(max(1, store.n_episodes),),
                             dtype=np.int64)
    ends[:] = store.episode_ends
    attrs: dict[str, Any] = {k: v for k, v in store.attrs.items() if k in
                             ("task", "env_id", "env_kwargs", "fps", "cameras", "image_size", "noise", "base_seed")}
    root.attrs.update({"source": str(store.path), "keys": names, **json.loads(json.dumps(attrs))})
    advance(n)
