"""The env options ``run``, ``eval`` and ``dagger`` share, and the one function that reads them.

Each command names these objects as its parameters' defaults, so every command that builds an env
accepts the same options with the same help; :func:`given_env_options` turns the values the user
passed into keyword arguments of :class:`~datagen.pipeline.settings.EnvSettings` (options left
out are absent, so ``--resume`` can take them from the store).
"""

from __future__ import annotations

from typing import Any, Optional

import typer

from datagen.cli.app import parse_cameras, parse_image_size, parse_options
from envs.randomization import parse_randomize

# typer.Option returns Any (an OptionInfo that typer reads back); declared, so the import cycle with
# datagen.cli leaves mypy nothing to infer. The same object serves as every command's default.
CAMERAS: Any = typer.Option(None, "--cameras",
                            help="Comma-separated cameras, or 'none' (state only); default the task's.")
IMAGE_SIZE: Any = typer.Option(None, "--image-size", help="HEIGHTxWIDTH, e.g. 480x640 (default the task's).")
MODE: Any = typer.Option(None, "--mode", help="Initial states: random (default) or fixed.")
IMAGE_QUALITY: Any = typer.Option(None, "--image-quality",
                                  help="scene (default), fast (no shadows) or high (4x MSAA).")
RANDOMIZE: Any = typer.Option(None, "--randomize", help="Domain randomisation groups, comma-separated: light,color,"
                              "texture,camera,physics,start,sensor,distractor, or all (default none; all leaves out "
                              "what a task refuses). Drawn from each episode's seed, stored in "
                              "meta/episode_randomization.")
DEPTH: Any = typer.Option(None, "--depth/--no-depth", help="Also store depth images (metres).")
NOISE: Any = typer.Option(None, "--noise", help="Execution noise sigma (action units) on the executed actions; "
                          "clean labels kept.")
RECORD_UNTIL: Any = typer.Option(None, "--record-until", help="success (default: stop there) or max-steps (ACT: "
                                 "run on to the step limit, success still required at the end).")
EXPERT_OPTION: Any = typer.Option(None, "--expert-option", "-x", help="KEY=VALUE for the expert (repeatable; "
                                  "`datagen list` shows them).")
TASK_OPTION: Any = typer.Option(None, "--task-option", help="KEY=VALUE for the task's env, e.g. "
                                "clearance_m=0.002 (repeatable; `datagen list TASK` shows them).")


def given_env_options(
    cameras: Optional[str] = None,
    image_size: Optional[str] = None,
    mode: Optional[str] = None,
    image_quality: Optional[str] = None,
    randomize: Optional[str] = None,
    depth: Optional[bool] = None,
    noise: Optional[float] = None,
    record_until: Optional[str] = None,
    expert_option: Optional[list[str]] = None,
    task_option: Optional[list[str]] = None,
) -> dict[str, Any]:
    """``EnvSettings`` keywords of the options given (``--cameras none`` -> no cameras)."""
    given: dict[str, Any] = {
        "cameras": parse_cameras(cameras, ()) if cameras is not None else None,
        "image_size": parse_image_size(image_size),
        "mode": mode,
        "image_quality": image_quality,
        "randomize": parse_randomize(randomize) if randomize is not None else None,
        "depth": depth,
        "noise": noise,
        "record_until": record_until,
        "expert_options": parse_options(expert_option) if expert_option else None,
        "task_options": parse_options(task_option, "--task-option") if task_option else None,
    }
    return {name: value for name, value in given.items() if value is not None}
