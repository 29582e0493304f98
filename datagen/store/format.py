"""The on-disk episode store: zarr (v3 default, v2 on request), one flat layout.

    <store>/zarr.json                 root attrs: schema, task, env_id, env_kwargs, fps, cameras, ...
    <store>/data/<key>                (T, ...) one row per step, episodes back to back
    <store>/meta/episode_ends         (N,) int64 exclusive cumulative ends  <- the commit point
    <store>/meta/episode_<field>      (N,) seed, success, return, attempt

Data keys (LeRobot names): action, expert_action, observation.state,
observation.environment_state, observation.images.<cam>, observation.depth.<cam>, reward,
physics_state. ``meta/episode_ends`` is written last for each episode, so a reader (and
``--resume``) trusts only rows before its last value; anything past it is a torn write.
This class is the only code that knows the layout.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import zarr

from datagen.errors import StoreError, StoreExistsError

SCHEMA = "mujoco-datagen/1"
META_FIELDS = {"seed": np.int64, "success": np.bool_, "return": np.float32, "attempt": np.int64}
CHUNK_BYTES = 4 * 2**20  # time-only chunks of about 4 MB: cheap appends, few chunk files
IMAGE_PREFIX = "observation.images."
DEPTH_PREFIX = "observation.depth."
IMAGE_PREFIXES = (IMAGE_PREFIX, DEPTH_PREFIX)


def image_key(camera: str) -> str:
    """Data key of ``camera``'s RGB frames."""
    return IMAGE_PREFIX + camera


def depth_key(camera: str) -> str:
    """Data key of ``camera``'s depth frames."""
    return DEPTH_PREFIX + camera


def is_frame_key(key: str) -> bool:
    """Whether ``key`` holds camera frames (RGB or depth)."""
    return key.startswith(IMAGE_PREFIXES)


