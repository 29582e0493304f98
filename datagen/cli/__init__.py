"""The ``datagen`` command line: list, run, info, verify (and view / video)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from datagen.errors import ConfigError, DatagenError
from envs.errors import TaskConfigError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Scripted-expert data factory for MuJoCo imitation-learning tasks.",
)
# Piped output gets a wide fixed width so tables are not folded into unreadable columns.
out_console = Console(width=None if sys.stdout.isatty() else 200)
err_console = Console(stderr=True)


def parse_cameras(text: Optional[str], default: tuple[str, ...]) -> tuple[str, ...]:
    """``"top,angle"`` -> ("top", "angle"); ``"none"`` -> (); None -> the task's default."""
    if text is None:
        return default
    if text.strip().lower() == "none":
        return ()
    cameras = tuple(c.strip() for c in text.split(",") if c.strip())
    if not cameras:
        raise ConfigError("--cameras needs camera names separated by commas, or 'none'")
    return cameras


def parse_options(pairs: Optional[list[str]], flag: str = "--expert-option") -> dict[str, Any]:
    """``["choice_noise=0.3", "name=x"]`` -> {"choice_noise": 0.3, "name": "x"} (JSON values, else strings)."""
    options: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{flag} must look like KEY=VALUE, got {pair!r}")
        try:
            options[key.strip()] = json.loads(text)
        except json.JSONDecodeError:
            options[key.strip()] = text
    return options


def parse_image_size(text: Optional[str]) -> Optional[tuple[int, int]]:
    """``"480x640"`` (height x width) -> (480, 640)."""
    if text is None:
        return None
    try:
        height, width = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--image-size must look like HEIGHTxWIDTH (e.g. 480x640), got {text!r}") from None
    if height < 1 or width < 1:
        raise ConfigError(f"--image-size must be positive, got {text!r}")
    return height, width


@app.command("list")
def list_tasks() -> None:
    """List the tasks with robot, action/observation shapes, fps and cameras."""
    from datagen.pipeline.config import recording_env
    from envs.registry import TASKS
    from experts import expert_options

    table = Table(title="mujoco-datagen tasks")
    columns = ("task", "gym id", "robot / scene", "action", "agent_pos", "env state", "fps", "steps", "cameras",
               "expert options")
    for column in columns:
        table.add_column(column)
    for spec in TASKS.values():
        try:
            env = recording_env(spec, spec.default_cameras)
            options = ", ".join(f"{k}={v}" for k, v in expert_options(spec).items()) or "-"
        except Exception as exc:  # keep listing the others; say why this one is unavailable
            table.add_row(spec.name, spec.env_id, spec.robot, escape(f"unavailable: {exc}"), *[""] * 6)
            continue
        base = env.unwrapped
        table.add_row(
            spec.name, spec.env_id, spec.robot, _space_shape(env.action_space),
            str(base.agent_pos().shape[0]), str(base.environment_state().shape[0]),
            str(base.metadata["render_fps"]), str(env.spec.max_episode_steps),
            ", ".join(f"[b]{c}[/b]" if c in spec.default_cameras else c for c in base.available_cameras()),
            options,
        )
        env.close()
    out_console.print(table)
    out_console.print("Default cameras in bold.")


def _space_shape(space) -> str:
    from gymnasium import spaces

    if isinstance(space, spaces.MultiDiscrete):
        return escape(f"MultiDiscrete{space.nvec.tolist()}")  # brackets would read as rich markup
    return f"Box{tuple(space.shape)}"


