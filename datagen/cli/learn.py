"""Commands for learners: ``eval`` (closed-loop evaluation of any policy) and ``dagger``."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any, Optional

import typer
from rich.markup import escape
from rich.table import Table

import datagen.cli.env_options as env_options
from datagen.cli.app import app, err_console, note, out_console, parse_options
from datagen.cli.progress import progress_bar
from datagen.errors import ConfigError


def _rollout_config(spec, policy: str, policy_arg: Optional[list[str]], obs_type: str, env_given: dict[str, Any],
                    seed: Optional[int], default_seed: int, record: bool):
    """The EvalConfig and first seed that ``eval`` and ``dagger`` build from the same options.

    Cameras default to the task's for pixel observations, to none otherwise (a state policy
    renders nothing unless asked)."""
    from datagen.pipeline.settings import EnvSettings
    from datagen.tools.evaluate import EvalConfig

    base_seed = default_seed if seed is None else seed
    if base_seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {base_seed}")
    env_given = dict(env_given)
    env_given.setdefault("cameras", spec.default_cameras if obs_type.startswith("pixels") else ())
    settings = EnvSettings.for_task(spec.name, obs_type=obs_type, **env_given)
    config = EvalConfig(env=settings, policy=policy, policy_args=parse_options(policy_arg, "--policy-arg"),
                        record=record)
    return config, base_seed


@app.command("eval")
def eval_policy(
    task: str = typer.Option(..., "--task", "-t", help="Task name (see `datagen list`)."),
    policy: str = typer.Option("expert", "--policy", "-p", help="expert, random, module:factory, file.py:factory or "
                                 "lerobot:PATH (a lerobot-train pretrained_model folder)."),
    policy_arg: Optional[list[str]] = typer.Option(None, "--policy-arg", "-a",
                                                   help="KEY=VALUE for the policy factory (repeatable)."),
    n: int = typer.Option(50, "--n", "-n", help="Rollouts (one per seed)."),
    seed: Optional[int] = typer.Option(None, "--seed",
                                       help="First seed (default 1000000: disjoint from `datagen run`'s seeds)."),
    workers: int = typer.Option(1, "--workers", "-w", help="Worker processes."),
    obs_type: str = typer.Option("environment_state_agent_pos", "--obs-type", help="Observation type the policy gets."),
    cameras: Optional[str] = typer.Option(None, "--cameras", help="Cameras of pixel observations (default the "
                                          "task's; none for state observations)."),
    image_size: Optional[str] = env_options.IMAGE_SIZE,
    mode: Optional[str] = env_options.MODE,
    image_quality: Optional[str] = env_options.IMAGE_QUALITY,
    randomize: Optional[str] = env_options.RANDOMIZE,
    depth: Optional[bool] = env_options.DEPTH,
    noise: Optional[float] = env_options.NOISE,
    record_until: Optional[str] = env_options.RECORD_UNTIL,
    expert_option: Optional[list[str]] = env_options.EXPERT_OPTION,
    task_option: Optional[list[str]] = env_options.TASK_OPTION,
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Store every rollout (with expert labels) here."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out store."),
    video: Optional[Path] = typer.Option(None, "--video", help="All rollouts in one captioned mp4."),
    video_camera: Optional[str] = typer.Option(None, "--video-camera",
                                               help="Camera of the video (default the task's first)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Roll a policy out on unseen seeds: success rate (95 % Wilson interval), return, reward stages."""
    from datagen.pipeline.checks import check_gl, check_seeds
    from datagen.pipeline.config import GenerationConfig
    from datagen.pipeline.factory import store_header, validate_config
    from datagen.pipeline.workers import check_workers
    from datagen.store.format import OVERWRITE_HINT, EpisodeStore
    from datagen.tools.evaluate import EVAL_BASE_SEED, evaluate
    from datagen.tools.policies import check_policy_env, load_policy
    from datagen.tools.rollout_video import RolloutVideo, require_video_extra
    from envs.registry import get_task

    spec = get_task(task)
    if n < 1:
        raise ConfigError(f"--n must be at least 1, got {n}")
    check_workers(workers)
    given = env_options.given_env_options(cameras, image_size, mode, image_quality, randomize, depth, noise,
                                          record_until, expert_option, task_option)
    config, base_seed = _rollout_config(spec, policy, policy_arg, obs_type, given, seed, EVAL_BASE_SEED,
                                        record=out is not None)
    check_seeds(base_seed, n, what="rollouts")
    if video is not None:
        check_gl("--video needs", "without --video")  # it renders a camera, whatever the policy observes
        config = replace(config, video_camera=video_camera or spec.default_cameras[0])
    generation = GenerationConfig(config.env, base_seed=base_seed)
    described = validate_config(generation)  # cameras, sizes, mode: refused before anything is written
    checked = load_policy(policy, spec, config.policy_args)  # an unimportable policy is refused before any output,
    check_policy_env(checked, config.env)  # and so is one whose inputs this env's observations lack
    if video is not None:
        require_video_extra()  # (before the --out store exists)
    store = None
    if out is not None:
        header = store_header(generation, described, kind="eval", policy=policy, policy_args=config.policy_args,
                              obs_type=obs_type, eval_seeds=[base_seed, base_seed + n - 1])
        store = EpisodeStore.create(out, header.to_attrs(), overwrite=overwrite, exists_hint=OVERWRITE_HINT)
    writer = RolloutVideo(video, described["fps"]) if video is not None else None
    try:
        with progress_bar(f"eval {spec.name}", n, "rollouts", extra=("success {task.fields[rate]:.0f}%",),
                          rate=0.0) as bar:

            def show(outcome, outcomes) -> None:
                bar.update(len(outcomes), rate=100 * sum(o.success for o in outcomes) / len(outcomes))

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


