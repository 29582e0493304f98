"""ARCHITECTURE.md stays honest: its hook list, its import rule and its folders match the code."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from envs.base import MujocoTaskEnv

REPO = Path(__file__).resolve().parents[1]
DOC = (REPO / "ARCHITECTURE.md").read_text()
#: package -> packages of ours it may import (the one-way rule, and the store below the pipeline).
ALLOWED = {
    "assets": {"assets"},
    "envs": {"assets", "envs"},
    "experts": {"envs", "experts"},
    "datagen/store": {"datagen.store", "datagen.errors"},
}
MAX_MODULE_LINES = 420


def imports_of(path: Path) -> set[str]:
    """Absolute module names imported anywhere in ``path``."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def checklist_hooks() -> list[str]:
    step = DOC.split("2. **Env**", 1)[1].split("3. **Declaration**", 1)[0]
    return re.findall(r"`(_?[a-z_]+)`", step.split("fills the hooks", 1)[1])


def test_the_hooks_the_checklist_names_are_the_env_base_hooks():
    hooks = checklist_hooks()
    assert "task_state" in hooks and "_apply_action" in hooks
    for hook in hooks:
        assert hasattr(MujocoTaskEnv, hook), hook
    abstract = getattr(MujocoTaskEnv, "__abstractmethods__", frozenset())
    assert set(abstract) <= set(hooks), f"abstract hooks missing from ARCHITECTURE.md: {set(abstract) - set(hooks)}"


def test_the_toy_task_fills_every_hook_the_checklist_names():
    import toy_task

    for hook in checklist_hooks():
        assert hook in vars(toy_task.ToySliderEnv), hook


def test_imports_follow_the_one_way_rule():
    ours = ("assets", "envs", "experts", "datagen")
    for folder, allowed in ALLOWED.items():
        for path in (REPO / folder).rglob("*.py"):
            for name in imports_of(path):
                if name.split(".")[0] in ours:
                    assert any(name == a or name.startswith(a + ".") for a in allowed), f"{path}: imports {name}"


def test_every_folder_in_the_table_exists_and_modules_stay_small():
    for folder in re.findall(r"^\| `([a-z/_.]+)` \|", DOC, flags=re.M):
        assert (REPO / folder.rstrip("/")).exists(), folder
    for package in ("assets", "envs", "experts", "datagen"):
        for path in (REPO / package).rglob("*.py"):
            assert len(path.read_text().splitlines()) <= MAX_MODULE_LINES, path
