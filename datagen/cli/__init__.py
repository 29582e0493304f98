"""The ``datagen`` command line.

Commands live in ``generate`` (list, run, info), ``store_tools`` (verify, view, video, render,
export) and ``learn`` (eval, dagger); this module holds the app, the argument parsers and the
entry point, which maps user errors to one line and exit code 2 (anything else is a bug and keeps
its traceback, exit code 1).
"""

from __future__ import annotations

import json
import sys
from typing import Any, Optional

import typer
from rich.console import Console

from datagen.errors import ConfigError, DatagenError, ProcessDiedError
from envs.errors import TaskConfigError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Scripted-expert data factory for MuJoCo imitation-learning tasks.",
)
# Piped output gets a wide fixed width so tables are not folded into unreadable columns.
out_console = Console(width=None if sys.stdout.isatty() else 200)
err_console = Console(stderr=True)


def parse_cameras(text: Optional[str], default: tuple[str, ...]) -> tuple[str, ...]:
    """``"top,angle"`` -> ("top", "angle"); ``"none"`` -> (); None -> the task's default."""
    if text is None:
        return default
    if text.strip().lower() == "none":
        return ()
    cameras = tuple(c.strip() for c in text.split(",") if c.strip())
    if not cameras:
        raise ConfigError("--cameras needs camera names separated by commas, or 'none'")
    return cameras


def parse_options(pairs: Optional[list[str]], flag: str = "--expert-option") -> dict[str, Any]:
    """``["choice_noise=0.3", "name=x"]`` -> {"choice_noise": 0.3, "name": "x"} (JSON values, else strings)."""
    options: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{flag} must look like KEY=VALUE, got {pair!r}")
        try:
            options[key.strip()] = json.loads(text)
        except json.JSONDecodeError:
            options[key.strip()] = text
    return options


def parse_image_size(text: Optional[str]) -> Optional[tuple[int, int]]:
    """``"480x640"`` (height x width) -> (480, 640)."""
    if text is None:
        return None
    try:
        height, width = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--image-size must look like HEIGHTxWIDTH (e.g. 480x640), got {text!r}") from None
    if height < 1 or width < 1:
        raise ConfigError(f"--image-size must be positive, got {text!r}")
    return height, width


def main() -> None:
    """Console entry point: user errors become one line on stderr and exit code 2."""
    try:
        app()
    except ProcessDiedError as exc:  # a crash, not the user's doing: exit 1, but one line, not a traceback
        print(f"datagen: error: {exc}", file=sys.stderr)
        sys.exit(1)
    except (DatagenError, TaskConfigError) as exc:  # anything else is a bug: traceback, exit 1
        print(f"datagen: error: {exc}", file=sys.stderr)
        sys.exit(2)


# The command modules register themselves on ``app`` (imported last: they import the parsers above).
from datagen.cli import generate, store_tools, learn  # noqa: E402,F401,I001  (this order = the help order)
