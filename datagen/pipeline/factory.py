"""``datagen run``: turn expert attempts into a store of verified episodes."""

from __future__ import annotations

import collections
import dataclasses
import datetime
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from datagen.errors import ConfigError, StoreError, StoreWriteError
from datagen.pipeline.attempt import AttemptResult
from datagen.pipeline.checks import attempt_budget, check_gl, check_seeds
from datagen.pipeline.config import GenerationConfig
from datagen.pipeline.plan import RunEstimate
from datagen.pipeline.settings import EnvSettings
from datagen.pipeline.sinks import EpisodeSink, Sharded, ShardSink, SpoolSink
from datagen.pipeline.workers import check_workers, iter_attempts
from datagen.pipeline.writer import QUEUE_DEPTH, BackgroundWriter
from datagen.store import durable, remote
from datagen.store.format import IMAGE_CODECS, EpisodeStore, chunk_rows
from datagen.store.header import StoreHeader, read_header
from datagen.store.sharded import ShardedDataset, is_sharded
from envs.base import task_env
from experts import expert_options, make_expert

#: Share of the available memory one worker's per-episode frame buffers may take.
FRAME_MEMORY_SHARE = 0.5


@dataclass
class RunSummary:
    """What one ``datagen run`` did."""

    out: remote.Location
    verified: int = 0  # stored by this run
    attempted: int = 0  # tried by this run
    total_episodes: int = 0  # in the store afterwards
    steps: int = 0
    seconds: float = 0.0
    failures: collections.Counter = field(default_factory=collections.Counter)
    interrupted: bool = False
    #: Measured on this run's first verified episode, once it is committed (the plan line's numbers).
    estimate: RunEstimate | None = None
    bytes_added: int | None = None  # what this run added to the store on disk (set when it returns)

    @property
    def yield_rate(self) -> float:
        """Verified / attempted in this run."""
        return self.verified / self.attempted if self.attempted else 0.0

    @property
    def episodes_per_minute(self) -> float:
        """Verified episodes per minute of wall time."""
        return 60.0 * self.verified / self.seconds if self.seconds else 0.0


def validate_config(config: GenerationConfig, workers: int = 1, streamed: bool = False) -> dict[str, Any]:
    """Check task, cameras and sizes by building the env once; returns its description.

    The settings checked their own values when built (:class:`EnvSettings`); ``streamed``: frames
    go to the store in blocks (``datagen run``) rather than whole episodes."""
    spec, settings = config.spec, config.env
    if config.base_seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {config.base_seed}")
    if config.image_codec not in IMAGE_CODECS:
        raise ConfigError(f"--image-codec must be one of {', '.join(IMAGE_CODECS)}, got {config.image_codec!r}")
    make_expert(spec, settings.expert_options)  # refuse unknown or out-of-range options before a store exists
    if settings.cameras:
        check_gl()  # a backend that cannot render would fail at the first frame, after the store exists
    env = settings.recording_env()
    base = task_env(env)
    _check_frame_memory(settings, base.image_size, spec.max_episode_steps, workers, streamed)
    described = {
        "fps": base.metadata["render_fps"],
        "image_size": list(base.image_size),
        "action_space": str(env.action_space),
        "max_episode_steps": env.spec.max_episode_steps if env.spec else None,
        "physics_state_size": int(base.get_physics_state().shape[0]),
    }
    env.close()
    return described


def check_run_settings(n: int, workers: int, backend: str, max_attempts: int | None,
                       pipelined: bool | None = None, seed: int | None = None) -> None:
    """Refuse impossible run settings before any store exists (``seed``: the one given, if any)."""
    if n < 1:
        raise ConfigError(f"--n must be at least 1, got {n}")
    if max_attempts is not None and max_attempts < 1:
        raise ConfigError(f"--max-attempts must be at least 1, got {max_attempts}")
    check_workers(workers, backend, pipelined)
    if seed is not None:
        check_seeds(seed, attempt_budget(n, max_attempts), what="attempts (--max-attempts, default 10 N + 20)")


def _available_memory_bytes() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None  # not Linux: no check


