"""Errors a user can cause; the CLI prints each as one line and exits 2.

Env and expert configuration errors are :class:`envs.errors.TaskConfigError` (envs cannot import
this package, and the store must import without MuJoCo); the CLI maps both families, and nothing else, to exit 2.
"""

from __future__ import annotations

import errno

#: errno values of a file system that refuses writes, each with what the user can do about it.
WRITE_REFUSALS = {
    errno.ENOSPC: "free space",
    errno.EDQUOT: "free space (or raise the quota)",
    errno.EROFS: "make it writable",
    errno.EACCES: "make it writable",
}


#: Commands with ``--resume`` (a refused write leaves a store they continue) and with ``--overwrite``
#: (a refused write may leave a partial output they replace).
RESUMING_COMMANDS = ("run", "dagger")
OVERWRITING_COMMANDS = ("merge", "export", "render", "eval")


class DatagenError(Exception):
    """Base of every user-facing error of the factory, store and tools."""


class StoreError(DatagenError):
    """A path that is not a mujoco-datagen store, or a corrupt one."""


class StoreExistsError(DatagenError):
    """The output exists and neither resume nor overwrite was asked for."""


class ConfigError(DatagenError):
    """Bad generation settings (N, cameras, image size, noise, ...)."""


class UnknownCameraError(ConfigError):
    """A camera with no stored frames; the message lists the stored ones."""


class ProcessDiedError(DatagenError):
    """A worker or expert process died (killed, out of memory, crashed). Not a user error: the CLI
    prints it as one line but exits 1; the store keeps every episode committed before it."""

    def __init__(self, what: str) -> None:
        super().__init__(f"{what}; the store keeps every episode committed before it: rerun with --resume to go on")


class StoreWriteError(DatagenError):
    """The store's file system refused a write (full, over quota, read-only, no permission), or a
    write made no progress for minutes. Every episode committed before it is intact (the commit
    protocol of :mod:`datagen.store.format`), so the remedy is the user's: fix the disk, resume."""

    def __init__(self, what: str, remedy: str = "free space") -> None:
        super().__init__(f"{what}; the store keeps every episode committed before it: {remedy}, "
                         "then rerun with --resume")
        self.what, self.remedy = what, remedy

    def for_command(self, command: str | None) -> str:
        """The message as ``datagen COMMAND`` should say it: only ``run`` and ``dagger`` resume; the
        other commands' outputs are remade by running them again, and their inputs are only read."""
        if command in RESUMING_COMMANDS or command is None:
            return str(self)
        if command == "repair":
            return (f"{self.what}; the store keeps every committed episode (repair changes nothing it "
                    f"cannot finish): {self.remedy}, then run datagen repair again")
        again = f"run datagen {command} again" + (" with --overwrite" if command in OVERWRITING_COMMANDS else "")
        return f"{self.what}; the stores it reads are unchanged: {self.remedy}, then {again}"

    @classmethod
    def refused(cls, doing: str, error: OSError) -> StoreWriteError | None:
        """The error for ``error`` (raised while ``doing``), or None when it is no write refusal."""
        remedy = WRITE_REFUSALS.get(error.errno) if error.errno is not None else None
        if remedy is None:
            return None
        where = f" ({error.filename})" if error.filename else ""
        return cls(f"{doing} failed: {error.strerror or error}{where}", remedy)


def write_failure(exc: BaseException) -> StoreWriteError | None:
    """The first write refusal behind ``exc``: a :class:`StoreWriteError` or a refused
    :class:`OSError` in its chain of causes and contexts (a cleanup that fails on the same full disk
    must not hide the write that failed first), or None."""
    chain: list[BaseException] = []
    link: BaseException | None = exc
    while link is not None and link not in chain:
        chain.append(link)
        link = link.__cause__ or link.__context__
    for error in reversed(chain):  # the earliest first
        if isinstance(error, StoreWriteError):
            return error
    for error in reversed(chain):
        if isinstance(error, OSError) and (refused := StoreWriteError.refused("writing the store", error)):
            return refused
    return None


class ViewerError(DatagenError):
    """The rerun viewer could not be spawned, served or written to."""


class MissingExtraError(ConfigError):
    """A feature's optional dependency is not installed; the message names the extra that brings it."""

    def __init__(self, feature: str, module: str, extra: str) -> None:
        super().__init__(f"{feature} needs {module}: pip install 'mujoco-datagen[{extra}]'")
        self.extra = extra
