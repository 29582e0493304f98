"""The one task registry: every declaration is complete, and the README's task table agrees with it."""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import pytest

import envs
from envs.errors import TaskConfigError, UnknownTaskError
from envs.registry import get_task
from experts import Expert, expert_options, make_expert

README = Path(__file__).resolve().parents[1] / "README.md"
BUILT_IN = {name: spec for name, spec in envs.TASKS.items() if spec.env_class.__module__.startswith("envs.")}


def readme_task_rows() -> dict[str, tuple[str, int]]:
    """CLI task -> (gym id, steps) from the README's ``## Tasks`` table."""
    section = README.read_text().split("## Tasks", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) >= 6 and re.fullmatch(r"[a-z0-9_]+", cells[0]) and cells[1].startswith("datagen/"):
            rows[cells[0]] = (cells[1], int(cells[5]))
    return rows


def test_readme_task_table_matches_the_registry():
    declared = {name: (spec.env_id, spec.max_episode_steps) for name, spec in BUILT_IN.items()}
    assert readme_task_rows() == declared


@pytest.mark.parametrize("name", sorted(BUILT_IN))
def test_every_declaration_builds_its_env_and_expert(name):
    spec = get_task(name)
    env = spec.make_env(obs_type="state")
    assert env.spec.max_episode_steps == spec.max_episode_steps
    assert set(spec.default_cameras) <= set(env.unwrapped.available_cameras())
    assert isinstance(make_expert(spec), Expert)
    env.close()


def test_unknown_task_and_expert_option_are_config_errors():
    with pytest.raises(UnknownTaskError, match="known tasks: .*peg_stage"):
        get_task("nope")
    with pytest.raises(TaskConfigError, match="choice_noise"):
        expert_options(get_task("pusht"), {"speed": 1})
    assert expert_options(get_task("pusht"), {"choice_noise": 0.2}) == {"choice_noise": 0.2}
    assert make_expert(get_task("pusht"), {"choice_noise": 0.2}).choice_noise == 0.2


def test_env_config_errors_are_their_own_type():
    with pytest.raises(TaskConfigError, match="unknown camera"):
        gym.make("datagen/PegStage-v0", camera_names=["nope"])
    with pytest.raises(TaskConfigError, match="obs_type"):
        gym.make("datagen/PegStage-v0", obs_type="nope")
