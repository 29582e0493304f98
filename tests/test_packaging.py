"""Packaging: a non-editable install ships the MJCF assets and registers every id."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CHECK = """
import assets, envs, gymnasium as gym
assert assets.__file__.startswith(TARGET), assets.__file__
assert sorted(envs.TASKS) == EXPECTED, sorted(envs.TASKS)
for spec in envs.TASKS.values():
    env = gym.make(spec.env_id, obs_type="state")
    env.reset(seed=0)
print(assets.path("peg_stage/peg_stage.xml"))
"""


def test_wheel_install_finds_assets_outside_the_checkout(tmp_path):
    wheel_dir, target = tmp_path / "wheel", tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "-w", str(wheel_dir), str(REPO)], check=True, timeout=300)
    wheel = next(wheel_dir.glob("mujoco_datagen-*.whl"))
    subprocess.run([*pip, "install", "--no-deps", "--target", str(target), str(wheel)], check=True, timeout=300)
    import envs

    built_in = sorted(n for n, spec in envs.TASKS.items() if spec.env_class.__module__.startswith("envs."))
    code = f"TARGET = {str(target)!r}\nEXPECTED = {built_in!r}\n" + CHECK
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                         env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().startswith(str(target))
