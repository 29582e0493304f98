"""``datagen run``: turn expert attempts into a store of verified episodes."""

from __future__ import annotations

import collections
import datetime
import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from datagen.errors import ConfigError, StoreError
from datagen.pipeline.attempt import AttemptResult
from datagen.pipeline.config import GenerationConfig, recording_env
from datagen.pipeline.rollout import RECORD_UNTIL
from datagen.pipeline.sinks import EpisodeSink, Sharded, ShardSink, SpoolSink
from datagen.pipeline.workers import check_workers, iter_attempts
from datagen.pipeline.writer import QUEUE_DEPTH, BackgroundWriter
from datagen.store import durable, remote
from datagen.store.format import IMAGE_CODECS, EpisodeStore, chunk_rows
from datagen.store.sharded import ShardedDataset, is_sharded
from experts import expert_options

#: Root attributes that must agree for ``--resume`` to continue a store.
#: Largest image side accepted (MuJoCo's offscreen buffer grows to it; beyond is a typo, not a camera).
MAX_IMAGE_SIDE_PX = 4096
#: Share of the available memory one worker's per-episode frame buffers may take.
FRAME_MEMORY_SHARE = 0.5
RESUME_KEYS = ("task", "env_kwargs", "cameras", "depth", "noise", "base_seed", "expert_options", "record_until")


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

    ``streamed``: frames go to the store in blocks (``datagen run``) rather than whole episodes."""
    spec = config.spec
    if not math.isfinite(config.noise) or config.noise < 0:
        raise ConfigError(f"--noise must be a finite number >= 0, got {config.noise}")
    if config.base_seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {config.base_seed}")
    if config.record_until not in RECORD_UNTIL:
        raise ConfigError(f"--record-until must be one of {', '.join(RECORD_UNTIL)}, got {config.record_until!r}")
    if config.image_codec not in IMAGE_CODECS:
        raise ConfigError(f"--image-codec must be one of {', '.join(IMAGE_CODECS)}, got {config.image_codec!r}")
    expert_options(spec, config.expert_options)  # refuse unknown options before a store exists
    size = config.env_kwargs.get("image_size")
    if size is not None and max(size) > MAX_IMAGE_SIDE_PX:
        raise ConfigError(f"--image-size {size[0]}x{size[1]} is above the maximum side of {MAX_IMAGE_SIDE_PX} px")
    env = recording_env(spec, config.cameras, config.env_kwargs)
    base = env.unwrapped
    _check_frame_memory(config, base.image_size, spec.max_episode_steps, workers, streamed)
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
                       pipelined: bool | None = None) -> None:
    """Refuse impossible run settings before any store exists."""
    if n < 1:
        raise ConfigError(f"--n must be at least 1, got {n}")
    if max_attempts is not None and max_attempts < 1:
        raise ConfigError(f"--max-attempts must be at least 1, got {max_attempts}")
    check_workers(workers, backend, pipelined)


def _available_memory_bytes() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None  # not Linux: no check


def _check_frame_memory(config: GenerationConfig, image_size: tuple[int, int], max_steps: int, workers: int,
                        streamed: bool) -> None:
    """Refuse a run whose frame buffers (all workers together) could not fit in the memory available now.

    Streamed, a worker holds one block of frames per camera being rendered plus the writer's queue;
    otherwise whole episodes."""
    height, width = image_size
    per_step = len(config.cameras) * height * width * (3 + (4 if config.depth else 0))
    rows = min(max_steps, chunk_rows((height, width, 3), 1) * (QUEUE_DEPTH + 1)) if streamed else max_steps
    needed = per_step * rows * workers
    available = _available_memory_bytes()
    if per_step and available is not None and needed > FRAME_MEMORY_SHARE * available:
        raise ConfigError(f"--image-size {height}x{width} with {len(config.cameras)} camera(s) and {workers} "
                          f"worker(s) needs up to {needed / 2**30:.1f} GiB of frame buffers; "
                          f"{available / 2**30:.1f} GiB is available")


def store_attrs(config: GenerationConfig, described: dict[str, Any]) -> dict[str, Any]:
    """Root attributes written when a store is created."""
    spec = config.spec
    versions = {pkg: _version(pkg) for pkg in ("mujoco-datagen", "mujoco", "mink", "numpy", "zarr", "gymnasium")}
    return {
        "task": config.task,
        "env_id": spec.env_id,
        "env_kwargs": config.env_kwargs,
        "cameras": list(config.cameras),
        "depth": config.depth,
        "expert": spec.expert,
        "expert_options": expert_options(spec, config.expert_options),
        "noise": config.noise,
        "base_seed": config.base_seed,
        "image_codec": config.image_codec,
        "record_until": config.record_until,
        **described,
        "versions": versions,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "unknown"


def open_output(config: GenerationConfig, out: remote.Location, resume: bool, overwrite: bool, zarr_format: int,
                described: dict[str, Any], sharded: bool = False) -> EpisodeStore | ShardedDataset:
    """Create the output store (a sharded dataset if ``sharded``), or reopen it for ``resume``
    after checking it matches."""
    if resume and overwrite:
        raise ConfigError("--resume and --overwrite exclude each other")
    if sharded and remote.is_url(out):  # its index is replaced by rename, and every node would need the bucket
        raise ConfigError(f"--backend ray writes a sharded dataset to a shared filesystem, not to {out}; "
                          "use the local backend for a store URL")
    if resume and remote.exists(out):
        if sharded != is_sharded(out):
            raise StoreError(f"cannot resume {out} with this backend: it is {'' if is_sharded(out) else 'not '}a "
                             "sharded dataset (--backend ray writes one)")
        store = ShardedDataset.open(out) if sharded else EpisodeStore.open(out, mode="r+")
        check_resumable(store, store_attrs(config, described), RESUME_KEYS)
        return store
    if zarr_format not in (2, 3):
        raise ConfigError(f"--zarr-format must be 2 or 3, got {zarr_format}")
    if sharded:
        return ShardedDataset.create(out, store_attrs(config, described), zarr_format=zarr_format, overwrite=overwrite)
    return EpisodeStore.create(out, store_attrs(config, described), zarr_format=zarr_format, overwrite=overwrite)


def check_resumable(store: EpisodeStore | ShardedDataset, wanted: dict[str, Any], keys: tuple[str, ...]) -> None:
    """Refuse to continue ``store`` when any of its ``keys`` attributes disagrees with this run's."""
    for key in keys:
        # Stores written before expert options and --record-until existed ran the defaults.
        stored = store.attrs.get(key, wanted[key] if key in ("expert_options", "record_until") else None)
        if _normalise(stored) != _normalise(wanted[key]):
            raise StoreError(f"cannot resume {store.path}: its {key} is {store.attrs.get(key)!r}, "
                             f"this run asks {wanted[key]!r}")


