"""The on-disk episode store: zarr (v3 default, v2 on request), one flat layout.

    <store>/zarr.json                 root attrs: schema, task, env_id, env_kwargs, fps, cameras, ...
    <store>/data/<key>                (T, ...) one row per step, episodes back to back
    <store>/meta/episode_ends         (N,) int64 exclusive cumulative ends  <- the commit point
    <store>/meta/episode_<field>      (N,) seed, success, return, attempt

Data keys (LeRobot names): action, expert_action, observation.state,
observation.environment_state, observation.images.<cam>, observation.depth.<cam>, reward,
physics_state. This class is the only code that knows the layout.

Commit protocol (crash-consistent; a crash at any point leaves the old or the new episode count):

1. Every file is written by zarr (>= 3.1.3) to a temporary ``*.partial`` name and renamed into
   place, so each file is whole, old or new. A killed run can leave ``*.partial`` files and rows
   past the last end ("torn rows"); nobody reads either.
2. An episode's data rows go past the last end, whole (``add_episode``) or streamed chunk by
   chunk while they are produced (``begin_episode`` -> :class:`~datagen.store.append.EpisodeAppender`);
   ``commit_episode`` (``commit_episodes``: a group streamed back to back) writes the meta entries,
   fsyncs what was written (:mod:`datagen.store.durable`), resizes ``meta/episode_ends``, writes
   the new end(s) and fsyncs again. An end is the commit: until its chunk holds it, the resized
   array reads a trailing 0 (the fill value). ``abort_episode`` (failed verification) trims rows.
3. Readers take the committed count as the longest valid prefix of ``meta/episode_ends``:
   strictly increasing positive ends, followed by nothing but never-written zeros; they read
   ``meta/episode_ends`` before any other array, so every meta and data array they look at is at
   least as long as the prefix needs (a reader drops an episode whose arrays look short rather
   than fail; a writer calls that corrupt). Rows and entries past the prefix are invisible.
4. Opening for write (``mode="r+"``) takes an exclusive lock on the store directory, deletes
   stray ``*.partial`` files and half-built siblings, and trims torn rows: the edge chunk is
   rewritten with the fill value past the last end, then the arrays shrink (each step keeps
   every committed row), so the result is byte-identical to a store that was never torn.
   ``datagen repair`` does only that and reports it.
5. A new store is built in a hidden sibling directory (``.<name>.creating-<id>``), fsynced, and
   renamed into place when complete: a run killed while creating leaves no store, and a store
   with no committed episode is replaced by a plain rerun.

A store URL (``s3://bucket/path.zarr``) keeps steps 1-3 with atomic object PUTs for renames and
fsyncs, and uploads a new store whole, root metadata last, for step 5 (:mod:`datagen.store.remote`).
"""

from __future__ import annotations

import os
import shutil
import weakref
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import zarr

from datagen.errors import DatagenError, StoreError, StoreExistsError
from datagen.store import durable, layout, remote
from datagen.store.append import EpisodeAppender
from datagen.store.layout import (CHUNK_BYTES, DEPTH_PREFIX, IMAGE_CODECS, IMAGE_PREFIX, IMAGE_PREFIXES, META_FIELDS,
                                  SCHEMA, RepairReport, chunk_rows, committed_prefix, compressor, depth_key, image_key,
                                  is_frame_key, is_store, trim)

__all__ = ["CHUNK_BYTES", "DEPTH_PREFIX", "IMAGE_CODECS", "IMAGE_PREFIX", "IMAGE_PREFIXES", "META_FIELDS", "SCHEMA",
           "EpisodeAppender", "EpisodeStore", "RepairReport", "chunk_rows", "committed_prefix", "depth_key",
           "image_key", "is_frame_key", "is_store"]
COPY_BYTES = 16 * 2**20  # rows read at a time when copying an episode from another store