@app.command()
def dagger(
    task: str = typer.Option(..., "--task", "-t", help="Task name (see `datagen list`)."),
    policy: str = typer.Option(..., "--policy", "-p",
                               help="Round 0's policy: expert, random, module:factory or file.py:factory."),
    policy_arg: Optional[list[str]] = typer.Option(None, "--policy-arg", "-a",
                                                   help="KEY=VALUE for the policy factory (repeatable)."),
    train: str = typer.Option(..., "--train", help="module:fn or file.py:fn called as fn(store_path) after each "
                              "round; returns the next policy."),
    rounds: int = typer.Option(3, "--rounds", "-r", help="DAgger rounds."),
    episodes: int = typer.Option(10, "--episodes", "-e", help="Rollouts per round."),
    beta: Optional[str] = typer.Option(None, "--beta", help="Per-round probability of executing the expert, "
                                       "e.g. 1,0.5,0.25 (default halves from 1)."),
    out: Path = typer.Option(..., "--out", "-o", help="The store every round appends to."),
    seed: Optional[int] = typer.Option(None, "--seed", help="First seed (default 500000)."),
    obs_type: str = typer.Option("environment_state_agent_pos", "--obs-type", help="Observation type the policy gets."),
    cameras: Optional[str] = typer.Option(None, "--cameras", help="Cameras of pixel observations (default the "
                                          "task's; none for state observations)."),
    image_size: Optional[str] = env_options.IMAGE_SIZE,
    mode: Optional[str] = env_options.MODE,
    image_quality: Optional[str] = env_options.IMAGE_QUALITY,
    randomize: Optional[str] = env_options.RANDOMIZE,
    depth: Optional[bool] = env_options.DEPTH,
    noise: Optional[float] = env_options.NOISE,
    record_until: Optional[str] = env_options.RECORD_UNTIL,
    expert_option: Optional[list[str]] = env_options.EXPERT_OPTION,
    task_option: Optional[list[str]] = env_options.TASK_OPTION,
    resume: bool = typer.Option(False, "--resume",
                                help="Continue a store after a crash (retrains, then finishes the round)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing store."),
) -> None:
    """DAgger: roll out, label every visited state with the expert, append, retrain; failures are kept."""
    from datagen.pipeline.checks import check_seeds
    from datagen.pipeline.config import GenerationConfig
    from datagen.pipeline.factory import check_same_run, store_header, validate_config
    from datagen.store.format import EpisodeStore
    from datagen.store.header import read_header
    from datagen.tools.dagger import DAGGER_BASE_SEED, call_train_hook, load_train_hook, parse_betas, run_dagger
    from datagen.tools.policies import load_policy
    from envs.registry import get_task

    spec = get_task(task)
    betas = parse_betas(beta, rounds)
    if episodes < 1:
        raise ConfigError(f"--episodes must be at least 1, got {episodes}")
    given = env_options.given_env_options(cameras, image_size, mode, image_quality, randomize, depth, noise,
                                          record_until, expert_option, task_option)
    config, base_seed = _rollout_config(spec, policy, policy_arg, obs_type, given, seed, DAGGER_BASE_SEED, record=True)
    check_seeds(base_seed, len(betas) * episodes, what="rollouts")
    hook = load_train_hook(train)
    first_policy = load_policy(policy, spec, config.policy_args)
    generation = GenerationConfig(config.env, base_seed=base_seed)
    header = store_header(generation, validate_config(generation), kind="dagger", policy=policy,
                          policy_args=config.policy_args, train=train, obs_type=obs_type, dagger_episodes=episodes)
    if resume and out.exists():
        store = EpisodeStore.open(out, mode="r+")
        check_same_run(out, read_header(store), header, extra_keys=("dagger_episodes", "obs_type"))
    else:
        store = EpisodeStore.create(out, header.to_attrs(), overwrite=overwrite)

    successes: dict[int, int] = {}

    def show(round_index: int, outcome) -> None:
        successes[round_index] = successes.get(round_index, 0) + int(outcome.success)
        bar.advance(1, round=round_index, successes=successes[round_index])

    def retrain(path, round_index: int):
        note(f"dagger: training on {path} for round {round_index} (--train {train})")
        return call_train_hook(hook, train, path, round_index)

    with progress_bar(f"dagger {spec.name}", len(betas) * episodes, "episodes", start=store.n_episodes,
                      rate_unit="eps", extra=("round {task.fields[round]}",
                                              "{task.fields[successes]} successes in the round"),
                      round=min(store.n_episodes // episodes, len(betas) - 1), successes=0) as bar:
        reports = run_dagger(config, store, episodes, betas, retrain, base_seed=base_seed, first_policy=first_policy,
                             on_episode=show)
    table = Table(title=f"datagen dagger {spec.name} -> {out}")
    for column in ("round", "success", "95 % CI", "mean return"):
        table.add_column(column)
    for report in reports:
        s = report.summary()
        low, high = s["success_ci95"]
        table.add_row(escape(report.policy), f"{s['successes']}/{s['n']}", f"{100 * low:.0f}-{100 * high:.0f} %",
                      f"{s['return_mean']:.2f}")
    out_console.print(table)
    out_console.print(f"{store.n_episodes} episodes ({store.n_steps} labelled steps) in {out}")
