"""Inputs checked before anything exists (issue 25): each is refused in one line that names the
fix, before any store is created, and never as a traceback.

The GL backend (a ``MUJOCO_GL`` MuJoCo does not know, one that cannot make a context), the seed
range (every attempt's seed must fit the store's int64 column), ``--workers`` beyond the machine,
a policy's actions that do not fit the action space, and a repair (or resume) that the file
system refuses, which used to be reported as a corrupt store.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from gymnasium import spaces

from conftest import run_cli
from datagen.errors import ConfigError
from datagen.pipeline.checks import MAX_SEED, attempt_budget, check_seeds
from datagen.pipeline.workers import check_workers, max_workers
from datagen.tools.evaluate import policy_action

STATE_RUN = ("run", "-t", "pusht", "--cameras", "none", "-n", "1")


def datagen(*args: str, **env: str) -> subprocess.CompletedProcess:
    """``datagen ARGS`` with ``env`` added to the environment (``MUJOCO_GL`` is read at MuJoCo's import)."""
    return subprocess.run([sys.executable, "-m", "datagen", *args], capture_output=True, text=True,
                          env={**os.environ, **env}, timeout=300)


def one_line(result: subprocess.CompletedProcess, *needles: str) -> str:
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and "Traceback" not in result.stderr, (result.returncode, result.stderr)
    assert len(lines) == 1 and lines[0].startswith("datagen: error: "), result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def test_an_unknown_mujoco_gl_is_one_line_even_with_no_camera(tmp_path):
    out = tmp_path / "s.zarr"
    one_line(datagen(*STATE_RUN, "-o", str(out), MUJOCO_GL="bogus"), "MUJOCO_GL='bogus'", "MUJOCO_GL=egl")
    assert not out.exists()


def test_a_backend_without_rendering_runs_state_only_and_refuses_cameras_before_the_store(tmp_path):
    state, pixels = tmp_path / "state.zarr", tmp_path / "pixels.zarr"
    assert datagen(*STATE_RUN, "-o", str(state), MUJOCO_GL="disable").returncode == 0
    one_line(datagen("run", "-t", "pusht", "-n", "1", "-o", str(pixels), MUJOCO_GL="disable"),
             "cameras need an OpenGL context", "MUJOCO_GL=disable", "MUJOCO_GL=egl", "--cameras none")
    assert state.exists() and not pixels.exists()


def test_osmesa_without_its_library_is_one_line_before_the_store(tmp_path):
    probe = subprocess.run([sys.executable, "-c", "import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string("
                            "'<mujoco/>'), 1, 1)"], capture_output=True, env={**os.environ, "MUJOCO_GL": "osmesa"})
    if probe.returncode == 0:
        pytest.skip("OSMesa renders on this machine")
    out = tmp_path / "s.zarr"
    one_line(datagen("run", "-t", "pusht", "-n", "1", "-o", str(out), MUJOCO_GL="osmesa"),
             "MUJOCO_GL=osmesa cannot create one", "MUJOCO_GL=egl")
    assert not out.exists()


def test_every_attempt_seed_must_fit_the_store():
    budget = attempt_budget(3, None)
    assert budget == 50 and attempt_budget(3, 7) == 7
    check_seeds(MAX_SEED - budget + 1, budget)  # the last attempt uses 2**63 - 1: fits
    with pytest.raises(ConfigError, match=f"use --seed {MAX_SEED - budget + 1} or less"):
        check_seeds(MAX_SEED - budget + 2, budget)
    with pytest.raises(ConfigError, match="--seed must be >= 0"):
        check_seeds(-1, 1)


def test_seeds_past_the_range_are_refused_before_a_store_exists(tmp_path):
    out = tmp_path / "s.zarr"
    one_line(run_cli(*STATE_RUN, "--seed", str(2**63), "-o", str(out)), "--seed", "2**63 - 1")
    one_line(run_cli(*STATE_RUN, "--seed", str(MAX_SEED - 5), "-o", str(out)), "30 attempts")  # the 7th would not fit
    one_line(run_cli("eval", "-t", "pusht", "--n", "3", "--seed", str(MAX_SEED - 1), "-o", str(out)), "3 rollouts")
    assert not out.exists()


def test_workers_beyond_the_machine_are_refused_with_the_cap(monkeypatch):
    check_workers(max_workers())
    with pytest.raises(ConfigError, match=f"at most {max_workers()} workers"):
        check_workers(max_workers() + 1)
    with pytest.raises(ConfigError, match="more than this machine can run"):
        check_workers(1000, "ray")  # a private Ray cluster runs here too
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:6379")
    check_workers(1000, "ray")  # a joined cluster's workers run on its nodes


BOX = spaces.Box(0.0, 1.0, (2,), np.float32)
CLASSES = spaces.MultiDiscrete([3, 3, 3])


@pytest.mark.parametrize("space, action, why", [
    (BOX, "left", "a str"),
    (BOX, np.zeros(3), "shape (3,)"),
    (BOX, [[0.1, 0.2]], "shape (1, 2)"),
    (BOX, [np.nan, 0.0], "not finite"),
    (BOX, [[1], [1, 2]], "a list of object"),  # ragged
    (BOX, ["0.1", "0.2"], "a list of <U3"),
    (CLASSES, [0.5, 1, 2], "fractional classes"),
    (CLASSES, [0, 1, 3], "outside the space"),
    (CLASSES, None, "a NoneType"),
])
def test_a_policy_action_that_does_not_fit_names_the_policy_and_the_space(space, action, why):
    dtype = np.dtype(np.int64 if isinstance(space, spaces.MultiDiscrete) else np.float32)
    with pytest.raises(ConfigError, match="policy 'mine.py:make' returned") as refused:
        policy_action(action, space, dtype, "mine.py:make")
    assert why in str(refused.value) and str(space.shape) in str(refused.value)


def test_a_policy_action_that_fits_is_converted_to_the_space_dtype():
    assert policy_action([1, 0], BOX, np.dtype(np.float32), "p").dtype == np.float32
    classes = policy_action(np.array([2.0, 0.0, 1.0]), CLASSES, np.dtype(np.int64), "p")
    assert classes.dtype == np.int64 and classes.tolist() == [2, 0, 1]


def test_eval_of_a_policy_returning_strings_is_one_line_naming_it(tmp_path):
    policy = tmp_path / "words.py"
    policy.write_text(textwrap.dedent("""
        class Words:
            def reset(self, env, seed=None):
                pass
            def act(self, obs):
                return "left"
    """))
    result = run_cli("eval", "-t", "pusht", "--n", "1", "--policy", f"{policy}:Words")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert f"policy '{policy}:Words' returned a str ('left')" in result.stderr.splitlines()[-1]


def _mount_namespaces() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                            "mount -t tmpfs -o size=1m tmpfs /mnt"], capture_output=True)
    return probe.returncode == 0