class EpisodeStore:
    """Append-only episode store; open with :meth:`create` or :meth:`open`."""

    def __init__(self, root: zarr.Group, path: remote.Location, journal: durable.Journal | None = None) -> None:
        self._root = root
        self.path = path
        self._journal = journal  # set when writable: what to fsync at the next barrier
        self._torn = False  # a failed add_episode may have left rows past the last end
        self._fsync = True
        self._release = lambda: None
        self._writer_arrays: dict[str, zarr.Array] = {}  # see _writer_array
        self.repair_report = RepairReport()
        self._ends = self._committed_ends(strict=journal is not None)

    # ------------------------------------------------------------ opening
    @classmethod
    def create(cls, path: Path | str, attrs: dict[str, Any], zarr_format: int = 3, overwrite: bool = False,
               fsync: bool = True) -> "EpisodeStore":
        """New empty store at ``path`` (or a URL), built aside and renamed into place; ``overwrite`` replaces
        an existing *datagen* store only (one with no committed episode is replaced anyway).
        ``fsync=False`` skips every fsync barrier (a scratch spool that no crash needs to survive)."""
        path = remote.location(path)
        replace = remote.exists(path)
        if replace:
            cls._check_replaceable(path, overwrite)
        if remote.is_url(path):  # no rename on object storage: upload it whole, root metadata last
            if replace:
                remote.remove(path)
            remote.upload(path, lambda where: cls._build(where, attrs, zarr_format))
            return cls._open(path, "r+", None)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            durable.remove_stale_siblings(path)
            built = durable.sibling(path, durable.CREATING_TAG)
            built.mkdir()
        except OSError as exc:
            raise StoreError(f"cannot create store at {path}: {exc.strerror or exc}") from None
        lock = durable.lock_writer(built)  # the same directory, hence the same lock, once renamed
        try:
            cls._build(built, attrs, zarr_format)
            durable.publish(built, path, replace, fsync=fsync)
            store = cls._open(path, "r+", lock)
            store._fsync = fsync
            return store
        except Exception:  # a kill leaves the hidden sibling, which the next create removes
            os.close(lock)
            shutil.rmtree(built, ignore_errors=True)
            raise

    @classmethod
    def _check_replaceable(cls, path: remote.Location, overwrite: bool) -> None:
        """Refuse to replace what is at ``path`` unless it is a store with no committed episode (or
        ``overwrite``) that nobody writes, or a store URL's half-uploaded objects."""
        if not is_store(path):
            if remote.is_url(path) and remote.is_half_created(path):
                return
            if not overwrite:
                raise StoreExistsError(f"{path} exists; pass --resume to continue it or --overwrite to replace it")
            raise StoreError(f"{path} exists and is not a mujoco-datagen store; refusing to overwrite it")
        if not overwrite and cls.open(path).n_episodes:
            raise StoreExistsError(f"{path} exists; pass --resume to continue it or --overwrite to replace it")
        if not remote.is_url(path) and durable.is_locked(path):
            raise StoreError(f"{path} is being written by another process")

    @staticmethod
    def _build(path: Path | Any, attrs: dict[str, Any], zarr_format: int) -> None:
        where = str(path) if isinstance(path, Path) else path  # a directory, or a zarr store object
        root = zarr.open_group(where, mode="w-", zarr_format=zarr_format, attributes={"schema": SCHEMA, **attrs})
        root.create_group("data")
        meta = root.create_group("meta")
        for name, dtype in {"ends": np.int64, **META_FIELDS}.items():
            meta.create_array(f"episode_{name}", shape=(0,), chunks=(4096,), dtype=dtype,
                              compressors=compressor(zarr_format, name))

    @classmethod
    def open(cls, path: Path | str, mode: str = "r") -> "EpisodeStore":
        """Open an existing store or store URL (``mode`` "r" or "r+"); raises :class:`StoreError` if it
        isn't one. A sharded dataset (:mod:`datagen.store.sharded`) opens read-only as one store.

        "r+" takes the writer lock (local stores) and repairs the store (see :attr:`repair_report`)."""
        path = remote.location(path)
        if mode not in ("r", "r+"):
            raise ValueError(f"mode must be 'r' or 'r+', got {mode!r}")
        if not remote.exists(path) or (remote.is_url(path) and not remote.is_complete(path)):
            raise StoreError(f"{path} does not exist")  # a URL: not until its root metadata is uploaded
        if remote.is_url(path):
            return cls._open(path, mode, None)
        from datagen.store import sharded  # a sharded dataset reads as one store

        if sharded.is_sharded(path):
            if mode != "r":
                raise StoreError(f"{path} is a sharded dataset; `datagen merge` it into one store to write to it")
            return sharded.ShardedStore(path)  # type: ignore[return-value]
        lock = durable.lock_writer(path) if mode == "r+" else None
        try:
            return cls._open(path, mode, lock)
        except BaseException:
            if lock is not None:
                os.close(lock)
            raise

    @classmethod
    def _open(cls, path: remote.Location, mode: str, lock: int | None) -> "EpisodeStore":
        # Writable: a journal of what to fsync. On a URL it stays empty: each PUT is durable once it returns.
        journal = durable.Journal() if mode == "r+" else None
        try:
            if remote.is_url(path):
                location: Any = remote.zarr_store(path, read_only=mode == "r")
            else:
                location = durable.TrackingStore(path, journal=journal) if journal is not None else str(path)
            root = zarr.open_group(location, mode=mode)
            schema = root.attrs.get("schema")
        except DatagenError:  # e.g. a URL whose driver is not installed: its own message
            raise
        except Exception as exc:
            raise StoreError(f"{path} is not a zarr store ({type(exc).__name__}: {exc})") from None
        if schema != SCHEMA:
            raise StoreError(f"{path} is not a mujoco-datagen store (schema {schema!r}, expected {SCHEMA!r})")
        try:
            store = cls(root, path, journal)
            if journal is not None:
                store.repair_report = store._repair()
        except StoreError:
            raise
        except Exception as exc:
            raise StoreError(f"{path} is corrupt ({type(exc).__name__}: {exc})") from None
        if lock is not None:
            store._release = weakref.finalize(store, os.close, lock)
        return store

    def close(self) -> None:
        """Release the writer lock (also done when the store is garbage-collected)."""
        self._release()

    def __enter__(self) -> "EpisodeStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _committed_ends(self, strict: bool) -> list[int]:
        # meta/episode_ends first: every array it commits was grown before it was written.
        ends = np.asarray(self._root["meta/episode_ends"][:], dtype=np.int64)
        n = committed_prefix(ends)
        if n is None:
            raise StoreError(f"{self.path} is corrupt: meta/episode_ends has values after a non-increasing end")
        ends, full = ends[:n], n
        for name in META_FIELDS:
            n = min(n, self._root[f"meta/episode_{name}"].shape[0])
        for key in self.data_keys():
            rows = self._root[f"data/{key}"].shape[0]
            while n and rows < ends[n - 1]:
                n -= 1
        if strict and n < full:
            raise StoreError(f"{self.path} is corrupt: meta or data arrays are shorter than meta/episode_ends")
        return [int(v) for v in ends[:n]]

    def _repair(self) -> RepairReport:
        """Delete stray temporary files and trim torn rows and entries (writers only)."""
        report = RepairReport()
        if not remote.is_url(self.path):  # object storage has no partial files or siblings
            report.removed = durable.remove_partials(self.path) + durable.remove_stale_siblings(self.path)
        report.torn_rows, report.torn_entries = self._trim_tail()
        self._torn = False
        return report

    def _trim_tail(self) -> tuple[dict[str, int], dict[str, int]]:
        """Trim data rows and meta entries past the last commit; returns what was removed."""
        rows, entries = {}, {}
        for key in self.data_keys():
            if torn := trim(self._tail_array(key, np.empty(0)), self.n_steps):  # chunks as add_episode writes them
                rows[key] = torn
        for name in ("ends", *META_FIELDS):
            if torn := trim(self._writer_array(f"meta/episode_{name}"), self.n_episodes):
                entries[f"episode_{name}"] = torn
        self._sync()
        return rows, entries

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
        return layout.episode_lengths(self._ends)

    def episode_slice(self, index: int) -> slice:
        """Rows of episode ``index`` (negative counts from the end)."""
        return layout.episode_rows(self._ends, index, "the store")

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
        """Append one whole episode: data rows, meta entries, fsync, then ``meta/episode_ends`` (the commit)."""
        lengths = {key: len(value) for key, value in data.items()}
        length = next(iter(lengths.values()), 0)
        if length == 0 or any(n != length for n in lengths.values()):
            raise ValueError(f"episode arrays must share one non-zero length, got {lengths}")
        self._check_meta(meta)
        episode = self.begin_episode()
        episode.write(data, final=True)
        self.commit_episode(episode, meta)

    def begin_episode(self) -> EpisodeAppender:
        """Start streaming an episode into the uncommitted tail (invisible until committed)."""
        if self._journal is None:
            raise StoreError(f"{self.path} is open read-only")
        if self._torn:
            self._trim_tail()
        self._torn = True  # until the commit is durable
        return EpisodeAppender(self.n_steps, self._tail_array)

    def commit_episode(self, episode: EpisodeAppender, meta: dict[str, Any]) -> None:
        """Write ``episode``'s last rows and its meta entries, fsync, then its end (the commit)."""
        self.commit_episodes(episode, [(episode.finish(), meta)])

    def commit_episodes(self, episodes: EpisodeAppender, entries: list[tuple[int, dict[str, Any]]]) -> None:
        """Group commit of episodes streamed back to back, ``entries`` their (length, meta) in order; rows
        past them stay uncommitted. One zarr write (milliseconds of Python) per array for the group."""
        for _, meta in entries:
            self._check_meta(meta)
        if self.n_episodes and episodes.keys != set(self.data_keys()):
            raise ValueError(f"every episode must carry the same keys: {sorted(set(self.data_keys()) ^ episodes.keys)}")
        lengths = [length for length, _ in entries]
        if not lengths or min(lengths) < 1:
            raise ValueError(f"a group commit needs episodes of at least one step, got lengths {lengths}")
        episodes.finish(sum(lengths))
        for name in META_FIELDS:
            self._append_entries(name, [meta[name] for _, meta in entries])
        self._sync()  # the rows and entries are on disk before the ends that commit them
        ends = (self.n_steps + np.cumsum(lengths)).tolist()
        self._append_entries("ends", ends)  # resized first: readers see trailing 0s, still n episodes
        self._sync()
        self._ends.extend(ends)
        self._torn = episodes.rows_end > self.n_steps

    def _append_entries(self, name: str, values: list[Any]) -> None:
        array, n = self._writer_array(f"meta/episode_{name}"), self.n_episodes
        array.resize((n + len(values),))
        array[n:] = np.asarray(values, dtype=array.dtype)

    def abort_episode(self) -> None:
        """Drop the rows of an episode begun but not committed (a failed verification)."""
        self._trim_tail()
        self._torn = False

    def append_from(self, source: "EpisodeStore", index: int, meta: dict[str, Any] | None = None) -> None:
        """Copy episode ``index`` of ``source`` (same keys) to the end of this store, a block at a time."""
        rows = source.episode_slice(index)
        if meta is None:
            meta = {name: source.episode_meta(name)[index].item() for name in META_FIELDS}
        episode = self.begin_episode()
        for key in source.data_keys():
            array = source.array(key)
            chunk = int(array.chunks[0])
            row_bytes = array.dtype.itemsize * int(np.prod(array.shape[1:], dtype=np.int64))
            step = max(1, COPY_BYTES // max(row_bytes, 1) // chunk) * chunk
            for lo in range(rows.start, rows.stop, step):
                episode.write({key: array[lo:min(lo + step, rows.stop)]})
        self.commit_episode(episode, meta)

    @staticmethod
    def _check_meta(meta: dict[str, Any]) -> None:
        if set(meta) != set(META_FIELDS):
            raise ValueError(f"episode meta must have fields {sorted(META_FIELDS)}, got {sorted(meta)}")

    def _tail_array(self, key: str, value: np.ndarray) -> zarr.Array:
        # Every chunk we write holds data: skipping zarr's "is it all fill value?" scan saves
        # 1.6 ms per 480x640 frame (2.9 -> 1.3 ms with lz4, measured). A runtime setting.
        name = f"data/{key}"
        if name not in self._writer_arrays:
            self._writer_arrays[name] = self._data_array(key, value).with_config({"write_empty_chunks": True})
        return self._writer_arrays[name]

    def _writer_array(self, name: str) -> zarr.Array:
        """The writer's handle of array ``name`` (``meta/episode_ends``, ...), opened once.

        Reopening an array lists its group and reads and parses its metadata: a third of a short
        (PushT) episode's commit (measured). A handle follows its own resizes, and nobody else
        writes while we hold the writer lock."""
        if name not in self._writer_arrays:
            self._writer_arrays[name] = self._root[name]
        return self._writer_arrays[name]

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
            compressors=compressor(self.zarr_format, key, self.attrs.get("image_codec", "lz4")),
        )

    def update_attrs(self, attrs: dict[str, Any]) -> None:
        """Merge ``attrs`` into the root attributes (one atomic rewrite of the root metadata)."""
        self._root.attrs.update(attrs)
        self._sync()

    def _sync(self) -> None:
        if self._journal is not None:
            self._journal.sync(self._fsync)

    def size_bytes(self) -> int:
        """Bytes on disk (or in the bucket)."""
        if remote.is_url(self.path):
            return remote.size_bytes(self.path)
        return sum(p.stat().st_size for p in self.path.rglob("*") if p.is_file())
