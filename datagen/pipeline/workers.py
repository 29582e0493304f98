"""Run attempts in order: in this process, in spawned worker processes, or as Ray tasks.

Results always come back in attempt order, so the dataset does not depend on the worker
count. Workers use the ``spawn`` start method: a process forked after the parent created
an EGL context hangs when it renders.
"""

from __future__ import annotations

import collections
import itertools
import multiprocessing
import os
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Iterator

from datagen.pipeline.attempt import AttemptResult, AttemptRunner, GenerationConfig
from datagen.errors import ConfigError

BACKENDS = ("local", "ray")
_worker_runner: AttemptRunner | None = None  # one per worker process


def _init_worker(config: GenerationConfig, render_threads: int) -> None:
    global _worker_runner
    # Mesa's software rasteriser spreads one frame over every core; with one process per core
    # that only adds contention, so each worker renders with its share of the cores.
    os.environ.setdefault("LP_NUM_THREADS", str(render_threads))
    _worker_runner = AttemptRunner(config)


def _run_in_worker(attempt: int) -> AttemptResult:
    assert _worker_runner is not None, "worker was not initialised"
    return _worker_runner.run(attempt)


def iter_attempts(
    config: GenerationConfig, first_attempt: int, workers: int = 1, backend: str = "local"
) -> Iterator[AttemptResult]:
    """Endless stream of attempt results from ``first_attempt`` on, in attempt order."""
    if workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    attempts = itertools.count(first_attempt)
    if backend == "ray":
        yield from _iter_ray(config, attempts, workers)
    elif workers == 1:
        runner = AttemptRunner(config)
        try:
            yield from (runner.run(a) for a in attempts)
        finally:
            runner.close()
    else:
        yield from _iter_processes(config, attempts, workers)


def _iter_processes(config: GenerationConfig, attempts: Iterator[int], workers: int) -> Iterator[AttemptResult]:
    # Keep two attempts in flight per worker: enough to hide latency, bounded memory.
    context = multiprocessing.get_context("spawn")
    render_threads = max(1, (os.cpu_count() or 1) // workers)
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker,
                               initargs=(config, render_threads))
    pending: collections.deque[Future] = collections.deque()
    try:
        for _ in range(2 * workers):
            pending.append(pool.submit(_run_in_worker, next(attempts)))
        while True:
            result = pending.popleft().result()
            pending.append(pool.submit(_run_in_worker, next(attempts)))
            yield result
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _iter_ray(config: GenerationConfig, attempts: Iterator[int], workers: int) -> Iterator[AttemptResult]:
    try:
        import ray
    except ImportError:
        raise ConfigError("the ray backend needs Ray: pip install 'mujoco-datagen[ray]'") from None
    if not ray.is_initialized():
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    actor_class = ray.remote(num_cpus=1)(AttemptRunner)
    actors = [actor_class.remote(config) for _ in range(workers)]
    pending = collections.deque()
    for i in range(2 * workers):
        pending.append(actors[i % workers].run.remote(next(attempts)))
    i = 2 * workers
    while True:
        result = ray.get(pending.popleft())
        pending.append(actors[i % workers].run.remote(next(attempts)))
        i += 1
        yield result