@app.command()
def run(
    task: str = typer.Option(..., "--task", "-t", help="Task name (see `datagen list`)."),
    n: int = typer.Option(10, "--n", "-n", help="Verified episodes to store."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output store (default data/<task>.zarr)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Base seed: attempt k uses seed + k (default 0)."),
    workers: int = typer.Option(1, "--workers", "-w", help="Worker processes."),
    backend: str = typer.Option("local", "--backend", help="local or ray."),
    cameras: Optional[str] = typer.Option(None, "--cameras", help="Comma-separated cameras, or 'none' (state only)."),
    image_size: Optional[str] = typer.Option(None, "--image-size", help="HEIGHTxWIDTH, e.g. 480x640."),
    mode: Optional[str] = typer.Option(None, "--mode", help="Initial states: random (default) or fixed."),
    noise: Optional[float] = typer.Option(None, "--noise", help="Execution noise sigma (action units); clean labels kept."),
    depth: bool = typer.Option(False, "--depth", help="Also store depth images (metres)."),
    image_quality: Optional[str] = typer.Option(None, "--image-quality", help="scene (default), fast (no shadows) or high (4x MSAA)."),
    zarr_format: int = typer.Option(3, "--zarr-format", help="3 (default) or 2 for readers pinned to zarr<3."),
    image_codec: Optional[str] = typer.Option(None, "--image-codec", help="lz4 (default, fast writes) or zstd (about 40 % smaller)."),
    resume: bool = typer.Option(False, "--resume", help="Continue an existing store up to N episodes."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing store."),
    max_attempts: Optional[int] = typer.Option(None, "--max-attempts", help="Give up after this many attempts (default 10 N + 20)."),
    expert_option: Optional[list[str]] = typer.Option(None, "--expert-option", "-x", help="KEY=VALUE for the expert (repeatable; `datagen list` shows them)."),
) -> None:
    """Generate N open-loop-verified expert episodes into a zarr store.

    With --resume, settings not given on the command line are taken from the store."""
    from datagen.pipeline.config import GenerationConfig
    from datagen.pipeline.factory import check_run_settings, generate, prepare_output
    from datagen.store.format import EpisodeStore
    from envs.registry import get_task

    spec = get_task(task)
    check_run_settings(n, workers, backend, max_attempts)
    out = out or Path("data") / f"{spec.name}.zarr"
    stored = EpisodeStore.open(out).attrs if resume and out.exists() else {}
    stored_kwargs = stored.get("env_kwargs", {})
    env_kwargs = {
        "mode": mode or stored_kwargs.get("mode", "random"),
        "image_quality": image_quality or stored_kwargs.get("image_quality", "scene"),
    }
    size = parse_image_size(image_size)
    if size is not None:
        env_kwargs["image_size"] = list(size)
    elif "image_size" in stored_kwargs:
        env_kwargs["image_size"] = stored_kwargs["image_size"]
    config = GenerationConfig(
        task=spec.name, env_kwargs=env_kwargs,
        cameras=parse_cameras(cameras, tuple(stored.get("cameras", spec.default_cameras))),
        depth=depth or bool(stored.get("depth", False)),
        noise=noise if noise is not None else float(stored.get("noise", 0.0)),
        base_seed=seed if seed is not None else int(stored.get("base_seed", 0)),
        image_codec=image_codec or stored.get("image_codec", "lz4"),
        expert_options={**stored.get("expert_options", {}), **parse_options(expert_option)},
    )
    store = prepare_output(config, out, resume=resume, overwrite=overwrite, zarr_format=zarr_format)
    progress = Progress(
        TextColumn(f"[bold]{spec.name}[/bold]"), BarColumn(), TextColumn("{task.completed}/{task.total} verified"),
        TextColumn("{task.fields[attempted]} attempted"), TextColumn("yield {task.fields[yield_pct]:.0f}%"),
        TextColumn("{task.fields[rate]:.1f} eps/min"), TimeElapsedColumn(), TimeRemainingColumn(),
        console=err_console,
    )
    with progress:
        bar = progress.add_task("run", total=n, attempted=0, yield_pct=0.0, rate=0.0)

        log_every = max(1, n // 20)  # a log file (no terminal) gets ~20 plain progress lines

        def show(result, summary) -> None:
            progress.update(bar, completed=summary.total_episodes, attempted=summary.attempted,
                            yield_pct=100 * summary.yield_rate, rate=summary.episodes_per_minute)
            if not err_console.is_terminal and result.verified and summary.total_episodes % log_every == 0:
                err_console.print(f"{summary.total_episodes}/{n} verified, {summary.attempted} attempted, "
                                  f"yield {100 * summary.yield_rate:.0f} %, {summary.episodes_per_minute:.1f} episodes/min")

        summary = generate(config, store, n, workers=workers, backend=backend,
                           max_attempts=max_attempts, on_result=show)
    _print_summary(summary, n)
    if summary.interrupted:
        err_console.print(f"interrupted: {summary.total_episodes} episodes are safe in {out}; continue with --resume")
        raise typer.Exit(130)
    if summary.total_episodes < n:
        err_console.print(f"stopped after {summary.attempted} attempts with {summary.total_episodes}/{n} episodes "
                          "(raise --max-attempts or check the expert)")
        raise typer.Exit(1)


def _print_summary(summary, n: int) -> None:
    table = Table(title=f"datagen run -> {summary.out}", show_header=False)
    table.add_row("episodes in store", f"{summary.total_episodes} / {n}")
    table.add_row("verified / attempted (this run)", f"{summary.verified} / {summary.attempted}")
    table.add_row("yield", f"{100 * summary.yield_rate:.1f} %")
    table.add_row("steps stored", str(summary.steps))
    table.add_row("wall time", f"{summary.seconds:.1f} s")
    table.add_row("episodes / minute", f"{summary.episodes_per_minute:.1f}")
    for reason, count in summary.failures.most_common():
        table.add_row("rejected", f"{count} x {reason}")
    out_console.print(table)


@app.command()
def info(path: Path = typer.Argument(..., help="A datagen store.")) -> None:
    """Episodes, steps, keys with shapes and dtypes, yield and size on disk."""
    from datagen.store.format import EpisodeStore

    store = EpisodeStore.open(path)
    attrs = store.attrs
    lengths = store.episode_lengths()
    head = Table(title=str(path), show_header=False)
    head.add_row("task", f"{attrs.get('task')} ({attrs.get('env_id')})")
    head.add_row("zarr format", str(store.zarr_format))
    head.add_row("episodes", str(store.n_episodes))
    head.add_row("steps", f"{store.n_steps}" + (f" (length {lengths.min()}-{lengths.max()}, mean {lengths.mean():.1f})" if len(lengths) else ""))
    attempts = attrs.get("attempts")
    if attempts:
        head.add_row("yield", f"{store.n_episodes}/{attempts} = {100 * store.n_episodes / attempts:.1f} %")
    head.add_row("fps", str(attrs.get("fps")))
    head.add_row("cameras", ", ".join(attrs.get("cameras", [])) or "none")
    head.add_row("env kwargs", str(attrs.get("env_kwargs")))
    head.add_row("expert / noise", f"{attrs.get('expert')} / {attrs.get('noise')}")
    head.add_row("base seed", str(attrs.get("base_seed")))
    head.add_row("size on disk", f"{store.size_bytes() / 2**20:.1f} MiB")
    out_console.print(head)
    keys = Table(title="data")
    for column in ("key", "shape", "dtype", "chunks"):
        keys.add_column(column)
    for key in store.data_keys():
        array = store.array(key)
        keys.add_row(key, str((store.n_steps, *array.shape[1:])), str(array.dtype), str(array.chunks))
    out_console.print(keys)


@app.command()
def verify(
    path: Path = typer.Argument(..., help="A datagen store."),
    episode: Optional[list[int]] = typer.Option(None, "--episode", "-e", help="Only these episodes (repeatable)."),
    images: bool = typer.Option(False, "--images", help="Also re-render and compare the stored frames."),
) -> None:
    """Replay every stored episode from its seed and actions; exit 1 on any mismatch."""
    from datagen.tools.verify import verify_store

    failures = []

    def report(check) -> None:
        if not check.ok:
            failures.append(check)
            err_console.print(f"episode {check.index} (seed {check.seed}): {check.reason}")

    checks = verify_store(path, episode, images=images, on_check=report)
    out_console.print(f"verified {len(checks) - len(failures)}/{len(checks)} episodes of {path}")
    if failures:
        raise typer.Exit(1)


@app.command()
def view(
    path: Path = typer.Argument(..., help="A datagen store."),
    episode: Optional[list[int]] = typer.Option(None, "--episode", "-e", help="Episodes to show (repeatable; default the first)."),
    save: Optional[Path] = typer.Option(None, "--save", help="Write an .rrd file instead of opening a viewer."),
    serve: bool = typer.Option(False, "--serve", help="Serve the web viewer (for a remote machine); Ctrl-C stops."),
    images: str = typer.Option("jpeg", "--images", help="How camera frames are logged: jpeg, png or raw."),
    follow: bool = typer.Option(False, "--follow", "-f", help="Keep logging episodes as a running `datagen run` commits them."),
) -> None:
    """Replay episodes in rerun: the 3-D scene from the physics state, cameras, state/action plots."""
    from datagen.viz.viewer import view_store

    def report(log) -> None:
        err_console.print(f"episode {log.index}: {log.frames} frames logged in {log.seconds:.2f} s")

    view_store(path, episode, save=save, serve=serve, codec=images, follow=follow, on_episode=report)
    if save is not None:
        out_console.print(f"wrote {save} ({save.stat().st_size / 2**20:.1f} MiB); open it with `rerun {save}`")


@app.command()
def video(
    path: Path = typer.Argument(..., help="A datagen store."),
    episode: int = typer.Option(0, "--episode", "-e", help="Episode index (negative counts from the end)."),
    camera: str = typer.Option(..., "--camera", "-c", help="A stored camera (see `datagen info`)."),
    out: Path = typer.Option(..., "--out", "-o", help="Output video, e.g. ep.mp4."),
    fps: Optional[float] = typer.Option(None, "--fps", help="Frame rate (default the store's fps)."),
) -> None:
    """Write one camera of one episode to a video file."""
    from datagen.tools.video import write_video

    frames = write_video(path, episode, camera, out, fps=fps)
    out_console.print(f"wrote {out}: {frames} frames of {camera}, episode {episode}")


@app.command()
def render(
    path: Path = typer.Argument(..., help="Source datagen store (left unchanged)."),
    out: Path = typer.Option(..., "--out", "-o", help="New store with the re-rendered images."),
    cameras: str = typer.Option(..., "--cameras", help="Comma-separated cameras to render."),
    image_size: Optional[str] = typer.Option(None, "--image-size", help="HEIGHTxWIDTH (default the source's)."),
    depth: bool = typer.Option(False, "--depth", help="Also render depth (metres)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output store."),
) -> None:
    """Re-render camera streams from the stored physics states (no re-simulation)."""
    from datagen.tools.render import render_store

    chosen = parse_cameras(cameras, ())
    if not chosen:
        raise ConfigError("--cameras must name at least one camera")
    store = render_store(path, out, chosen, parse_image_size(image_size), depth=depth, overwrite=overwrite,
                         on_episode=lambda k: err_console.print(f"episode {k} rendered"))
    out_console.print(f"wrote {out}: {store.n_episodes} episodes, cameras {', '.join(chosen)}")


@app.command()
def export(
    path: Path = typer.Argument(..., help="A datagen store."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder (a .zarr path for diffusion-policy)."),
    format: str = typer.Option("hdf5", "--format", help="hdf5 (ACT), lerobot (LeRobotDataset v3.0) or "
                               "diffusion-policy (zarr v2 ReplayBuffer)."),
    cameras: Optional[str] = typer.Option(None, "--cameras", help="Cameras to export (default: all stored)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing export of this format."),
    video_codec: str = typer.Option("av1", "--video-codec", help="lerobot videos: av1 or h264."),
    images: str = typer.Option("video", "--images", help="lerobot cameras: video (mp4) or image (lossless PNG)."),
    episode_length: Optional[int] = typer.Option(None, "--episode-length", help="hdf5: pad every episode to "
                                                 "this many steps (default: the task's max episode steps)."),
    task_description: Optional[str] = typer.Option(None, "--task-description",
                                                   help="lerobot: the natural-language task string."),
) -> None:
    """Export a store so ACT, LeRobot or Diffusion Policy read it with their own loaders."""
    from datagen.tools.export import ExportOptions
    from datagen.tools.export import export as run_export

    chosen = parse_cameras(cameras, ()) if cameras is not None else None
    options = ExportOptions(cameras=chosen, video_codec=video_codec, images=images,
                            episode_length=episode_length, task_description=task_description)
    progress = Progress(TextColumn(f"export {format}"), BarColumn(), TextColumn("{task.completed}/{task.total} frames"),
                        TimeElapsedColumn(), TimeRemainingColumn(), console=err_console)

    def start(total: int):  # called once the checks passed: errors print without a bar
        progress.start()
        bar = progress.add_task("export", total=total)
        return lambda n: progress.advance(bar, n)

    try:
        report = run_export(path, out, format, options, overwrite=overwrite, on_start=start)
    finally:
        if progress.live.is_started:
            progress.stop()
    out_console.print(f"wrote {report.episodes} episodes ({report.frames} frames) to {report.out}: "
                      f"{report.frames_per_second:.0f} frames/s, {report.bytes_per_frame / 1024:.1f} KiB/frame")


@app.command("eval")
def eval_policy(
    task: str = typer.Option(..., "--task", "-t", help="Task name (see `datagen list`)."),
    policy: str = typer.Option("expert", "--policy", "-p", help="expert, random, module:factory or file.py:factory."),
    policy_arg: Optional[list[str]] = typer.Option(None, "--policy-arg", "-a", help="KEY=VALUE for the policy factory (repeatable)."),
    n: int = typer.Option(50, "--n", "-n", help="Rollouts (one per seed)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="First seed (default 1000000: disjoint from `datagen run`'s seeds)."),
    workers: int = typer.Option(1, "--workers", "-w", help="Worker processes."),
    obs_type: str = typer.Option("environment_state_agent_pos", "--obs-type", help="Observation type the policy gets."),
    cameras: Optional[str] = typer.Option(None, "--cameras", help="Cameras of pixel observations (default the task's)."),
    image_size: Optional[str] = typer.Option(None, "--image-size", help="HEIGHTxWIDTH of pixel observations."),
    mode: str = typer.Option("random", "--mode", help="Initial states: random or fixed."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Store every rollout (with expert labels) here."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out store."),
    video: Optional[Path] = typer.Option(None, "--video", help="All rollouts in one captioned mp4."),
    video_camera: Optional[str] = typer.Option(None, "--video-camera", help="Camera of the video (default the task's first)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Roll a policy out on unseen seeds: success rate (95 % Wilson interval), return, reward stages."""
    from datagen.pipeline.config import GenerationConfig
    from datagen.pipeline.factory import store_attrs, validate_config
    from datagen.pipeline.workers import check_workers
    from datagen.store.format import EpisodeStore
    from datagen.tools.evaluate import EVAL_BASE_SEED, EvalConfig, evaluate
    from datagen.tools.policies import load_policy
    from datagen.tools.rollout_video import RolloutVideo
    from envs.registry import get_task

    spec = get_task(task)
    if n < 1:
        raise ConfigError(f"--n must be at least 1, got {n}")
    check_workers(workers)
    base_seed = EVAL_BASE_SEED if seed is None else seed
    if base_seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {base_seed}")
    env_kwargs: dict[str, Any] = {"mode": mode}
    size = parse_image_size(image_size)
    if size is not None:
        env_kwargs["image_size"] = list(size)
    pixels = obs_type.startswith("pixels")
    config = EvalConfig(
        task=spec.name, policy=policy, policy_args=parse_options(policy_arg, "--policy-arg"), obs_type=obs_type,
        cameras=parse_cameras(cameras, spec.default_cameras if pixels else ()), env_kwargs=env_kwargs,
        record=out is not None, video_camera=(video_camera or spec.default_cameras[0]) if video else None,
    )
    generation = GenerationConfig(task=spec.name, env_kwargs=env_kwargs, cameras=config.cameras, base_seed=base_seed)
    described = validate_config(generation)  # cameras, sizes, mode: refused before anything is written
    load_policy(policy, spec, config.policy_args)  # an unimportable policy is refused before any output
    store = None
    if out is not None:
        attrs = {**store_attrs(generation, described), "kind": "eval", "policy": policy,
                 "policy_args": config.policy_args, "obs_type": obs_type, "eval_seeds": [base_seed, base_seed + n - 1]}
        store = EpisodeStore.create(out, attrs, overwrite=overwrite)
    writer = RolloutVideo(video, described["fps"]) if video is not None else None
    progress = Progress(TextColumn(f"[bold]eval {spec.name}[/bold]"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                        TextColumn("success {task.fields[rate]:.0f}%"), TimeElapsedColumn(), TimeRemainingColumn(),
                        console=err_console)
    try:
        with progress:
            bar = progress.add_task("eval", total=n, rate=0.0)

            def show(outcome, outcomes) -> None:
                rate = 100 * sum(o.success for o in outcomes) / len(outcomes)
                progress.update(bar, completed=len(outcomes), rate=rate)

            report = evaluate(config, n, base_seed, workers=workers, store=store, video=writer, on_outcome=show)
    finally:
        if writer is not None:
            writer.close()
    summary = report.summary()
    if as_json:
        print(json.dumps(summary))
    else:
        _print_eval(summary)
    if out is not None:
        err_console.print(f"stored {n} rollouts in {out} (open them with `datagen view {out} -e K`)")


def _print_eval(summary: dict[str, Any]) -> None:
    low, high = summary["success_ci95"]
    table = Table(title=f"datagen eval {summary['task']} -- policy {escape(summary['policy'])}", show_header=False)
    table.add_row("rollouts (seeds)", f"{summary['n']} ({summary['seeds'][0]}..{summary['seeds'][1]})")
    table.add_row("success", f"{summary['successes']}/{summary['n']} = {100 * summary['success_rate']:.1f} % "
                             f"(95 % CI {100 * low:.1f}-{100 * high:.1f} %)")
    table.add_row("return", f"{summary['return_mean']:.2f} +- {summary['return_std']:.2f}")
    table.add_row("final reward", f"{summary['final_reward_mean']:.2f} +- {summary['final_reward_std']:.2f}")
    table.add_row("final stage: rollouts", ", ".join(f"{k}: {v}" for k, v in summary["final_stage_counts"].items()))
    table.add_row("mean length", f"{summary['length_mean']:.1f} steps")
    out_console.print(table)


def main() -> None:
    """Console entry point: user errors become one line on stderr and exit code 2."""
    try:
        app()
    except (DatagenError, TaskConfigError) as exc:  # anything else is a bug: traceback, exit 1
        print(f"datagen: error: {exc}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
