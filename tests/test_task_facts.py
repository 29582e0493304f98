"""Per-task facts live in the task's declaration (issue 23): every task names its dimensions, the
test-only toy task goes through every export, the image audit, ``act_sim`` and the viewer, and no
generic module names a task."""

from __future__ import annotations

import ast
import importlib.util
import json
import re
from pathlib import Path

import h5py
import pyarrow.parquet as pq
import pytest
import zarr
from gymnasium import spaces
from rerun.chunk import RrdReader

import toy_task  # noqa: F401  (registers toy_slider in this process too)
from bench.studies.image_audit import EpisodeRenderer, run_episode, wrist_coverage, wrist_views
from conftest import plugin_cli
from datagen.store.format import EpisodeStore
from datagen.tools.export import ExportOptions, export
from datagen.viz.viewer import view_store
from envs.act_sim import make_act_sim_env
from envs.registry import TASKS, TaskSpec

REPO = Path(__file__).resolve().parents[1]
GENERIC = ("assets", "datagen", "envs", "experts")
TOY = "toy_slider"


def action_dim(space: spaces.Space) -> int:
    """Entries of one action: a Box's length, a MultiDiscrete's number of axes."""
    return len(space.nvec) if isinstance(space, spaces.MultiDiscrete) else int(space.shape[0])


# ------------------------------------------------------------ declarations
@pytest.mark.parametrize("name", sorted(TASKS))
def test_every_task_names_each_dimension_and_declares_its_facts(name):
    spec = TASKS[name]
    env = spec.make_env(obs_type="environment_state_agent_pos", camera_names=())
    base = env.unwrapped
    try:
        assert len(spec.state_names) == base.agent_pos().shape[0]
        assert len(spec.environment_state_names) == base.environment_state().shape[0]
        assert len(spec.action_names) == action_dim(base.action_space)
        for names in (spec.state_names, spec.environment_state_names, spec.action_names):
            assert len(set(names)) == len(names) and all(isinstance(n, str) and n for n in names), names
        assert spec.description and "\n" not in spec.description
        assert spec.robot_type
        for camera, view in spec.wrist_cameras.items():
            assert camera in base.available_cameras()
            for body in (*view.fingers, view.target):
                base.model.body(body)  # KeyError if the scene has no such body
        assert spec.grasped is None or isinstance(spec.grasped(base.task_state()), bool)
    finally:
        env.close()


# ------------------------------------------------------------ the toy task everywhere
@pytest.fixture(scope="module")
def toy_store(tmp_path_factory) -> Path:
    """Two toy episodes with a fixed and a riding camera, written by the real CLI with the plugin loaded."""
    out = tmp_path_factory.mktemp("toy") / "toy.zarr"
    result = plugin_cli("run", "-t", TOY, "-n", "2", "-o", str(out), "--cameras", "above,rider")
    assert result.returncode == 0, result.stderr
    return out


def test_the_toy_task_exports_with_its_declared_facts(toy_store, tmp_path):
    spec = TASKS[TOY]
    store = EpisodeStore.open(toy_store)

    export(toy_store, tmp_path / "act", "hdf5", ExportOptions(pad_to="max-steps"))
    with h5py.File(tmp_path / "act/episode_1.hdf5") as f:
        assert f.attrs["task"] == TOY and f["observations/qpos"].shape[1] == 1
        assert set(f["observations/images"]) == {"above", "rider"}

    export(toy_store, tmp_path / "lerobot", "lerobot")
    info = json.loads((tmp_path / "lerobot/meta/info.json").read_text())
    assert info["robot_type"] == spec.robot_type
    features = info["features"]
    assert features["observation.state"]["names"] == list(spec.state_names)
    assert features["observation.environment_state"]["names"] == list(spec.environment_state_names)
    assert features["action"]["names"] == list(spec.action_names)  # the expert's label (no noise: also executed)
    assert pq.read_table(tmp_path / "lerobot/meta/tasks.parquet")["task"].to_pylist() == [spec.description]

    export(toy_store, tmp_path / "dp.zarr", "diffusion-policy")
    root = zarr.open_group(str(tmp_path / "dp.zarr"), mode="r")
    assert {"above_image", "rider_image", "state", "action"} <= set(root["data"].array_keys())
    assert root["data/state"][:].tolist() == store.array("observation.state")[:].tolist()
    assert root.attrs["names"]["state"] == list(spec.state_names)

    export(toy_store, tmp_path / "robomimic.hdf5", "robomimic")
    with h5py.File(tmp_path / "robomimic.hdf5") as f:
        assert json.loads(f["data"].attrs["env_args"])["env_name"] == spec.env_id
        demo = f["data/demo_1"]
        assert list(demo["actions"].attrs["names"]) == list(spec.action_names)
        assert {"above_image", "rider_image"} <= set(demo["obs"])


