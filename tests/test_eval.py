"""``datagen eval``: the expert is the 100 % sanity case, random the floor; stores keep every rollout."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_cli
from datagen.store.format import EpisodeStore
from datagen.tools.evaluate import EVAL_BASE_SEED, wilson_interval
from test_cli_errors import assert_one_line_error


def eval_json(*args: str) -> dict:
    result = run_cli("eval", *args, "--json", check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_wilson_interval_matches_the_closed_form():
    assert wilson_interval(20, 20)[0] == pytest.approx(0.8389, abs=1e-4)
    assert wilson_interval(0, 20)[1] == pytest.approx(0.1611, abs=1e-4)
    low, high = wilson_interval(46, 50)
    assert low < 0.92 < high and low == pytest.approx(0.8117, abs=1e-3)


@pytest.mark.parametrize("task", ["peg_stage", "pusht", "lite6_grasp"])
def test_expert_succeeds_on_unseen_seeds(task):
    summary = eval_json("--task", task, "--n", "4")
    assert summary["successes"] == 4, summary
    assert summary["seeds"] == [EVAL_BASE_SEED, EVAL_BASE_SEED + 3]  # disjoint from run's 0..


def test_random_policy_fails_and_the_store_keeps_every_rollout(tmp_path):
    out = tmp_path / "random.zarr"
    summary = eval_json("--task", "peg_stage", "--policy", "random", "--n", "2", "--out", str(out),
                        "--obs-type", "pixels_agent_pos", "--cameras", "front", "--image-size", "48x64")
    assert summary["successes"] == 0 and summary["final_stage_counts"] == {"0": 2}
    store = EpisodeStore.open(out)
    assert store.n_episodes == 2 and not store.episode_meta("success").any()
    assert store.attrs["kind"] == "eval" and store.attrs["eval_seeds"] == [EVAL_BASE_SEED, EVAL_BASE_SEED + 1]
    assert list(store.episode_meta("seed")) == [EVAL_BASE_SEED + k for k in range(2)]
    episode = store.get_episode(0, ["action", "expert_action", "observation.images.front"])
    assert episode["observation.images.front"].shape == (100, 48, 64, 3)
    # The expert labels the random policy's states: it aligns while random actions wander.
    assert not np.array_equal(episode["action"], episode["expert_action"])
    assert run_cli("verify", str(out), "--images").returncode == 0  # failures replay exactly too


def test_same_results_with_two_workers():
    one = eval_json("--task", "pusht", "--policy", "random", "--n", "4", "--seed", "5")
    two = eval_json("--task", "pusht", "--policy", "random", "--n", "4", "--seed", "5", "--workers", "2")
    assert one == two


def test_policy_from_a_file_with_arguments(tmp_path):
    policy = tmp_path / "hold.py"
    policy.write_text(
        "import numpy as np\n"
        "class Hold:\n"
        "    def __init__(self, axis_class=1):\n"
        "        self.action = np.full(3, int(axis_class))\n"
        "    def reset(self, env, seed=None):\n"
        "        pass\n"
        "    def act(self, obs):\n"
        "        return self.action\n"
    )
    summary = eval_json("--task", "peg_stage", "--policy", f"{policy}:Hold", "--policy-arg", "axis_class=1", "--n", "2")
    assert summary["successes"] == 0 and summary["length_mean"] == 100.0  # a no-op policy never inserts


def test_bad_policies_get_one_line_and_no_store(tmp_path):
    out = tmp_path / "x.zarr"
    assert_one_line_error(run_cli("eval", "-t", "peg_stage", "--policy", "no_such_module:make", "-o", str(out)),
                          "cannot import --policy")
    assert_one_line_error(run_cli("eval", "-t", "peg_stage", "--policy", "numpy:zeros", "-a", "shape=3",
                                  "-o", str(out)), "no reset or act")
    assert_one_line_error(run_cli("eval", "-t", "peg_stage", "--policy", "random", "-a", "x=1"), "no --policy-arg")
    assert_one_line_error(run_cli("eval", "-t", "peg_stage", "--n", "0"), "--n")
    assert not out.exists()


def test_a_bug_inside_a_policy_is_a_traceback_not_bad_input(tmp_path):
    policy = tmp_path / "broken.py"
    policy.write_text(
        "class Broken:\n"
        "    def reset(self, env, seed=None):\n"
        "        pass\n"
        "    def act(self, obs):\n"
        "        raise ValueError('shape mismatch inside the network')\n"
    )
    result = run_cli("eval", "-t", "peg_stage", "--policy", f"{policy}:Broken", "--n", "1")
    assert result.returncode == 1, result.stderr  # a ValueError is not mapped to "bad input" (exit 2)
    assert "Traceback" in result.stderr and "shape mismatch inside the network" in result.stderr
