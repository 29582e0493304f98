"""A single background writer thread, so compression overlaps the next attempt's simulation.

Episodes are written one at a time in submission order; the store's commit point
(``meta/episode_ends`` last) is unchanged. At most ``depth`` episodes wait in memory.
"""

from __future__ import annotations

import queue
import threading
from typing import Any

import numcodecs
import numpy as np

from datagen.store.format import EpisodeStore

_STOP = object()


class BackgroundWriter:
    """Appends episodes to a store from a worker thread; errors surface on the next call."""

    def __init__(self, store: EpisodeStore, depth: int = 1) -> None:
        # Blosc's own threads only contend with rendering on the same cores, and the factory
        # parallelises across processes already: one thread compresses a 480x640 frame in
        # 2.6 ms against 4.6 ms with the default two (measured).
        numcodecs.blosc.set_nthreads(1)
        self._store = store
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="datagen-writer", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is _STOP:
                    return
                if self._error is None:
                    self._store.add_episode(*item)
            except BaseException as exc:  # handed to the main thread, which raises it
                self._error = exc
            finally:
                self._queue.task_done()

    def _raise_pending_error(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def submit(self, data: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """Queue one episode (blocks while the queue is full)."""
        self._raise_pending_error()
        self._queue.put((data, meta))

    def close(self) -> None:
        """Write everything queued, stop the thread, and raise any write error."""
        if self._thread.is_alive():
            self._queue.put(_STOP)
            self._thread.join()
        self._raise_pending_error()