def _check_frame_memory(settings: EnvSettings, image_size: tuple[int, int], max_steps: int, workers: int,
                        streamed: bool) -> None:
    """Refuse a run whose frame buffers (all workers together) could not fit in the memory available now.

    Streamed, a worker holds one block of frames per camera being rendered plus the writer's queue;
    otherwise whole episodes."""
    height, width = image_size
    per_step = len(settings.cameras) * height * width * (3 + (4 if settings.depth else 0))
    rows = min(max_steps, chunk_rows((height, width, 3), 1) * (QUEUE_DEPTH + 1)) if streamed else max_steps
    needed = per_step * rows * workers
    available = _available_memory_bytes()
    if per_step and available is not None and needed > FRAME_MEMORY_SHARE * available:
        raise ConfigError(f"--image-size {height}x{width} with {len(settings.cameras)} camera(s) and {workers} "
                          f"worker(s) needs up to {needed / 2**30:.1f} GiB of frame buffers; "
                          f"{available / 2**30:.1f} GiB is available")


def store_header(config: GenerationConfig, described: dict[str, Any], **extra: Any) -> StoreHeader:
    """The header a new store gets: the run's settings, the env's description, package versions.

    ``extra``: root attributes of other writers (``kind`` for eval and dagger stores, their policy...)."""
    spec, settings = config.spec, config.env
    versions = {pkg: _version(pkg) for pkg in ("mujoco-datagen", "mujoco", "mink", "numpy", "zarr", "gymnasium")}
    kind = extra.pop("kind", "run")
    return StoreHeader(
        task=config.task, env_id=spec.env_id, env_kwargs=settings.env_kwargs(), cameras=settings.cameras,
        depth=settings.depth, expert=spec.expert, expert_options=expert_options(spec, settings.expert_options),
        noise=settings.noise, base_seed=config.base_seed, image_codec=config.image_codec,
        record_until=settings.record_until, fps=described["fps"], image_size=tuple(described["image_size"]),
        action_space=described["action_space"], max_episode_steps=described["max_episode_steps"],
        physics_state_size=described["physics_state_size"], versions=versions,
        created=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"), kind=kind, extra=extra,
    )


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "unknown"


def resolve_config(task: str, env_options: Mapping[str, Any], run_options: Mapping[str, Any],
                   stored: StoreHeader | None = None, where: object = "the store") -> GenerationConfig:
    """The one place a run's settings are decided: the task's defaults (a new store) or the store's
    own settings (``stored``, on resume), with the options given on the command line on top.

    On resume, a given option that disagrees with the store is refused (the store would mix two
    kinds of episodes); options not given are taken from the store. ``expert_options`` and
    ``task_options`` given are merged into the stored ones."""
    if stored is None:
        return GenerationConfig(EnvSettings.for_task(task, **env_options), **run_options)
    if stored.task != task:
        raise StoreError(f"cannot resume {where}: its task is {stored.task!r}, this run asks {task!r}")
    recorded = GenerationConfig(EnvSettings.from_header(stored), base_seed=stored.base_seed,
                                image_codec=stored.image_codec)
    env_options = dict(env_options)
    for merged in ("expert_options", "task_options"):  # the given ones on top of the stored ones
        if merged in env_options:
            env_options[merged] = {**getattr(recorded.env, merged), **env_options[merged]}
    wanted = dataclasses.replace(recorded, env=recorded.env.replace(**env_options), **run_options)
    for name in env_options:
        _refuse_change(where, name, getattr(recorded.env, name), getattr(wanted.env, name))
    for name in run_options:
        _refuse_change(where, name, getattr(recorded, name), getattr(wanted, name))
    return wanted