def test_the_toy_task_shows_in_the_viewer_with_its_dimension_names(toy_store, tmp_path):
    out = tmp_path / "toy.rrd"
    view_store(toy_store, save=out)
    names = {}
    for chunk in RrdReader(out).stream():
        if chunk.entity_path.startswith("/plots/") and "SeriesLines:names" in chunk.to_record_batch().schema.names:
            names[chunk.entity_path] = chunk.to_record_batch().column("SeriesLines:names").to_pylist()[0]
    spec = TASKS[TOY]
    assert names["/plots/observation.state"] == list(spec.state_names)
    assert names["/plots/action"] == names["/plots/expert_action"] == list(spec.action_names)


def test_the_toy_task_runs_the_image_audit_and_acts_sim_loop():
    episode = run_episode(TOY, seed=0)
    assert episode.success
    steps = episode.key_steps()
    assert 0 < steps["grasp"] < steps["end"]  # the declared key frame, not the middle fallback
    renderer = EpisodeRenderer(episode, image_size=(48, 64))
    try:
        assert set(wrist_views(TOY)) == {"rider"}
        shares = wrist_coverage(renderer, "rider")
        assert shares["fingers_start"] > 0.05 and shares["target_grasp"] > 0.0
    finally:
        renderer.close()

    act = make_act_sim_env("sim_toy_slider_scripted", camera_names=None, image_size=None, max_steps=3, seed=0)
    try:
        assert act.spec is TASKS[TOY]  # found by the ACT name it declares
        ts = act.reset()
        for _ in range(3):
            ts = act.step(ts.observation["qpos"])
        assert ts.last() and list(ts.observation["images"]) == ["above"]
    finally:
        act.close()


# ------------------------------------------------------------ nothing generic names a task
def task_terms() -> tuple[set[str], set[str]]:
    """Every registered task name (the toy's included) and gym id."""
    return {spec.name for spec in TASKS.values()}, {spec.env_id for spec in TASKS.values()}


def task_modules(specs: list[TaskSpec]) -> set[Path]:
    """The files that may name tasks: each task's env module and expert module."""
    modules = {spec.env_class.__module__ for spec in specs} | {spec.expert.split(":")[0] for spec in specs}
    return {Path(importlib.util.find_spec(m).origin).resolve() for m in modules}


def code_words(tree: ast.AST) -> tuple[list[str], list[str]]:
    """(identifiers, string literals) of a module's code; docstrings and comments are prose, not code."""
    prose = {id(node.value) for node in ast.walk(tree)
             if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)}
    names: list[str] = []
    strings: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in prose:
            strings.append(node.value)
        elif isinstance(node, ast.Name):
            names.append(node.id)
        elif isinstance(node, ast.Attribute):
            names.append(node.attr)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.append(node.name)
        elif isinstance(node, ast.arg):
            names.append(node.arg)
        elif isinstance(node, ast.keyword) and node.arg:
            names.append(node.arg)
        elif isinstance(node, ast.alias):
            names += [*node.name.split("."), *([node.asname] if node.asname else [])]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names += node.module.split(".")
    return names, strings


def hits_in(path: Path, tasks: set[str], env_ids: set[str]) -> list[str]:
    """Task names used as whole identifier words (``pusht``, ``PUSHT_KEYPOINTS``) or whole words inside
    string literals (``"insertion"``, ``f"... pusht ..."``), and gym ids inside string literals."""
    names, strings = code_words(ast.parse(path.read_text()))
    found = []
    for task in tasks:
        words = task.lower().split("_")
        for name in names:
            parts = name.lower().split("_")
            if any(parts[i:i + len(words)] == words for i in range(len(parts))):
                found.append(f"identifier {name!r} names {task!r}")
        word = re.compile(rf"(?<![A-Za-z0-9_]){re.escape(task)}(?![A-Za-z0-9_])", re.IGNORECASE)
        found += [f"string {s!r} names {task!r}" for s in strings if word.search(s)]
    for env_id in env_ids:
        found += [f"string {s!r} names {env_id!r}" for s in strings if env_id.split("/")[-1] in s]
    return found


def test_no_generic_module_names_a_task():
    tasks, env_ids = task_terms()
    assert TOY in tasks and "datagen/ToySlider-v0" in env_ids
    allowed = task_modules(list(TASKS.values()))
    checked, hits = 0, []
    for package in GENERIC:
        for path in sorted((REPO / package).rglob("*.py")):
            if path.resolve() in allowed:
                continue
            checked += 1
            hits += [f"{path.relative_to(REPO)}: {hit}" for hit in hits_in(path, tasks, env_ids)]
    assert checked > 50 and not hits, "\n".join(hits)


def test_the_name_check_catches_a_task_table(tmp_path):
    table = tmp_path / "table.py"
    table.write_text('"""A docstring may say pusht."""\n'
                     'ROBOT_TYPES = {"peg_stage": "cartesian_stage"}  # a comment may say insertion\n'
                     'def is_pusht(task): return task == "PushT-v0"\n'
                     'LABEL = f"sim {TOY} lite6_grasp"\n')
    hits = set(hits_in(table, *task_terms()))
    assert hits == {"string 'peg_stage' names 'peg_stage'", "identifier 'is_pusht' names 'pusht'",
                    "string 'PushT-v0' names 'pusht'", "string 'PushT-v0' names 'datagen/PushT-v0'",
                    "string ' lite6_grasp' names 'lite6_grasp'"}  # not the docstring's pusht or the comment
