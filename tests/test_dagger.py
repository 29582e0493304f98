"""``datagen dagger``: rounds append to one store with expert labels, failures kept, resumable, clear errors."""

from __future__ import annotations

import numpy as np

from conftest import run_cli, tree_digest
from datagen.store.format import EpisodeStore
from test_cli_errors import assert_one_line_error

HOOKS = """
import numpy as np
from datagen.store import EpisodeStore

class StandStill:
    '''A 'trained' policy that never moves: every state it visits is off the expert's path.'''
    def reset(self, env, seed=None):
        pass
    def act(self, obs):
        return np.ones(3, dtype=np.int64)

def train(store_path, round):
    assert EpisodeStore.open(store_path).n_episodes == 2 * round  # sees every committed round
    return StandStill()

def broken(store_path):
    raise RuntimeError("out of memory in the hook")
"""


def dagger(tmp_path, *args: str):
    (tmp_path / "hooks.py").write_text(HOOKS)
    return run_cli("dagger", "-t", "peg_stage", "--policy", "random", "--episodes", "2", *args, cwd=tmp_path)


def test_three_rounds_label_every_state_and_keep_failures(tmp_path):
    result = dagger(tmp_path, "--train", "hooks:train", "--rounds", "3", "--beta", "1,0", "-o", "d.zarr")
    assert result.returncode == 0, result.stderr
    store = EpisodeStore.open(tmp_path / "d.zarr")
    assert store.n_episodes == 6 and store.attrs["dagger_round_ends"] == [2, 4, 6]
    assert store.attrs["dagger_betas"] == [1.0, 0.0, 0.0]
    success = store.episode_meta("success")
    assert success[:2].all() and not success[2:].any()  # round 0 is the expert; later rounds stand still
    later = store.get_episode(3, ["action", "expert_action"])
    assert (later["action"] == 1).all() and not (later["expert_action"] == 1).all()  # labelled by the expert
    assert run_cli("verify", str(tmp_path / "d.zarr")).returncode == 0  # failures replay exactly


def test_a_crash_between_rounds_resumes_to_the_same_store(tmp_path):
    full = dagger(tmp_path, "--train", "hooks:train", "--rounds", "2", "--beta", "1,0.5", "-o", "full.zarr")
    assert full.returncode == 0, full.stderr
    broken = dagger(tmp_path, "--train", "hooks:broken", "--rounds", "2", "--beta", "1,0.5", "-o", "part.zarr")
    assert broken.returncode == 2 and "Traceback" not in broken.stderr  # progress lines, then one error line
    last = broken.stderr.strip().splitlines()[-1]
    assert "--train hook" in last and "out of memory in the hook" in last and "committed" in last
    assert EpisodeStore.open(tmp_path / "part.zarr").n_episodes == 2  # round 0 stayed committed
    resumed = dagger(tmp_path, "--train", "hooks:train", "--rounds", "2", "--beta", "1,0.5", "-o", "part.zarr",
                     "--resume")
    assert resumed.returncode == 0, resumed.stderr
    a, b = EpisodeStore.open(tmp_path / "full.zarr"), EpisodeStore.open(tmp_path / "part.zarr")
    for key in a.data_keys():
        assert np.array_equal(a.array(key)[:], b.array(key)[:]), key
    assert tree_digest(tmp_path / "full.zarr", skip=("zarr.json",)) == tree_digest(tmp_path / "part.zarr",
                                                                                  skip=("zarr.json",))


def test_bad_dagger_input_is_one_line(tmp_path):
    assert_one_line_error(dagger(tmp_path, "--train", "hooks:train", "--rounds", "0", "-o", "x.zarr"), "--rounds")
    assert_one_line_error(dagger(tmp_path, "--train", "nope:train", "-o", "x.zarr"), "cannot import --train")
    assert_one_line_error(dagger(tmp_path, "--train", "hooks:train", "--beta", "2", "-o", "x.zarr"), "--beta")
    assert not (tmp_path / "x.zarr").exists()
