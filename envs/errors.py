"""Errors a user can cause by configuring a task; the CLI prints each as one line and exits 2.

They subclass ``ValueError`` so code written against Gymnasium's conventions keeps working; the
CLI maps only these (and ``datagen.errors.DatagenError``) to exit 2, so any other exception is a
bug and shows its traceback.
"""


class TaskConfigError(ValueError):
    """A bad constructor argument of an env or expert: obs type, mode, camera, size, action, option."""


class UnknownTaskError(TaskConfigError):
    """A task name that is not in the registry."""
