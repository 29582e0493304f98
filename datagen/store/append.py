"""One episode streamed into a store's uncommitted tail while it is produced.

Rows are written past the store's last end, chunk by chunk, and stay invisible to every reader
until :meth:`EpisodeStore.commit_episode` writes the end that covers them (the commit protocol of
:mod:`datagen.store.format`); :meth:`EpisodeStore.abort_episode` trims them again. A key's rows
are held back until they fill the array's time chunks from where the episode starts, so each
chunk file is written once (the first one merged with the previous episode's last rows) and the
result is byte-identical to writing the whole episode at once.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import zarr


class EpisodeAppender:
    """The rows of one episode being appended from row ``start`` on (get one from ``begin_episode``)."""

    def __init__(self, start: int, make_array: Callable[[str, np.ndarray], zarr.Array]) -> None:
        self.start = start
        self._make_array = make_array
        self._tails: dict[str, _KeyTail] = {}

    @property
    def keys(self) -> set[str]:
        """Data keys written so far."""
        return set(self._tails)

    def write(self, rows: dict[str, np.ndarray], final: bool = False) -> None:
        """Append the next rows of each key (keys advance independently); ``final`` writes them all now."""
        for key, block in rows.items():
            block = np.asarray(block)
            tail = self._tails.get(key)
            if tail is None:
                tail = self._tails[key] = _KeyTail(self._make_array(key, block), self.start)
            tail.add(block, final)

    def finish(self) -> int:
        """Write every row still held; returns the episode's length (every key must have it)."""
        for tail in self._tails.values():
            tail.flush()
        lengths = {key: tail.end - self.start for key, tail in self._tails.items()}
        length = next(iter(lengths.values()), 0)
        if length == 0 or any(n != length for n in lengths.values()):
            raise ValueError(f"episode arrays must share one non-zero length, got {lengths}")
        return length


class _KeyTail:
    """One key's written end and the rows held back until they complete a chunk."""

    def __init__(self, array: zarr.Array, start: int) -> None:
        self.array = array
        self.chunk = int(array.chunks[0])
        self.written = start  # rows [.., written) are in the array
        self.held: list[np.ndarray] = []
        self.held_rows = 0

    @property
    def end(self) -> int:
        return self.written + self.held_rows

    def add(self, block: np.ndarray, final: bool) -> None:
        if len(block):
            self.held.append(block)
            self.held_rows += len(block)
        stop = self.end if final else self.end - self.end % self.chunk
        if stop > self.written:
            self._write(stop - self.written)

    def flush(self) -> None:
        if self.held_rows:
            self._write(self.held_rows)

    def _write(self, n: int) -> None:
        rows = self.held[0] if len(self.held) == 1 else np.concatenate(self.held)
        lo = self.written
        self.array.resize((lo + n, *self.array.shape[1:]))  # grown before written: readers never see short arrays
        self.array[lo:lo + n] = rows[:n]
        rest = rows[n:]
        self.held = [rest.copy()] if len(rest) else []  # a copy: do not pin the caller's whole block
        self.held_rows = len(rest)
        self.written = lo + n
