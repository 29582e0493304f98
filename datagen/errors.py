"""Errors a user can cause; the CLI prints each as one line and exits 2."""


class DatagenError(Exception):
    """Base of every user-facing error of mujoco-datagen."""


class UnknownTaskError(DatagenError):
    """A task name that is not in the registry."""


class StoreError(DatagenError):
    """A path that is not a mujoco-datagen store, or a corrupt one."""


class StoreExistsError(DatagenError):
    """The output exists and neither resume nor overwrite was asked for."""


class ConfigError(DatagenError):
    """Bad generation settings (N, cameras, image size, noise, ...)."""


class UnknownCameraError(ConfigError):
    """A camera with no stored frames; the message lists the stored ones."""


class ViewerError(DatagenError):
    """The rerun viewer could not be spawned, served or written to."""
