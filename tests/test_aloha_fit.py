"""ALOHA insertion with a realistic fit: the socket's ``clearance_m`` option, an expert aiming from a noisy
socket estimate (``socket_sigma_m``) that meets the rim, backs out and inserts, and both options through
the CLI (``--task-option``, ``-x``) into the store and back out of it."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import zarr

import envs  # noqa: F401
from conftest import run_cli, tree_digest
from datagen.pipeline.settings import settings_of_store
from datagen.store.format import EpisodeStore
from envs.aloha_socket import ACT_CLEARANCE_M, PEG_HALF_M, SocketGeometry
from envs.errors import TaskConfigError
from experts.aloha import ENTERED_M, AlohaInsertionExpert
from test_cli_errors import assert_one_line_error

INSERTION = "datagen/AlohaInsertion-v0"
TIGHT = ("--task-option", "clearance_m=0.002", "-x", "socket_sigma_m=0.002")


def make(**kwargs) -> gym.Env:
    return gym.make(INSERTION, obs_type="environment_state_agent_pos", **kwargs)


def socket_walls(env: gym.Env) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    model = env.unwrapped.model
    return {w: (model.geom(f"socket_{w}").pos.copy(), model.geom(f"socket_{w}").size.copy())
            for w in ("bottom", "top", "left", "right")}


def test_the_default_socket_is_the_files_and_a_clearance_narrows_its_opening() -> None:
    default = socket_walls(make())
    assert np.allclose(default["left"][0], [0, 0.02, 0]) and np.allclose(default["bottom"][1], [0.06, 0.018, 0.002])
    for wall, (pos, size) in SocketGeometry(ACT_CLEARANCE_M).wall_boxes().items():
        assert np.allclose(default[wall][0], pos) and np.allclose(default[wall][1], size)
    tight = make(clearance_m=0.002)
    walls = socket_walls(tight)
    # inner faces of the side walls 12 mm from the axis: the 20 mm peg has 2 mm a side
    assert walls["left"][0][1] - walls["left"][1][1] == pytest.approx(PEG_HALF_M[1] + 0.002)
    assert walls["top"][0][2] - walls["top"][1][2] == pytest.approx(PEG_HALF_M[2] + 0.002)
    tight.reset(seed=0)
    socket_z = tight.unwrapped.body_pose("socket").pos[2]
    assert socket_z == pytest.approx(SocketGeometry(0.002).outer_half[2])  # resting on the table
    with pytest.raises(TaskConfigError, match="clearance_m"):
        make(clearance_m=0.02)


def test_expert_on_a_wrong_socket_estimate_meets_the_rim_backs_out_and_inserts() -> None:
    """2 mm clearance, the first estimate 3.5 mm off: the peg meets the rim, the hand backs out, looks
    again and inserts; the peg touches a wall before its tip is in (a contact-rich insertion)."""
    env = make(clearance_m=0.002)
    expert = AlohaInsertionExpert(socket_sigma_m=0.002)
    obs, _ = env.reset(seed=0)
    expert.reset(env, 0)
    expert._aim_error = np.array([0.0035, 0.0])
    met_rim, info = False, {}
    for _ in range(env.spec.max_episode_steps):
        obs, _, terminated, truncated, info = env.step(expert.act(obs))
        state = env.unwrapped.task_state()
        met_rim = met_rim or (state.contacts.peg_touch_socket and state.tip_depth < ENTERED_M)
        if terminated or truncated:
            break
    assert met_rim and expert.rim_hits >= 1 and info["is_success"]
    assert abs(env.unwrapped.task_state().peg_tip_in_socket[1]) <= 0.002 + 5e-4  # inside the 2 mm fit


def test_the_exact_expert_is_unchanged_by_the_option_defaults() -> None:
    """``socket_sigma_m=0`` aims at the exact axis: the same actions as before the option existed."""
    runs = []
    for expert in (AlohaInsertionExpert(), AlohaInsertionExpert(socket_sigma_m=0.0)):
        env = make()
        obs, _ = env.reset(seed=3)
        expert.reset(env, 3)
        actions = []
        for _ in range(60):
            actions.append(expert.act(obs))
            obs, *_ = env.step(actions[-1])
        runs.append(np.array(actions))
    assert np.array_equal(*runs)


@pytest.fixture(scope="module")
def tight_store(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fit") / "tight.zarr"
    run_cli("run", "-t", "insertion", "-n", "2", "--seed", "1", "--cameras", "none", "-o", str(out), *TIGHT,
            check=True)
    return out


def test_task_and_expert_options_go_into_the_store_and_verify(tight_store) -> None:
    settings = settings_of_store(EpisodeStore.open(tight_store))
    assert settings.task_options == {"clearance_m": 0.002} and settings.expert_options["socket_sigma_m"] == 0.002
    assert zarr.open_group(str(tight_store), mode="r")["meta/episode_success"][:].all()
    result = run_cli("verify", str(tight_store))  # the replay env is rebuilt with the store's clearance
    assert result.returncode == 0, result.stderr


def test_resume_refuses_another_clearance_and_unknown_options_are_one_line(tight_store, tmp_path) -> None:
    before = tree_digest(tight_store)
    result = run_cli("run", "-t", "insertion", "-n", "3", "-o", str(tight_store), "--resume",
                     "--task-option", "clearance_m=0.004")
    assert_one_line_error(result, "cannot resume")
    assert tree_digest(tight_store) == before
    result = run_cli("run", "-t", "insertion", "-n", "1", "--cameras", "none", "-o", str(tmp_path / "x.zarr"),
                     "--task-option", "gap=1")
    assert_one_line_error(result, "unknown --task-option gap")
    assert not (tmp_path / "x.zarr").exists()
    result = run_cli("run", "-t", "insertion", "-n", "1", "--cameras", "none", "-o", str(tmp_path / "y.zarr"),
                     "-x", "socket_sigma_m=0.1")
    assert_one_line_error(result, "socket_sigma_m must be in")
    assert not (tmp_path / "y.zarr").exists()
    result = run_cli("eval", "-t", "pusht", "-n", "1", "--task-option", "clearance_m=0.002")
    assert_one_line_error(result, "accepts: none")
