"""``EnvSettings``: every option that decides what an env of a task is, in one frozen object.

The CLI builds it once from its options (``run``, ``eval``, ``dagger`` share them); the factory,
resume, ``eval``, ``dagger``, ``render``, ``verify`` and the viewer rebuild their envs from it with
:meth:`EnvSettings.make_env`, the one function that turns settings into an env. A store keeps the
settings in its header (:class:`~datagen.store.header.StoreHeader`), and
:meth:`EnvSettings.from_header` gives them back, so whatever rebuilds an env from a store builds
exactly the env that recorded it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from datagen.errors import ConfigError
from datagen.store.header import StoreHeader, read_header
from envs.base import MODES, OBS_TYPES
from envs.randomization import parse_randomize, parse_redraw
from envs.registry import TaskSpec, get_task
from envs.rendering import IMAGE_QUALITIES

#: The one observation type the pipeline records with: ``agent_pos`` and ``environment_state``
#: as arrays; camera frames are rendered separately into per-episode buffers.
RECORDING_OBS_TYPE = "environment_state_agent_pos"
#: ``success``: an episode ends at its first success; ``max-steps``: it runs on to the step limit
#: (as ACT records), and must still be a success at its end.
RECORD_UNTIL = ("success", "max-steps")
#: Largest image side accepted (MuJoCo's offscreen buffer grows to it; beyond is a typo, not a camera).
MAX_IMAGE_SIDE_PX = 4096


@dataclass(frozen=True)
class EnvSettings:
    """What an env of one task is: observation, cameras, images, initial states, randomisation,
    how episodes are recorded, and the expert's options and execution noise."""

    task: str
    obs_type: str = RECORDING_OBS_TYPE
    cameras: tuple[str, ...] = ()
    image_size: tuple[int, int] | None = None  # (height, width); None: the task's default
    image_quality: str = "scene"
    mode: str = "random"  # initial states: random or fixed
    randomize: tuple[str, ...] = ()  # domain randomisation groups, drawn from each episode's seed
    rerandomize: tuple[str, ...] = ()  # appearance groups redrawn for stored episodes (render)
    appearance_seed: int = 0  # the seed of those redrawn groups
    depth: bool = False
    record_until: str = "success"
    expert_options: Mapping[str, Any] = field(default_factory=dict)
    noise: float = 0.0  # execution noise sigma (action units); the clean labels are kept
    #: Options of the task's env constructor (``TaskSpec.task_options``: e.g. a socket's clearance).
    task_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        spec = get_task(self.task)  # an unknown task is refused here, with the list of known ones
        unknown = sorted(set(self.task_options) - set(spec.task_options))
        if unknown:
            known = ", ".join(f"{k} (default {v})" for k, v in spec.task_options.items()) or "none"
            raise ConfigError(f"unknown --task-option {', '.join(unknown)} for task {self.task!r}; it accepts: {known}")
        if self.obs_type not in OBS_TYPES:
            raise ConfigError(f"--obs-type must be one of {', '.join(OBS_TYPES)}, got {self.obs_type!r}")
        if self.mode not in MODES:
            raise ConfigError(f"--mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.image_quality not in IMAGE_QUALITIES:
            raise ConfigError(f"--image-quality must be one of {', '.join(IMAGE_QUALITIES)}, "
                              f"got {self.image_quality!r}")
        if self.record_until not in RECORD_UNTIL:
            raise ConfigError(f"--record-until must be one of {', '.join(RECORD_UNTIL)}, got {self.record_until!r}")
        if not math.isfinite(self.noise) or self.noise < 0:
            raise ConfigError(f"--noise must be a finite number >= 0, got {self.noise}")
        if self.image_size is not None:
            if len(self.image_size) != 2 or min(self.image_size) < 1:
                raise ConfigError(f"--image-size must be two positive sides, got {self.image_size}")
            if max(self.image_size) > MAX_IMAGE_SIDE_PX:
                raise ConfigError(f"--image-size {self.image_size[0]}x{self.image_size[1]} is above the maximum "
                                  f"side of {MAX_IMAGE_SIDE_PX} px")
        # Normalised once, so that settings read back from a store compare equal to the CLI's.
        object.__setattr__(self, "cameras", tuple(self.cameras))
        object.__setattr__(self, "randomize", parse_randomize(self.randomize))
        object.__setattr__(self, "rerandomize", parse_redraw(self.rerandomize))
        if self.image_size is not None:
            object.__setattr__(self, "image_size", (int(self.image_size[0]), int(self.image_size[1])))
        object.__setattr__(self, "expert_options", dict(self.expert_options))
        object.__setattr__(self, "task_options", dict(self.task_options))

    @classmethod
    def for_task(cls, task: str, **options: Any) -> EnvSettings:
        """Settings of ``task`` with its default cameras unless ``options`` name others."""
        options.setdefault("cameras", get_task(task).default_cameras)
        return cls(task=task, **options)

    @classmethod
    def from_header(cls, header: StoreHeader) -> EnvSettings:
        """The settings a store was recorded with (recording observation type)."""
        kwargs = dict(header.env_kwargs)
        size = kwargs.get("image_size")
        task_options = {k: v for k, v in kwargs.items() if k in get_task(header.task).task_options}
        return cls(
            task=header.task, cameras=header.cameras,
            image_size=tuple(size) if size is not None else None,
            image_quality=kwargs.get("image_quality", "scene"), mode=kwargs.get("mode", "random"),
            randomize=tuple(kwargs.get("randomize", ())), rerandomize=tuple(kwargs.get("rerandomize", ())),
            appearance_seed=int(kwargs.get("appearance_seed", 0)), depth=header.depth,
            record_until=header.record_until, expert_options=header.expert_options, noise=header.noise,
            task_options=task_options,
        )

    @property
    def spec(self) -> TaskSpec:
        """The task's registry entry."""
        return get_task(self.task)

    @property
    def until_max_steps(self) -> bool:
        """Whether episodes run on to the step limit after success."""
        return self.record_until == "max-steps"

    def replace(self, **changes: Any) -> EnvSettings:
        """A copy with ``changes`` (checked like the original)."""
        return dataclasses.replace(self, **changes)

    def env_kwargs(self) -> dict[str, Any]:
        """The env constructor's keywords beyond observation and cameras, as a store records them
        (defaults of the randomisation keys left out, so stores keep the keys they always had)."""
        kwargs: dict[str, Any] = {"mode": self.mode, "image_quality": self.image_quality}
        if self.randomize:
            kwargs["randomize"] = list(self.randomize)
        if self.image_size is not None:
            kwargs["image_size"] = list(self.image_size)
        if self.rerandomize:
            kwargs.update(rerandomize=list(self.rerandomize), appearance_seed=self.appearance_seed)
        kwargs.update(self.task_options)  # only the ones given: default stores keep their keys
        return kwargs

    def make_env(self, cameras: Sequence[str] | None = None, obs_type: str | None = None) -> gym.Env:
        """A new env of these settings, rendering ``cameras`` (default: the settings' cameras)
        with observations of ``obs_type`` (default: the settings' own)."""
        return self.spec.make_env(obs_type=obs_type or self.obs_type,
                                  camera_names=tuple(self.cameras if cameras is None else cameras),
                                  **self.env_kwargs())

    def recording_env(self, cameras: Sequence[str] | None = None) -> gym.Env:
        """An env in the pipeline's recording observation type (rendering ``cameras``, default the settings')."""
        return self.make_env(cameras, RECORDING_OBS_TYPE)


def settings_of_store(store: Any, **changes: Any) -> EnvSettings:
    """The settings ``store`` (any store: local, remote, sharded) was recorded with, with ``changes``."""
    settings = EnvSettings.from_header(read_header(store))
    return settings.replace(**changes) if changes else settings
