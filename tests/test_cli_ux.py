"""First contact (issue 24): every command says what it will do and what it costs, and shows progress.

The plan line and its estimate, ``--dry-run``, resume's "found K of N", ``datagen list`` at 80
columns, ``render -e``, a progress line with an ETA from every long command, ``video`` without
``-c``, and the refusals that name the options the command has. Tiny PushT stores (state only or
48x48) keep each command a few seconds.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from conftest import run_cli
from datagen.store.format import EpisodeStore

STATE_ONLY = ("run", "-t", "pusht", "--cameras", "none")
IMAGES = ("run", "-t", "pusht", "--image-size", "48x48")
UNITS = {"B": 1, "kB": 1e3, "MB": 1e6, "GB": 1e9}


def cli(*args: str, **env: str) -> subprocess.CompletedProcess:
    """``datagen ARGS`` with extra environment variables (``run_cli`` takes none)."""
    return subprocess.run([sys.executable, "-m", "datagen", *args], capture_output=True, text=True, timeout=600,
                          env={**os.environ, **env})


@pytest.fixture(scope="module")
def stores(tmp_path_factory) -> dict[str, Path]:
    """A 3-episode state-only store and a 3-episode store with 48x48 top-camera frames."""
    root = tmp_path_factory.mktemp("ux")
    made = {"state": root / "state.zarr", "images": root / "images.zarr"}
    run_cli(*STATE_ONLY, "-n", "3", "-o", str(made["state"]), check=True)
    run_cli(*IMAGES, "-n", "3", "-o", str(made["images"]), check=True)
    return made


def _seconds(text: str) -> float:
    number, unit = re.match(r"([\d.]+) (s|min|h)", text.strip()).groups()
    return float(number) * {"s": 1, "min": 60, "h": 3600}[unit]


def _bytes(text: str) -> float:
    number, unit = re.match(r"([\d.]+) (B|kB|MB|GB)", text.strip()).groups()
    return float(number) * UNITS[unit]


def _row(stdout: str, name: str) -> str:
    """The value of one row of the summary table."""
    return re.search(rf"{re.escape(name)}\s*│\s*(.+?)\s*│", stdout).group(1)


def test_a_run_prints_its_plan_and_an_estimate_close_to_what_it_took(tmp_path):
    result = run_cli(*STATE_ONLY, "-n", "6", "-o", str(tmp_path / "p.zarr"))
    assert result.returncode == 0, result.stderr
    err = result.stderr
    assert "plan: 6 episodes of pusht, state only (no cameras)" in err, err
    assert re.search(r"estimate: about [\d.]+ (s|min) and [\d.]+ [kM]?B for 6 episodes \(from the first episode", err)
    assert err.index("plan:") < err.index("estimate:") < err.index("pusht: 6/6 verified, 6 attempted")
    assert "ETA" in err and "eps/min" in err  # the plain progress lines of a run without a terminal
    assert "that is long" not in err  # a few seconds: no quick options suggested
    estimated_time, estimated_disk = _row(result.stdout, "estimated (first episode)").split(", ")
    actual_time, actual_disk = _seconds(_row(result.stdout, "wall time")), _bytes(_row(result.stdout, "added on disk"))
    # One first episode of a few seconds times a shared machine's load: a factor of 8 either way still
    # catches an estimate off by an order of magnitude (a 4x window failed at load 4-5).
    assert actual_time / 8 < _seconds(estimated_time) < 8 * actual_time, result.stdout
    assert actual_disk / 3 < _bytes(estimated_disk) < 3 * actual_disk, result.stdout


def test_dry_run_estimates_the_whole_run_and_leaves_nothing(tmp_path):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    out = tmp_path / "never.zarr"
    result = cli(*IMAGES, "-n", "40", "-o", str(out), "--dry-run", TMPDIR=str(scratch))
    assert result.returncode == 0, result.stderr
    assert "plan: 40 episodes of pusht, cameras top at 48x48" in result.stderr
    assert re.search(r"estimate: about .+ for 40 episodes", result.stderr), result.stderr
    assert f"nothing was written to {out}" in result.stderr
    assert not out.exists() and not any(scratch.iterdir())  # the scratch store is gone too


def test_resume_says_what_it_found_and_when_there_is_nothing_to_do(stores, tmp_path):
    store = tmp_path / "resumed.zarr"
    shutil.copytree(stores["state"], store)
    more = run_cli(*STATE_ONLY, "-n", "5", "-o", str(store), "--resume")
    assert more.returncode == 0, more.stderr
    assert "found 3 of 5, making 2" in more.stderr and "plan: 2 episodes" in more.stderr
    assert "pusht: 4/5 verified" in more.stderr  # the bar starts at what was found
    done = run_cli(*STATE_ONLY, "-n", "2", "-o", str(store), "--resume")
    assert done.returncode == 0 and "found 5 of 2, nothing to do" in done.stderr, done.stderr
    assert "yield" not in done.stdout + done.stderr
    assert EpisodeStore.open(store).n_episodes == 5


def test_list_fits_80_columns_and_keeps_every_fact():
    from datagen.pipeline.settings import EnvSettings
    from envs.registry import TASKS

    result = cli("list", COLUMNS="80")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert max(len(line) for line in lines) <= 80
    words = set(re.findall(r"[\w/.-]+", result.stdout))
    for spec in TASKS.values():
        if not spec.env_class.__module__.startswith("envs."):
            continue  # a test plugin registered in this process (toy_task), not in the subprocess's list
        assert spec.name in words and spec.env_id in words, spec.name
        env = EnvSettings.for_task(spec.name, cameras=()).recording_env()
        for camera in env.unwrapped.available_cameras():
            star = "*" if camera in spec.default_cameras else ""
            assert re.search(rf"(^|[ ,]){re.escape(camera + star)}(,|$)", result.stdout, re.M), (spec.name, camera)
        env.close()
    one = run_cli("list", "pusht")
    assert "datagen/PushT-v0" in one.stdout and "insertion" not in one.stdout
    assert re.search(r"act dims +target_x, target_y$", one.stdout, re.M)  # one task: its dimension names
    insertion = run_cli("list", "insertion").stdout
    assert "clearance_m=0.008  (--task-option)" in insertion and "socket_sigma_m=0.0" in insertion
    assert "socket_qz" in insertion and max(len(line) for line in insertion.splitlines()) <= 80


def test_render_renders_only_the_chosen_episodes_with_a_progress_line(stores, tmp_path):
    out = tmp_path / "two.zarr"
    result = run_cli("render", str(stores["images"]), "-o", str(out), "--cameras", "top", "-e", "0,2")
    assert result.returncode == 0, result.stderr
    assert "render: 2/2 episodes" in result.stderr and "ETA" in result.stderr
    source, rendered = EpisodeStore.open(stores["images"]), EpisodeStore.open(out)
    assert list(rendered.episode_meta("seed")) == [source.episode_meta("seed")[0], source.episode_meta("seed")[2]]
    again = run_cli("render", str(stores["images"]), "-o", str(out), "--cameras", "top")
    assert again.returncode == 2 and "--overwrite" in again.stderr and "--resume" not in again.stderr
    bad = run_cli("render", str(stores["images"]), "-o", str(tmp_path / "x.zarr"), "--cameras", "top", "-e", "3")
    assert bad.returncode == 2 and "out of range" in bad.stderr and not (tmp_path / "x.zarr").exists()


def test_verify_export_and_eval_show_progress(stores, tmp_path):
    verify = run_cli("verify", str(stores["images"]))
    assert verify.returncode == 0 and "verify: 3/3 episodes, 0 failed" in verify.stderr, verify.stderr
    export = run_cli("export", str(stores["images"]), "-o", str(tmp_path / "act"), "--format", "hdf5",
                     "--pad-to", "max-steps")
    assert export.returncode == 0, export.stderr
    assert re.search(r"export hdf5: (\d+)/\1 frames", export.stderr) and "export hdf5: finishing" in export.stderr
    evaluation = run_cli("eval", "-t", "pusht", "-n", "2")
    assert evaluation.returncode == 0 and "eval pusht: 2/2 rollouts, success 100%" in evaluation.stderr


def test_merge_shows_progress_and_names_its_own_options(stores, tmp_path):
    from datagen.store.sharded import SHARDS_DIR, ShardedDataset

    source = EpisodeStore.open(stores["state"])
    dataset = ShardedDataset.create(tmp_path / "sharded", source.attrs)
    shutil.copytree(stores["state"], tmp_path / "sharded" / SHARDS_DIR / "one.zarr")
    for episode in range(source.n_episodes):
        dataset.add("one.zarr", episode)
    out = tmp_path / "merged.zarr"
    merged = run_cli("merge", str(tmp_path / "sharded"), "-o", str(out))
    assert merged.returncode == 0 and "merge: 3/3 episodes" in merged.stderr, merged.stderr
    again = run_cli("merge", str(tmp_path / "sharded"), "-o", str(out))
    assert again.returncode == 2 and "--overwrite" in again.stderr and "--resume" not in again.stderr


def test_video_takes_the_only_camera(stores, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    result = run_cli("video", str(stores["images"]), "-o", str(tmp_path / "ep.mp4"))
    assert result.returncode == 0 and "frames of top" in result.stdout, result.stderr
    state_only = run_cli("video", str(stores["state"]), "-o", str(tmp_path / "none.mp4"))
    assert state_only.returncode == 2 and "state-only" in state_only.stderr


def test_ray_backend_without_ray_is_refused_before_any_output(tmp_path):
    blocked = tmp_path / "blocked"
    blocked.mkdir()
    (blocked / "ray.py").write_text('raise ImportError("ray is blocked by this test", name="ray")\n')
    path = os.pathsep.join([str(blocked), os.environ.get("PYTHONPATH", "")])
    out = tmp_path / "ray.zarr"
    result = cli(*STATE_ONLY, "-n", "1", "-o", str(out), "--backend", "ray", PYTHONPATH=path)
    assert result.returncode == 2 and "pip install 'mujoco-datagen[ray]'" in result.stderr, result.stderr
    assert not out.exists() and "plan:" not in result.stderr


def test_policy_typos_list_the_forms_policy_takes():
    result = run_cli("eval", "-t", "pusht", "-n", "1", "--policy", "expret")
    assert result.returncode == 2, result.stderr
    for needle in ("did you mean 'expert'", "expert", "random", "module:factory", "file.py:factory"):
        assert needle in result.stderr, result.stderr


def test_the_eta_comes_from_the_whole_run_and_ignores_what_a_resume_found():
    from datagen.cli.progress import clock, eta_seconds, progress_bar

    assert eta_seconds(2, 10, 60.0) == 240.0  # 2 items a minute: 8 left take 4 minutes
    assert eta_seconds(0, 10, 60.0) is None and eta_seconds(3, None, 60.0) is None
    assert clock(None) == "-:--:--" and clock(3725) == "1:02:05"
    log = io.StringIO()
    with progress_bar("job", 10, "items", start=6, console=Console(file=log, width=80), log_lines=4) as bar:
        bar.update(8)
        assert bar.task.completed == 8
        line = bar.line()
    assert line.startswith("job: 8/10 items, ") and "ETA" in line and "job: 8/10 items" in log.getvalue()


def test_a_long_estimate_suggests_the_quick_options():
    from datagen.cli.run_plan import quick_options
    from datagen.pipeline.config import GenerationConfig
    from datagen.pipeline.plan import RunEstimate
    from datagen.pipeline.settings import EnvSettings

    config = GenerationConfig(EnvSettings.for_task("insertion"))
    slow = RunEstimate(episode_seconds=100.0, episode_bytes=70_000_000, episodes=50)
    quick = quick_options(config, (480, 640), slow)
    assert "--cameras none" in quick and "--image-size 240x320" in quick and "--n 1 " in quick
    assert quick_options(config, (480, 640), RunEstimate(1.0, 1000, 5)) is None