def chunk_rows(row_shape: tuple[int, ...], itemsize: int) -> int:
    """Rows per time-only chunk so that one chunk holds about ``CHUNK_BYTES``."""
    row_bytes = itemsize * int(np.prod(row_shape, dtype=np.int64))
    return int(max(1, min(CHUNK_BYTES // max(row_bytes, 1), 8192)))


#: Blosc codec for image arrays. Measured on 480x640 frames with one Blosc thread:
#: lz4 ~1 ms and ~310 KB per frame, zstd-1 ~2.6 ms and ~180 KB (zstd-3: 146 KB, 6 ms).
#: lz4 is the default because writing must keep up with rendering (factory efficiency
#: 0.85 vs 0.80 of the raw limit on the peg stage); zstd trades write time for disk.
IMAGE_CODECS = ("lz4", "zstd")


def _compressor(zarr_format: int, key: str, image_codec: str = "lz4") -> Any:
    # Byte shuffling does nothing for uint8 images; bitshuffle helps the float arrays.
    image = is_frame_key(key)
    cname = image_codec if image else "zstd"
    level = 1 if image else 3
    if zarr_format == 2:
        import numcodecs

        shuffle = numcodecs.Blosc.NOSHUFFLE if image else numcodecs.Blosc.BITSHUFFLE
        return numcodecs.Blosc(cname=cname, clevel=level, shuffle=shuffle)
    from zarr.codecs import BloscCodec

    return BloscCodec(cname=cname, clevel=level, shuffle="noshuffle" if image else "bitshuffle")


def is_store(path: Path) -> bool:
    """Whether ``path`` looks like a mujoco-datagen store (has our schema attribute)."""
    try:
        return zarr.open_group(str(path), mode="r").attrs.get("schema") == SCHEMA
    except Exception:  # any unreadable path is simply not a store
        return False


class EpisodeStore:
    """Append-only episode store; open with :meth:`create` or :meth:`open`."""

    def __init__(self, root: zarr.Group, path: Path) -> None:
        self._root = root
        self.path = path
        self._ends = [int(v) for v in root["meta/episode_ends"][:]]

    # ------------------------------------------------------------ opening
    @classmethod
    def create(cls, path: Path, attrs: dict[str, Any], zarr_format: int = 3, overwrite: bool = False) -> "EpisodeStore":
        """New empty store at ``path``; ``overwrite`` replaces an existing *datagen* store only."""
        path = Path(path)
        if path.exists():
            if not overwrite:
                raise StoreExistsError(f"{path} exists; pass --resume to continue it or --overwrite to replace it")
            if not is_store(path):
                raise StoreError(f"{path} exists and is not a mujoco-datagen store; refusing to overwrite it")
            shutil.rmtree(path)
        try:
            root = zarr.open_group(str(path), mode="w-", zarr_format=zarr_format)
        except OSError as exc:
            raise StoreError(f"cannot create store at {path}: {exc.strerror or exc}") from None
        root.attrs.update({"schema": SCHEMA, **attrs})
        root.create_group("data")
        meta = root.create_group("meta")
        for name, dtype in {"ends": np.int64, **META_FIELDS}.items():
            meta.create_array(f"episode_{name}", shape=(0,), chunks=(4096,), dtype=dtype,
                              compressors=_compressor(zarr_format, name))
        return cls(root, path)

    @classmethod
    def open(cls, path: Path, mode: str = "r") -> "EpisodeStore":
        """Open an existing store (``mode`` "r" or "r+"); raises :class:`StoreError` if it isn't one."""
        path = Path(path)
        if not path.exists():
            raise StoreError(f"{path} does not exist")
        try:
            root = zarr.open_group(str(path), mode=mode)
            schema = root.attrs.get("schema")
        except Exception as exc:
            raise StoreError(f"{path} is not a zarr store ({type(exc).__name__}: {exc})") from None
        if schema != SCHEMA:
            raise StoreError(f"{path} is not a mujoco-datagen store (schema {schema!r}, expected {SCHEMA!r})")
        try:
            store = cls(root, path)
            store._check_consistent()
        except StoreError:
            raise
        except Exception as exc:
            raise StoreError(f"{path} is corrupt ({type(exc).__name__}: {exc})") from None
        return store

    def _check_consistent(self) -> None:
        ends = np.asarray(self._ends)
        if ends.size and (ends[0] <= 0 or np.any(np.diff(ends) <= 0)):
            raise StoreError(f"{self.path} is corrupt: meta/episode_ends is not strictly increasing")
        last = self.n_steps
        for key in self.data_keys():
            if self._root[f"data/{key}"].shape[0] < last:
                raise StoreError(f"{self.path} is corrupt: data/{key} is shorter than meta/episode_ends")
        for name in META_FIELDS:
            if self._root[f"meta/episode_{name}"].shape[0] < self.n_episodes:
                raise StoreError(f"{self.path} is corrupt: meta/episode_{name} is shorter than meta/episode_ends")

    # ----------------------------------------------------------- reading
    @property
    def attrs(self) -> dict[str, Any]:
        """Root attributes (task, env_id, env_kwargs, cameras, ...)."""
        return dict(self._root.attrs)

    @property
    def zarr_format(self) -> int:
        """2 or 3."""
        return int(self._root.metadata.zarr_format)

    @property
    def n_episodes(self) -> int:
        """Committed episodes."""
        return len(self._ends)

    @property
    def n_steps(self) -> int:
        """Committed steps (rows) over all episodes."""
        return self._ends[-1] if self._ends else 0

    @property
    def episode_ends(self) -> np.ndarray:
        """Exclusive cumulative ends of committed episodes."""
        return np.asarray(self._ends, dtype=np.int64)

    def episode_lengths(self) -> np.ndarray:
        """Steps per committed episode."""
        return np.diff(np.concatenate([[0], self.episode_ends]))

    def episode_slice(self, index: int) -> slice:
        """Rows of episode ``index`` (negative counts from the end)."""
        if not -self.n_episodes <= index < self.n_episodes:
            raise StoreError(f"episode {index} out of range: the store has {self.n_episodes} episodes")
        index %= self.n_episodes
        start = self._ends[index - 1] if index > 0 else 0
        return slice(start, self._ends[index])

    def data_keys(self) -> list[str]:
        """Names of the per-step arrays."""
        return sorted(self._root["data"].array_keys())

    def cameras(self, depth: bool = False) -> list[str]:
        """Cameras with stored RGB frames (or depth frames)."""
        prefix = DEPTH_PREFIX if depth else IMAGE_PREFIX
        return [k[len(prefix):] for k in self.data_keys() if k.startswith(prefix)]

    def array(self, key: str) -> zarr.Array:
        """The raw zarr array ``data/<key>`` (may hold uncommitted rows past the last end)."""
        return self._root[f"data/{key}"]

    def episode_meta(self, field: str) -> np.ndarray:
        """Committed ``meta/episode_<field>`` values."""
        return self._root[f"meta/episode_{field}"][: self.n_episodes]

    def get_episode(self, index: int, keys: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Arrays of one episode (all data keys unless ``keys`` is given)."""
        rows = self.episode_slice(index)
        return {key: self.array(key)[rows] for key in (keys or self.data_keys())}

    # ----------------------------------------------------------- writing
    def add_episode(self, data: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """Append one episode; ``meta/episode_ends`` is written last (the commit point)."""
        lengths = {key: len(value) for key, value in data.items()}
        length = next(iter(lengths.values()), 0)
        if length == 0 or any(n != length for n in lengths.values()):
            raise ValueError(f"episode arrays must share one non-zero length, got {lengths}")
        if set(meta) != set(META_FIELDS):
            raise ValueError(f"episode meta must have fields {sorted(META_FIELDS)}, got {sorted(meta)}")
        start, end = self.n_steps, self.n_steps + length
        for key, value in data.items():
            # Every chunk we write holds data: skipping zarr's "is it all fill value?" scan saves
            # 1.6 ms per 480x640 frame (2.9 -> 1.3 ms with lz4, measured). A runtime setting.
            array = self._data_array(key, np.asarray(value)).with_config({"write_empty_chunks": True})
            array.resize((end, *array.shape[1:]))  # also drops rows of a torn earlier write
            array[start:end] = value
        n = self.n_episodes
        for name, value in meta.items():
            array = self._root[f"meta/episode_{name}"]
            array.resize((n + 1,))
            array[n] = value
        ends = self._root["meta/episode_ends"]
        ends.resize((n + 1,))
        ends[n] = end
        self._ends.append(end)

    def _data_array(self, key: str, value: np.ndarray) -> zarr.Array:
        group = self._root["data"]
        if key in group.array_keys():
            return group[key]
        if self.n_episodes:
            raise ValueError(f"key {key!r} is new; every episode must carry the same keys")
        row_shape = value.shape[1:]
        return group.create_array(
            key,
            shape=(0, *row_shape),
            chunks=(chunk_rows(row_shape, value.dtype.itemsize), *row_shape),
            dtype=value.dtype,
            compressors=_compressor(self.zarr_format, key, self.attrs.get("image_codec", "lz4")),
        )

    def update_attrs(self, attrs: dict[str, Any]) -> None:
        """Merge ``attrs`` into the root attributes."""
        self._root.attrs.update(attrs)

    def size_bytes(self) -> int:
        """Bytes on disk."""
        return sum(p.stat().st_size for p in self.path.rglob("*") if p.is_file())