def check_same_run(where: object, stored: StoreHeader, wanted: StoreHeader, extra_keys: tuple[str, ...]) -> None:
    """Refuse to continue a store (``dagger --resume``) whose header disagrees with this run's:
    task, kind, seed, env settings, and the writer attributes ``extra_keys`` (the ones that
    decide what its episodes are; a train hook fixed after a crash may differ)."""
    _refuse_change(where, "task", stored.task, wanted.task)
    _refuse_change(where, "kind", stored.kind, wanted.kind)
    _refuse_change(where, "base_seed", stored.base_seed, wanted.base_seed)
    recorded, asked = EnvSettings.from_header(stored), EnvSettings.from_header(wanted)
    for name in (f.name for f in dataclasses.fields(EnvSettings)):
        _refuse_change(where, name, getattr(recorded, name), getattr(asked, name))
    for name in extra_keys:
        _refuse_change(where, name, stored.extra.get(name), wanted.extra.get(name))


def _refuse_change(where: object, name: str, stored: Any, wanted: Any) -> None:
    if stored != wanted:
        raise StoreError(f"cannot resume {where}: its {name} is {stored!r}, this run asks {wanted!r}")


def open_output(config: GenerationConfig, out: remote.Location, resume: bool, overwrite: bool,
                zarr_format: int | None, described: dict[str, Any],
                sharded: bool = False) -> EpisodeStore | ShardedDataset:
    """Create the output store (a sharded dataset if ``sharded``), or reopen it for ``resume``
    (its settings were checked against this run's by :func:`resolve_config`)."""
    if resume and overwrite:
        raise ConfigError("--resume and --overwrite exclude each other")
    # A sharded dataset's index is replaced by rename, and every node would need the bucket.
    if sharded and remote.backend_for(out).directory is None:
        raise ConfigError(f"--backend ray writes a sharded dataset to a shared filesystem, not to {out}; "
                          "use the local backend for a store URL")
    if resume and remote.exists(out):
        if sharded != is_sharded(out):
            raise StoreError(f"cannot resume {out} with this backend: it is {'' if is_sharded(out) else 'not '}a "
                             "sharded dataset (--backend ray writes one)")
        # sharded: a local directory (refused above otherwise)
        store = ShardedDataset.open(Path(out)) if sharded else EpisodeStore.open(out, mode="r+")
        if zarr_format is not None:
            _refuse_change(out, "zarr_format", store.zarr_format, zarr_format)
        return store
    zarr_format = 3 if zarr_format is None else zarr_format
    if zarr_format not in (2, 3):
        raise ConfigError(f"--zarr-format must be 2 or 3, got {zarr_format}")
    attrs = store_header(config, described).to_attrs()
    if sharded:
        return ShardedDataset.create(Path(out), attrs, zarr_format=zarr_format, overwrite=overwrite)
    return EpisodeStore.create(out, attrs, zarr_format=zarr_format, overwrite=overwrite)


def prepare_output(config: GenerationConfig, out: Path | str, *, resume: bool = False, overwrite: bool = False,
                   zarr_format: int | None = None, backend: str = "local",
                   workers: int = 1) -> EpisodeStore | ShardedDataset:
    """Validate the settings, then create (or reopen for resume) the output: one store, or for the
    Ray backend a sharded dataset that its workers write in parallel."""
    described = validate_config(config, workers, streamed=True)
    return open_output(config, remote.location(out), resume, overwrite, zarr_format, described,
                       sharded=backend == "ray")


class _IndexWriter:
    """The writer of a sharded dataset: workers committed the episodes; list them in attempt order."""

    def __init__(self, dataset: ShardedDataset) -> None:
        self._dataset = dataset

    def submit(self, data: Any, meta: dict[str, Any], episode: Sharded) -> None:
        self._dataset.add(episode.shard, episode.index)

    def flush(self) -> None:
        pass  # the workers committed every episode the index lists

    def close(self) -> None:
        pass


def _episode_route(config: GenerationConfig, store: EpisodeStore | ShardedDataset, workers: int,
                   backend: str) -> tuple[Any, EpisodeSink, Path | None]:
    """The writer, the workers' episode sink and the spool folder (if any) of one run.

    Ray workers into a sharded dataset commit into their own shards; the one local worker streams
    frames into the writer thread; worker processes spool each attempt into a store of its own,
    which the writer copies in attempt order (a worker cannot write the shared tail out of order)."""
    if isinstance(store, ShardedDataset):
        return _IndexWriter(store), ShardSink(store.shards_dir, store.attrs, store.zarr_format), None
    writer = BackgroundWriter(store)
    if workers == 1 and backend == "local":
        return writer, writer.sink(), None
    directory = remote.backend_for(store.path).directory
    if directory is None:  # spools are scratch files: local, beside nothing
        spool = Path(tempfile.mkdtemp(prefix="datagen-spool-"))
    else:
        spool = durable.sibling(directory, durable.SPOOL_TAG)
        spool.mkdir()
    return writer, SpoolSink(spool, config.image_codec), spool


