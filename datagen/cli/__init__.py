"""The ``datagen`` command line.

Commands live in ``generate`` (list, run, info), ``store_tools`` (verify, view, video, render,
export) and ``learn`` (eval, dagger); ``app`` holds the app, its consoles and the argument
parsers; this module is the entry point, which maps user errors to one line and exit code 2
(anything else is a bug and keeps its traceback, exit code 1), and makes SIGTERM and SIGHUP
interrupt like Ctrl-C.
"""

from __future__ import annotations

import signal
import sys

from datagen.errors import DatagenError, ProcessDiedError, StoreWriteError, write_failure
from datagen.pipeline.checks import exit_if_bad_gl_name

exit_if_bad_gl_name()  # MuJoCo refuses a bad MUJOCO_GL when imported (by envs, next line) with a traceback

from datagen.cli.app import app  # noqa: E402
from envs.errors import TaskConfigError  # noqa: E402

# ---- termination signals (issue 25): SIGTERM and SIGHUP take Ctrl-C's path
_terminated_by: int | None = None  # the signal that interrupted this process, if one did


def _interrupt(signum: int, frame: object) -> None:
    """Raise KeyboardInterrupt in the main thread, as Ctrl-C does: ``datagen run`` then commits
    what is verified, records its attempts, stops its workers, shows the cursor again and says
    what is safe. Only the first signal interrupts: a second (a supervisor repeating itself) would
    cut that cleanup short; SIGKILL is the way to force."""
    global _terminated_by
    if _terminated_by is None:
        _terminated_by = signum
        raise KeyboardInterrupt


def _exit_code(code: str | int | None) -> str | int | None:
    """An interrupted command's exit code (130, as Ctrl-C's SIGINT) as 128 + the signal that interrupted it."""
    return 128 + _terminated_by if code == 130 and _terminated_by is not None else code
# ---- end termination signals


def _command_name() -> str | None:
    """The subcommand this process runs (``datagen export ...`` -> "export"), if any."""
    names = [arg for arg in sys.argv[1:] if not arg.startswith("-")]
    return names[0] if names else None


def main() -> None:
    """Console entry point: user errors become one line on stderr and exit code 2."""
    for signum in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(signum) is not signal.SIG_IGN:  # under nohup a hangup stays ignored
            signal.signal(signum, _interrupt)
    try:
        app()
    except SystemExit as exc:
        sys.exit(_exit_code(exc.code))
    except ProcessDiedError as exc:  # a crash, not the user's doing: exit 1, but one line, not a traceback
        print(f"datagen: error: {exc}", file=sys.stderr)
        sys.exit(1)
    except (DatagenError, TaskConfigError, OSError) as exc:
        # A full or read-only disk is the user's to fix too: the write that failed first is the
        # line (not the cleanup that failed after it on the same disk).
        error = write_failure(exc) if isinstance(exc, (OSError, StoreWriteError)) else exc
        if error is None:  # any other OSError, like anything else, is a bug: traceback, exit 1
            raise
        message = error.for_command(_command_name()) if isinstance(error, StoreWriteError) else error
        print(f"datagen: error: {message}", file=sys.stderr)
        sys.exit(2)


# The command modules register themselves on ``app`` (this order = the help order).
from datagen.cli import generate, store_tools, learn  # noqa: E402,F401,I001
