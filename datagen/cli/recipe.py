"""``datagen run --recipe run.toml`` and ``--save-recipe run.toml``: a run's options as a file to version.

A recipe's keys are ``run``'s own options (``task``, ``n``, ``out``, ``seed``, ``cameras``,
``image_size``, ``expert_option``...; ``-`` or ``_`` alike), so the file and ``datagen run --help``
never disagree. Values may be written as the command line writes them (``cameras = "top,angle"``,
``image_size = "96x96"``) or typed (``cameras = ["top", "angle"]``, ``image_size = [96, 96]``,
``expert_option = {gain = 0.5}``). Options given on the command line win over the recipe, which
wins over the defaults. TOML is read with ``tomllib`` (Python 3.11+, else the ``tomli`` backport
if installed) and written by the small emitter below (the values are JSON-like: a TOML writer
library would be one more dependency for twenty lines); a ``.json`` file is JSON.

``--save-recipe`` writes every option of the run except ``resume`` and ``overwrite`` (what to do
with an existing store is decided each time), with the seed made explicit, before the run starts.
"""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path
from typing import Any

from datagen.errors import ConfigError

#: Parameters of ``run`` that are not options of the run a recipe describes.
NOT_SAVED = ("recipe", "save_recipe", "resume", "overwrite", "dry_run")
HEADER = ("# datagen run recipe: `datagen run --recipe THIS_FILE` makes this run again; options given on the "
          "command line win.\n")
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _read_toml(text: str, path: Path) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib
        except ImportError:
            raise ConfigError(f"reading {path} needs tomli on Python 3.10 (pip install tomli), "
                              "or write the recipe as .json") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML: {exc}") from None


def load(path: Path) -> dict[str, Any]:
    """The recipe's table: JSON for ``.json``, TOML otherwise."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read the recipe {path}: {exc.strerror or exc}") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path} is not valid JSON: {exc}") from None
    else:
        data = _read_toml(text, path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must hold a table of run's options")
    return data


def as_option(name: str, value: Any) -> Any:
    """A recipe value in the form the command-line option takes (typed lists and tables to text)."""
    if name in ("cameras", "randomize") and isinstance(value, list):
        return ",".join(str(v) for v in value) or "none"
    if name == "image_size" and isinstance(value, list):
        return "x".join(str(v) for v in value)
    if name in ("expert_option", "task_option"):
        if isinstance(value, dict):
            return [f"{k}={json.dumps(v)}" for k, v in value.items()]
        if isinstance(value, str):
            return [value]
    return value


def options_of(path: Path, known: set[str]) -> dict[str, Any]:
    """The recipe at ``path`` as command parameters; an unknown key is refused with the known ones."""
    out = {}
    for key, value in load(path).items():
        name = key.replace("-", "_")
        if name not in known:
            raise ConfigError(f"{path}: {key!r} is not an option of datagen run; the keys are its options: "
                              f"{', '.join(sorted(known))}")
        out[name] = as_option(name, value)
    return out


def resolve(ctx: Any, recipe: Path | None, save_recipe: Path | None) -> dict[str, Any]:
    """The command's parameters with the recipe under the command line, saved first if asked;
    returned without ``recipe``/``save_recipe`` so that calling the command with them runs the run.

    ``ctx``: the command's click context (typer's own copy of click: compared by the source's name)."""
    params = dict(ctx.params)
    known = set(params) - {"recipe", "save_recipe"}
    if recipe is not None:
        for name, value in options_of(recipe, known).items():
            source = ctx.get_parameter_source(name)
            if source is None or source.name == "DEFAULT":
                params[name] = value
    params.update(recipe=None, save_recipe=None)
    if save_recipe is not None:
        save(save_recipe, params)
    return params


def typed(params: dict[str, Any]) -> dict[str, Any]:
    """The run's options as a recipe stores them: typed lists and tables, no unset ones, the seed explicit."""
    from datagen.cli.app import parse_options

    out: dict[str, Any] = {}
    for name, value in params.items():
        if name in NOT_SAVED or value is None or (isinstance(value, (list, tuple)) and not value):
            continue
        if name in ("cameras", "randomize"):
            value = [] if value.strip().lower() == "none" else [v.strip() for v in value.split(",") if v.strip()]
        elif name == "image_size":
            value = [int(v) for v in str(value).lower().split("x")]
        elif name in ("expert_option", "task_option"):
            value = parse_options(value)
        out[name] = value
    out.setdefault("seed", 0)  # the default a new store gets, pinned so the file says it
    return out


def save(path: Path, params: dict[str, Any]) -> None:
    """Write the run's options to ``path`` (JSON for ``.json``, TOML otherwise)."""
    values = typed(params)
    text = json.dumps(values, indent=2) + "\n" if path.suffix.lower() == ".json" else \
        HEADER + "".join(f"{_key(k)} = {toml_value(v)}\n" for k, v in values.items())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError as exc:
        raise ConfigError(f"cannot write the recipe {path}: {exc.strerror or exc}") from None


def _key(name: str) -> str:
    return name if _BARE_KEY.match(name) else json.dumps(name)


def toml_value(value: Any) -> str:
    """A JSON-like value as TOML: strings JSON-escaped (a subset of TOML's basic strings), lists,
    inline tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else "nan" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise ConfigError(f"a recipe cannot hold {value!r} ({type(value).__name__})")