def generate(
    config: GenerationConfig,
    store: EpisodeStore | ShardedDataset,
    n: int,
    *,
    workers: int = 1,
    backend: str = "local",
    pipelined: bool | None = None,
    max_attempts: int | None = None,
    on_result: Callable[[AttemptResult, RunSummary], None] | None = None,
) -> RunSummary:
    """Fill ``store`` up to ``n`` verified episodes (the first verified attempts in attempt order).

    ``pipelined``: see :func:`~datagen.pipeline.workers.iter_attempts` (default: when it helps)."""
    if n < 1:
        raise ConfigError(f"--n must be at least 1, got {n}")
    summary = RunSummary(out=store.path, total_episodes=store.n_episodes)
    if store.n_episodes >= n:
        # A run killed between its last commit and the attempts update below left them unrecorded.
        done = int(store.episode_meta("attempt")[-1]) + 1
        if read_header(store).attempts < done:
            store.update_attrs({"attempts": done})
        return summary
    first = int(store.episode_meta("attempt")[-1]) + 1 if store.n_episodes else 0
    budget = attempt_budget(n, max_attempts)
    # a resumed store's seed, or a config built by hand: every attempt's seed must fit the store
    check_seeds(config.base_seed, first + budget, what="attempts (--max-attempts, default 10 N + 20)")
    found, empty = store.n_episodes, store.size_bytes()
    attempt_seconds = 0.0  # what the attempts up to the first verified one took themselves (the plan's numbers)
    start = time.perf_counter()
    writer, sink, spool = _episode_route(config, store, workers, backend)
    results = iter_attempts(config, first, workers=workers, backend=backend, sink=sink, pipelined=pipelined)
    try:
        for result in results:
            summary.attempted += 1
            if result.verified:
                writer.submit(result.data, {
                    "seed": result.seed, "success": True,
                    "return": result.episode_return, "attempt": result.attempt, "randomization": result.drawn,
                }, result.episode)
                summary.verified += 1
                summary.steps += result.n_steps
            else:
                summary.failures[result.reason] += 1
            summary.total_episodes += int(result.verified)
            if summary.estimate is None:
                attempt_seconds += sum(result.timings.values())
                if result.verified:
                    writer.flush()  # committed: its bytes are on disk
                    summary.estimate = RunEstimate.measured(time.perf_counter() - start, attempt_seconds,
                                                            store.size_bytes() - empty, n - found, workers)
            summary.seconds = time.perf_counter() - start
            if on_result is not None:
                on_result(result, summary)
            if summary.total_episodes >= n or summary.attempted >= budget:
                break
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        results.close()
        try:
            writer.close()  # every verified episode is committed before we return
        finally:  # a writer that failed (a full disk) still leaves no spool and records what it can
            if spool is not None:
                shutil.rmtree(spool, ignore_errors=True)  # spools of attempts past the last one kept
            summary.total_episodes = store.n_episodes
            summary.seconds = time.perf_counter() - start
            # On a full disk this write fails too; errors.write_failure reports the first refused write.
            _record_attempts(store, first + summary.attempted)
    summary.bytes_added = store.size_bytes() - empty
    return summary


def _record_attempts(store: EpisodeStore | ShardedDataset, attempts: int) -> None:
    """Write the attempt count; a refused write names the store (zarr's errors may carry no file name)."""
    try:
        store.update_attrs({"attempts": attempts})
    except OSError as exc:
        refused = StoreWriteError.refused(f"recording the attempt count in {store.path}", exc)
        if refused is None:
            raise
        raise refused from exc