TORN = """
import sys, numpy as np, zarr
from datagen.store.format import EpisodeStore
store = EpisodeStore.create(sys.argv[1], {"task": "synthetic", "created": "x"})
store.add_episode({"action": np.ones((30, 2), np.float32)}, {"seed": 0, "success": True, "return": 0.0, "attempt": 0})
store.close()
rows = zarr.open_array(sys.argv[1] + "/data/action", mode="r+")  # what a killed run leaves: rows past the last end
rows.resize((37, 2))
rows[30:] = 5
"""


@pytest.mark.skipif(not _mount_namespaces(), reason="needs unshare and a mount namespace to mount a small tmpfs")
def test_a_repair_the_file_system_refuses_names_the_error_not_a_corrupt_store(tmp_path):
    """Trimming a killed run's rows on a read-only or full disk used to say the store "is corrupt"."""
    disk = tmp_path / "disk"
    disk.mkdir()
    (tmp_path / "torn.py").write_text(TORN)
    store, python = disk / "s.zarr", sys.executable
    script = f"""
        mount -t tmpfs -o size=4m tmpfs {disk}
        {python} {tmp_path}/torn.py {store}
        mount -o remount,ro {disk}
        {python} -m datagen repair {store}; echo "rc=$?"
        mount -o remount,rw {disk}
        head -c 8000000 /dev/zero > {disk}/ballast 2>/dev/null
        {python} -m datagen repair {store}; echo "rc=$?"
        rm {disk}/ballast
        {python} -m datagen repair {store}; echo "rc=$?"
    """
    result = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", script],
                            capture_output=True, text=True, timeout=300)
    assert result.stdout.count("rc=") == 3, result.stdout + result.stderr
    read_only, full, *_ = [line for line in result.stderr.splitlines() if line.startswith("datagen: error: ")]
    assert "Read-only file system" in read_only and "make it writable, then run datagen repair again" in read_only
    assert "No space left on device" in full and "free space, then run datagen repair again" in full
    assert "--resume" not in result.stderr  # repair has no --resume: the remedy names what it has
    assert "corrupt" not in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert result.stdout.splitlines()[:2] == ["rc=2", "rc=2"], result.stdout
    assert "trimmed 7 uncommitted rows of data/action" in result.stdout and result.stdout.endswith("rc=0\n")
