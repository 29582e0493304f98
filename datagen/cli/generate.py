"""``datagen list``, ``run`` and ``info``: the task table, generation, a store's summary."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

import datagen.cli.env_options as env_options
from datagen.cli.app import app, err_console, note, out_console
from datagen.cli.progress import progress_bar
from datagen.cli.run_plan import plan_line, print_summary, say_estimate
from datagen.errors import ConfigError

LIST_WIDTH = 80  # `datagen list | cut -c1-80` loses nothing
FIELD_WIDTH = 10  # the label column of a task's block


@app.command("list")
def list_tasks(task: Optional[str] = typer.Argument(None, help="Only this task.")) -> None:
    """List the tasks: gym id, robot, action/observation shapes, fps, steps, cameras, image size, expert options.

    One block per task, wrapped to 80 columns (or a narrower terminal), so nothing is cut off."""
    from envs.registry import TASKS, get_task

    width = min(LIST_WIDTH, out_console.width) if out_console.is_terminal else LIST_WIDTH
    specs = [get_task(task)] if task is not None else list(TASKS.values())
    for index, spec in enumerate(specs):
        if index:
            out_console.print()
        for line in _task_block(spec, width, names=task is not None):
            out_console.print(line, markup=False, highlight=False, soft_wrap=True)
    out_console.print()
    for line in textwrap.wrap("* default camera; every camera renders at the image size (HEIGHTxWIDTH, "
                              "--image-size to change it; README: sizes that keep the key objects above "
                              "10x10 px).", width, break_on_hyphens=False):
        out_console.print(line, markup=False, highlight=False, soft_wrap=True)


def _task_block(spec, width: int, names: bool = False) -> list[str]:
    """The lines of one task: a head line, then one wrapped line per fact (``names``: also the name of
    every dimension of the state, environment state and action, as the exports label them)."""
    from datagen.pipeline.settings import EnvSettings
    from envs.base import task_env
    from experts import expert_options

    facts: list[tuple[str, str]] = [("robot", spec.robot)]
    try:
        env = EnvSettings.for_task(spec.name).recording_env()
        options = ", ".join(f"{k}={v}" for k, v in expert_options(spec).items()) or "-"
    except Exception as exc:  # keep listing the others; say why this one is unavailable
        facts.append(("status", f"unavailable: {exc}"))
    else:
        base = task_env(env)
        assert env.spec is not None  # gym.make gives every env its spec
        cameras = ", ".join(f"{c}*" if c in spec.default_cameras else c for c in base.available_cameras())
        facts += [
            ("action", _space_shape(env.action_space)),
            ("state", f"agent_pos {base.agent_pos().shape[0]}, env state {base.environment_state().shape[0]}"),
            ("timing", f"{base.metadata['render_fps']} fps, at most {env.spec.max_episode_steps} steps"),
            ("cameras", cameras),
            ("image size", "x".join(map(str, base.image_size))),
            ("expert", options),
        ]
        if spec.task_options:
            facts.append(("env", ", ".join(f"{k}={v}" for k, v in spec.task_options.items()) + "  (--task-option)"))
        if names:
            facts += [(label, ", ".join(dims)) for label, dims in (
                ("state dims", spec.state_names), ("env dims", spec.environment_state_names),
                ("act dims", spec.action_names)) if dims]
        env.close()
    lines = textwrap.wrap(f"{spec.name}  (gym id {spec.env_id})", width, break_long_words=False,
                          break_on_hyphens=False)
    for label, value in facts:
        lines += textwrap.wrap(value, width, initial_indent=f"  {label:<{FIELD_WIDTH}} ",
                               subsequent_indent=" " * (FIELD_WIDTH + 3), break_long_words=False,
                               break_on_hyphens=False)
    return lines


def _space_shape(space) -> str:
    from gymnasium import spaces

    if isinstance(space, spaces.MultiDiscrete):
        return f"MultiDiscrete{space.nvec.tolist()}"
    return f"Box{tuple(space.shape)}"


@app.command()
def run(
    ctx: typer.Context,
    task: Optional[str] = typer.Option(None, "--task", "-t", help="Task name (see `datagen list`); required "
                                       "unless the --recipe names it."),
    n: int = typer.Option(10, "--n", "-n", help="Verified episodes to store."),
    out: Optional[str] = typer.Option(None, "--out", "-o", help="Output store (default data/<task>.zarr), or a "
                                      "store URL (s3://bucket/path.zarr, with the s3 extra)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Base seed: attempt k uses seed + k (default 0)."),
    workers: int = typer.Option(1, "--workers", "-w", help="Worker processes."),
    backend: str = typer.Option("local", "--backend", help="local or ray."),
    pipeline: Optional[bool] = typer.Option(None, "--pipeline/--no-pipeline", help="One local worker: the expert "
                                            "rolls attempts out ahead in a second process while this one renders "
                                            "(default: on when 2+ cores are free)."),
    cameras: Optional[str] = env_options.CAMERAS,
    image_size: Optional[str] = env_options.IMAGE_SIZE,
    mode: Optional[str] = env_options.MODE,
    noise: Optional[float] = env_options.NOISE,
    depth: Optional[bool] = env_options.DEPTH,
    image_quality: Optional[str] = env_options.IMAGE_QUALITY,
    randomize: Optional[str] = env_options.RANDOMIZE,
    zarr_format: Optional[int] = typer.Option(None, "--zarr-format",
                                              help="3 (default) or 2 for readers pinned to zarr<3."),
    image_codec: Optional[str] = typer.Option(None, "--image-codec",
                                              help="lz4 (default, fast writes) or zstd (about 40 % smaller)."),
    resume: bool = typer.Option(False, "--resume", help="Continue an existing store up to N episodes."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing store."),
    max_attempts: Optional[int] = typer.Option(None, "--max-attempts",
                                               help="Give up after this many attempts (default 10 N + 20)."),
    expert_option: Optional[list[str]] = env_options.EXPERT_OPTION,
    task_option: Optional[list[str]] = env_options.TASK_OPTION,
    record_until: Optional[str] = env_options.RECORD_UNTIL,
    recipe: Optional[Path] = typer.Option(None, "--recipe", help="Take the options from this TOML (or .json) "
                                          "file, whose keys are this command's options; options given here win."),
    save_recipe: Optional[Path] = typer.Option(None, "--save-recipe", help="First write this run's options to a "
                                               "TOML (or .json) file, to version the run."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Make one episode in a scratch store and print the "
                                 "estimated time and disk of the run; nothing is written at --out."),
) -> None:
    """Generate N open-loop-verified expert episodes into a zarr store.

    With --resume, settings not given on the command line are taken from the store; settings given
    must agree with it."""
    if recipe is not None or save_recipe is not None:  # the recipe under the command line, then this run
        from datagen.cli.recipe import resolve

        return run(ctx, **resolve(ctx, recipe, save_recipe))
    if task is None:
        raise ConfigError("--task is required (or a --recipe that names the task)")
    from datagen.pipeline.factory import check_run_settings, generate, prepare_output, resolve_config
    from datagen.store.format import EpisodeStore
    from datagen.store.header import read_header
    from datagen.store.remote import exists, location
    from envs.registry import get_task

    spec = get_task(task)
    check_run_settings(n, workers, backend, max_attempts, pipeline, seed=seed)  # (ray imported: before any output)
    where = location(out) if out else Path("data") / f"{spec.name}.zarr"  # a path or a store URL
    given = env_options.given_env_options(cameras, image_size, mode, image_quality, randomize, depth, noise,
                                          record_until, expert_option, task_option)
    run_options = {k: v for k, v in (("base_seed", seed), ("image_codec", image_codec)) if v is not None}
    existing = EpisodeStore.open(where) if resume and exists(where) else None
    stored = read_header(existing) if existing is not None else None
    config = resolve_config(spec.name, given, run_options, stored, where=where)
    if dry_run:
        found = existing.n_episodes if existing is not None else 0
        return _dry_run(config, where, n, found, workers, zarr_format, max_attempts,
                        exists_without_resume=not resume and not overwrite and exists(where))
    store = prepare_output(config, where, resume=resume, overwrite=overwrite, zarr_format=zarr_format, backend=backend,
                           workers=workers)
    found = store.n_episodes
    if found >= n:
        generate(config, store, n)  # (records the attempts of a run killed after its last commit)
        note(f"resume {where}: found {found} of {n}, nothing to do")
        return
    if found:
        note(f"resume {where}: found {found} of {n}, making {n - found}")
    size = read_header(store).image_size
    note(plan_line(config, size, n - found, workers, where))
    with progress_bar(spec.name, n, "verified", start=found, rate_unit="eps",
                      extra=("{task.fields[attempted]} attempted", "yield {task.fields[yield_pct]:.0f}%"),
                      attempted=0, yield_pct=0.0) as bar:

        def show(result, summary) -> None:
            if result.verified and summary.verified == 1 and summary.estimate is not None:
                say_estimate(config, size, summary.estimate)
            bar.update(summary.total_episodes, attempted=summary.attempted, yield_pct=100 * summary.yield_rate)

        summary = generate(config, store, n, workers=workers, backend=backend, pipelined=pipeline,
                           max_attempts=max_attempts, on_result=show)
    print_summary(summary, n)
    if summary.interrupted:
        err_console.print(f"interrupted: {summary.total_episodes} episodes are safe in {where}; continue with --resume")
        raise typer.Exit(130)
    if summary.total_episodes < n:
        err_console.print(f"stopped after {summary.attempted} attempts with {summary.total_episodes}/{n} episodes "
                          "(raise --max-attempts or check the expert)")
        raise typer.Exit(1)


def _dry_run(config, out: object, n: int, found: int, workers: int, zarr_format: Optional[int],
             max_attempts: Optional[int], exists_without_resume: bool) -> None:
    """``run --dry-run``: make one verified episode in a scratch store, print the plan for the whole
    run from it, delete the store. Nothing is written at ``out``. One local worker measures; the
    estimate divides by ``--workers``."""
    import shutil
    import tempfile

    from datagen.pipeline.factory import generate, prepare_output
    from datagen.store.header import read_header

    if found >= n:
        note(f"resume {out}: found {found} of {n}, nothing to do")
        return
    scratch = Path(tempfile.mkdtemp(prefix="datagen-dry-run-"))
    try:
        store = prepare_output(config, scratch / "dry-run.zarr", zarr_format=zarr_format)
        size = read_header(store).image_size
        note(plan_line(config, size, n - found, workers, out) + " (dry run: one episode in a scratch store)")
        with progress_bar("dry run", 1, "episodes", rate_unit="eps") as bar:
            summary = generate(config, store, 1, pipelined=False, max_attempts=max_attempts,
                               on_result=lambda result, s: bar.update(s.total_episodes))
        store.close()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if summary.interrupted:
        raise typer.Exit(130)
    if summary.estimate is None:
        err_console.print(f"dry run: no verified episode in {summary.attempted} attempts "
                          f"({', '.join(summary.failures)}); no estimate")
        raise typer.Exit(1)
    if found:
        note(f"resume {out}: found {found} of {n}, making {n - found}")
    say_estimate(config, size, summary.estimate.for_episodes(n - found, workers))
    if exists_without_resume:
        note(f"note: {out} exists: the run needs --resume (to continue it) or --overwrite (to replace it)")
    note(f"dry run: nothing was written to {out}")


@app.command()
def info(path: str = typer.Argument(..., help="A datagen store (a path or a store URL).")) -> None:
    """Episodes, steps, keys with shapes and dtypes, yield and size on disk."""
    from datagen.store.format import EpisodeStore
    from datagen.store.header import read_header
    from datagen.store.reader import drawn_values

    store = EpisodeStore.open(path)
    header = read_header(store)
    lengths = store.episode_lengths()
    head = Table(title=str(path), show_header=False)
    head.add_row("task", f"{header.task} ({header.env_id})")
    head.add_row("zarr format", str(store.zarr_format))
    head.add_row("episodes", str(store.n_episodes))
    length_range = f" (length {lengths.min()}-{lengths.max()}, mean {lengths.mean():.1f})" if len(lengths) else ""
    head.add_row("steps", f"{store.n_steps}{length_range}")
    if header.attempts:
        head.add_row("yield",
                     f"{store.n_episodes}/{header.attempts} = {100 * store.n_episodes / header.attempts:.1f} %")
    head.add_row("fps", str(header.fps))
    head.add_row("cameras", ", ".join(header.cameras) or "none")
    head.add_row("env kwargs", str(dict(header.env_kwargs)))
    if header.env_kwargs.get("randomize") or header.env_kwargs.get("rerandomize"):
        stored = store.n_episodes == 0 or drawn_values(store, 0) is not None
        head.add_row("drawn values", "per episode in meta/episode_randomization (datagen view shows them)" if stored
                     else "not stored (a store made before they were): recomputed from each seed")
    head.add_row("expert / noise", f"{header.expert} / {header.noise}")
    head.add_row("base seed", str(header.base_seed))
    head.add_row("size on disk", f"{store.size_bytes() / 2**20:.1f} MiB")
    out_console.print(head)
    keys = Table(title="data")
    for column in ("key", "shape", "dtype", "chunks"):
        keys.add_column(column)
    for key in store.data_keys():
        array = store.array(key)
        keys.add_row(key, str((store.n_steps, *array.shape[1:])), str(array.dtype), str(array.chunks))
    out_console.print(keys)
