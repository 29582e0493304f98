"""``--record-until max-steps``: ACT-style episodes that run on to the step limit, success still required."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run_cli
from datagen.store.format import EpisodeStore
from test_cli_errors import assert_one_line_error


@pytest.mark.parametrize("task, steps", [("peg_stage", 100), ("lite6_grasp", 150)])
def test_episodes_run_to_the_step_limit_and_still_succeed(tmp_path, task, steps):
    out = tmp_path / "full.zarr"
    run_cli("run", "-t", task, "-n", "2", "--cameras", "none", "--record-until", "max-steps", "-o", str(out),
            check=True)
    store = EpisodeStore.open(out)
    assert list(store.episode_lengths()) == [steps, steps]
    assert store.attrs["record_until"] == "max-steps"
    rewards = store.get_episode(0, ["reward"])["reward"]
    top = rewards.max()
    assert rewards[-1] == top and np.sum(rewards == top) > 1  # the finished state is held, not left
    assert run_cli("verify", str(out)).returncode == 0


def test_record_until_is_checked_and_kept_on_resume(tmp_path):
    out = tmp_path / "s.zarr"
    assert_one_line_error(run_cli("run", "-t", "peg_stage", "-n", "1", "--record-until", "forever", "-o", str(out)),
                          "--record-until")
    run_cli("run", "-t", "peg_stage", "-n", "1", "--cameras", "none", "--record-until", "max-steps", "-o", str(out),
            check=True)
    assert_one_line_error(run_cli("run", "-t", "peg_stage", "-n", "2", "--record-until", "success", "-o", str(out),
                                  "--resume"), "record_until")
    run_cli("run", "-t", "peg_stage", "-n", "2", "-o", str(out), "--resume", check=True)  # taken from the store
    assert list(EpisodeStore.open(out).episode_lengths()) == [100, 100]
