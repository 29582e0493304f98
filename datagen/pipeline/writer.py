"""A single background writer thread, so compression overlaps simulation and rendering.

Episodes are committed in submission order; the store's commit point (``meta/episode_ends``
last) is unchanged. Streamed episodes are *group-committed*: one commit covers every episode
verified within ``GROUP_COMMIT_S`` of the last commit (a commit is about 60 ms of zarr's Python
per short episode, as much as a PushT episode's frames; an insertion episode takes ~10 s, so
each of its episodes still commits alone). A crash loses at most that window's episodes, which
``--resume`` regenerates byte-identically. Frames reach the thread in blocks of about one store
chunk: streamed by the one local worker during its replay (:class:`WriterSink`, written into the
store's uncommitted tail at once), or copied from a worker's spool store when the episode is
submitted. At most ``depth`` blocks or episodes wait in the queue, so memory stays bounded
whatever the episode's length.
"""

from __future__ import annotations

import queue
import shutil
import threading
import time
from typing import Any

import numcodecs
import numpy as np

from datagen.pipeline.sinks import EpisodeHandle, Spooled, Streamed
from datagen.store.format import EpisodeAppender, EpisodeStore

_STOP = object()
QUEUE_DEPTH = 4  # blocks (one per camera set, ~4 MB each) or whole low-dim episodes waiting
GROUP_COMMIT_S = 1.0  # the longest a verified streamed episode waits for its commit


class BackgroundWriter:
    """Appends episodes to a store from a worker thread; errors surface on the next call."""

    def __init__(self, store: EpisodeStore, depth: int = QUEUE_DEPTH) -> None:
        # Blosc's own threads only contend with rendering on the same cores, and the factory
        # parallelises across processes already: one thread compresses a 480x640 frame in
        # 2.6 ms against 4.6 ms with the default two (measured).
        numcodecs.blosc.set_nthreads(1)
        self._store = store
        self._open: EpisodeAppender | None = None  # the streamed episodes being written
        self._pending: list[tuple[int, dict[str, Any]]] = []  # verified in _open, not committed yet
        self._last_commit = time.monotonic()
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="datagen-writer", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            try:
                item = self._queue.get(timeout=self._commit_wait())
            except queue.Empty:
                item = None  # the group window of the pending episodes is over
            try:
                if item is _STOP:
                    if self._error is None:
                        self._commit_pending()
                    self._abort()
                    return
                if self._error is None and item is None:
                    self._commit_pending()
                elif self._error is None:
                    self._handle(*item)
            except BaseException as exc:  # handed to the main thread, which raises it
                self._error = exc
            finally:
                if item is not None:
                    self._queue.task_done()

    def _commit_wait(self) -> float | None:
        if not self._pending or self._error is not None:
            return None
        return max(0.0, self._last_commit + GROUP_COMMIT_S - time.monotonic())

    def _commit_pending(self) -> None:
        """Commit the verified episodes streamed so far (rows after them, if any, stay uncommitted)."""
        if self._pending:
            pending, self._pending = self._pending, []
            self._store.commit_episodes(self._open, pending)
            self._open = self._open.continued_from(self._store.n_steps)  # None unless rows follow
        self._last_commit = time.monotonic()

    def _handle(self, kind: str, *args: Any) -> None:
        if kind == "rows":
            if self._open is None:
                self._open = self._store.begin_episode()
            self._open.write(args[0])
        elif kind == "abort":
            self._commit_pending()  # the verified episodes before the failed attempt's rows
            self._abort()
        elif kind == "commit":
            data, meta, episode = args
            if isinstance(episode, Streamed):
                self._open = self._open or self._store.begin_episode()
                self._open.write(data)  # held until their chunks fill or the group commits
                self._pending.append((len(next(iter(data.values()))), meta))
                if time.monotonic() - self._last_commit >= GROUP_COMMIT_S:
                    self._commit_pending()
                return
            self._commit_pending()
            if isinstance(episode, Spooled):
                self._copy_spool(episode, meta)
            else:
                self._store.add_episode(data, meta)
        elif kind == "drop":
            shutil.rmtree(args[0].path, ignore_errors=True)

    def _copy_spool(self, episode: Spooled, meta: dict[str, Any]) -> None:
        with EpisodeStore.open(episode.path) as spool:
            self._store.append_from(spool, 0, meta)
        shutil.rmtree(episode.path, ignore_errors=True)

    def _abort(self) -> None:
        if self._open is not None:
            self._open = None
            self._store.abort_episode()

    def _put(self, *item: Any) -> None:
        self._raise_pending_error()
        self._queue.put(item)

    def _raise_pending_error(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def submit(self, data: dict[str, np.ndarray] | None, meta: dict[str, Any],
               episode: EpisodeHandle | None = None) -> None:
        """Commit one episode: whole ``data``, or ``data``'s low-dim rows plus frames streamed or
        spooled as ``episode`` says (blocks while the queue is full)."""
        self._put("commit", data, meta, episode)

    def drop(self, episode: EpisodeHandle | None) -> None:
        """Forget a verified episode that will not be stored (delete its spool)."""
        if isinstance(episode, Spooled):
            self._put("drop", episode)

    def sink(self) -> "WriterSink":
        """An episode sink for a worker in this process: its frames stream into the store's tail."""
        return WriterSink(self)

    def close(self) -> None:
        """Write everything queued, drop an episode left open, stop the thread, and raise any write error."""
        if self._thread.is_alive():
            self._queue.put(_STOP)
            self._thread.join()
        self._raise_pending_error()


class WriterSink:
    """The :class:`~datagen.pipeline.sinks.EpisodeSink` of the one local worker (same process as the writer)."""

    def __init__(self, writer: BackgroundWriter) -> None:
        self._writer = writer

    def begin(self, attempt: int) -> "WriterSink":
        return self

    def write(self, rows: dict[str, np.ndarray]) -> None:
        self._writer._put("rows", rows)

    def keep(self, data: dict[str, np.ndarray], meta: dict[str, Any]) -> Streamed:
        return Streamed()

    def discard(self) -> None:
        self._writer._put("abort")
