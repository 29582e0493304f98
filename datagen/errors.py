"""Errors a user can cause; the CLI prints each as one line and exits 2.

Env and expert configuration errors are :class:`envs.errors.TaskConfigError` (envs cannot import
this package, and the store must import without MuJoCo); the CLI maps both families, and nothing else, to exit 2.
"""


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


class ViewerError(DatagenError):
    """The rerun viewer could not be spawned, served or written to."""


class MissingExtraError(ConfigError):
    """A feature's optional dependency is not installed; the message names the extra that brings it."""

    def __init__(self, feature: str, module: str, extra: str) -> None:
        super().__init__(f"{feature} needs {module}: pip install 'mujoco-datagen[{extra}]'")
        self.extra = extra