def _normalise(value: Any) -> Any:
    # zarr attrs come back from JSON: tuples become lists.
    if isinstance(value, (list, tuple)):
        return [_normalise(v) for v in value]
    if isinstance(value, dict):
        return {k: _normalise(v) for k, v in value.items()}
    return value


def prepare_output(config: GenerationConfig, out: Path | str, *, resume: bool = False, overwrite: bool = False,
                   zarr_format: int = 3, backend: str = "local", workers: int = 1) -> EpisodeStore | ShardedDataset:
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
    if remote.is_url(store.path):  # spools are scratch files: local, beside nothing
        spool = Path(tempfile.mkdtemp(prefix="datagen-spool-"))
    else:
        spool = durable.sibling(store.path, durable.SPOOL_TAG)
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
        if int(store.attrs.get("attempts", 0)) < done:
            store.update_attrs({"attempts": done})
        return summary
    first = int(store.episode_meta("attempt")[-1]) + 1 if store.n_episodes else 0
    budget = max_attempts if max_attempts is not None else 10 * n + 20
    start = time.perf_counter()
    writer, sink, spool = _episode_route(config, store, workers, backend)
    results = iter_attempts(config, first, workers=workers, backend=backend, sink=sink, pipelined=pipelined)
    try:
        for result in results:
            summary.attempted += 1
            if result.verified:
                writer.submit(result.data, {
                    "seed": result.seed, "success": True,
                    "return": result.episode_return, "attempt": result.attempt,
                }, result.episode)
                summary.verified += 1
                summary.steps += result.n_steps
            else:
                summary.failures[result.reason] += 1
            summary.total_episodes += int(result.verified)
            summary.seconds = time.perf_counter() - start
            if on_result is not None:
                on_result(result, summary)
            if summary.total_episodes >= n or summary.attempted >= budget:
                break
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        results.close()
        writer.close()  # every verified episode is committed before we return
        if spool is not None:
            shutil.rmtree(spool, ignore_errors=True)  # spools of attempts past the last one kept
        summary.total_episodes = store.n_episodes
        summary.seconds = time.perf_counter() - start
        store.update_attrs({"attempts": first + summary.attempted})
    return summary
