"""Executors: where jobs run. Each yields batches of result rows as they complete; the
driver (:func:`followbench.bench.sweep.run_sweep`) writes them to the store.

* ``inline``: in this process, one job at a time (debugging, profiling, tiny suites);
* ``process`` (default): a pool of supervised worker processes
  (:class:`followbench.bench.pool.Pool`), sized to the CPUs this process may use, jobs sent
  in chunks, one chunk per worker at a time, rows streamed back as each episode ends. Every
  worker pins BLAS/OpenMP/torch to one thread (:mod:`followbench.bench._worker`). The time
  limits are enforced in the worker and, from outside, by the driver (a worker stuck past
  a limit is killed and replaced, its episode stored as ``planner_error`` / ``timeout``, its
  chunk-mates run on); a worker that dies is replaced and its episode is stored with the
  cause;
* ``ray``: Ray tasks (``followbench-core[ray]``), on ``ray.init(address=...)`` or on a
  local instance with ``num_cpus=workers`` (dashboard off, usage stats off); each task runs
  its chunk in a supervised child process of its Ray worker (the same pool, of one), so the
  time limits and crash attribution are the process executor's; results are streamed back
  with ``ray.wait`` as they finish.

``claim`` (from the driver) filters each chunk right before it is sent: two drivers on one
store share the work. Leaving the :meth:`Executor.map` generator early (Ctrl-C, SIGTERM, a
full disk) ends the workers at once: what is in flight is lost, what was yielded is the
driver's to keep.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from followbench.bench import _worker
from followbench.bench.jobs import EpisodeJob, run_job
from followbench.errors import FollowbenchError, ParamError
from followbench.guard import TimeLimits, stdout_to_stderr

__all__ = [
    "EXECUTORS",
    "Executor",
    "InlineExecutor",
    "ProcessExecutor",
    "RayExecutor",
    "default_workers",
    "make_executor",
]

Batch = list[dict[str, Any]]


def default_workers() -> int:
    """CPUs this process may run on (``sched_getaffinity``), else ``os.cpu_count()``."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def auto_chunksize(n_jobs: int, workers: int) -> int:
    """About 16 chunks per worker, at most 8 jobs per chunk: few IPC round trips for cheap
    episodes, good load balance and a small loss on ``kill -9`` for expensive ones."""
    return max(1, min(8, math.ceil(n_jobs / (16 * max(1, workers)))))


_FOLLOW_KEYS = frozenset(("follow", "distance", "side"))


def _numerics_env() -> dict[str, str]:
    """The driver's numerics variables (:mod:`followbench._numerics`), for Ray workers, which
    may import numpy before followbench: in their environment from the start, they apply."""
    from followbench import _numerics

    names = (*_numerics.PORTABLE_ENV, "FB_NUMERICS")
    return {k: os.environ[k] for k in names if k in os.environ}


def _world_group(job: EpisodeJob) -> tuple[Any, ...]:
    """Jobs that meet the same crowd: same scenario, seed and non-following parameters
    (back/side and every planner). They share routes and N_min, which each worker caches."""
    return (job.scenario, job.seed, tuple(kv for kv in job.scenario_params if kv[0] not in _FOLLOW_KEYS))


def _chunks(jobs: Sequence[EpisodeJob], size: int) -> list[list[EpisodeJob]]:
    """Consecutive chunks of about ``size`` jobs that do not split a run of jobs of one
    world group (so one worker computes its routes and N_min once), unless the run is
    longer than ``2 x size``."""
    out: list[list[EpisodeJob]] = []
    cur: list[EpisodeJob] = []
    prev: tuple[Any, ...] | None = None
    for job in jobs:
        g = _world_group(job)
        if cur and ((len(cur) >= size and g != prev) or len(cur) >= 2 * size):
            out.append(cur)
            cur = []
        cur.append(job)
        prev = g
    if cur:
        out.append(cur)
    return out


Claim = Callable[[list[EpisodeJob]], list[EpisodeJob]]


class Executor:
    """Base class. ``map(jobs, log_dir, limits=, claim=)`` yields lists of result rows as they complete."""

    name = "base"
    workers = 1

    def __init__(self, workers: int | None = None, **kw: Any) -> None:
        self.workers = int(workers) if workers else 1

    def map(
        self,
        jobs: Sequence[EpisodeJob],
        log_dir: str | None = None,
        *,
        limits: TimeLimits | None = None,
        claim: Claim | None = None,
    ) -> Iterator[Batch]:
        raise NotImplementedError

    def describe(self) -> str:
        return f"{self.name} ({self.workers} worker{'s' if self.workers != 1 else ''})"


class InlineExecutor(Executor):
    """Runs every job in this process, in order. The time limits interrupt a planner call
    that runs Python code (``SIGALRM``), nothing more: see docs/architecture.md, "Errors"."""

    name = "inline"

    def __init__(self, workers: int | None = None, **_: Any) -> None:
        self.workers = 1

    def map(
        self,
        jobs: Sequence[EpisodeJob],
        log_dir: str | None = None,
        *,
        limits: TimeLimits | None = None,
        claim: Claim | None = None,
    ) -> Iterator[Batch]:
        for job in jobs:
            if claim is not None and not claim([job]):
                continue
            yield [run_job(job, log_dir=log_dir, limits=limits)]


class ProcessExecutor(Executor):
    """A local pool of supervised worker processes (see the module docstring)."""

    name = "process"

    def __init__(self, workers: int | None = None, *, chunksize: int | None = None, **_: Any) -> None:
        self.workers = int(workers) if workers else default_workers()
        if self.workers < 1:
            raise ParamError(f"--workers must be >= 1, got {workers}")
        self.chunksize = chunksize

    def map(
        self,
        jobs: Sequence[EpisodeJob],
        log_dir: str | None = None,
        *,
        limits: TimeLimits | None = None,
        claim: Claim | None = None,
    ) -> Iterator[Batch]:
        from followbench.bench.pool import Pool

        size = self.chunksize or auto_chunksize(len(jobs), self.workers)
        pool = Pool(min(self.workers, max(1, len(jobs))))
        graceful = False
        try:
            yield from pool.run(jobs, log_dir=log_dir, limits=limits, chunksize=size, claim=claim)
            graceful = True
        finally:
            pool.close(graceful=graceful)


class RayExecutor(Executor):
    """Ray tasks; see the module docstring. ``address=None`` starts a local instance."""

    name = "ray"

    def __init__(
        self, workers: int | None = None, *, address: str | None = None, chunksize: int | None = None, **_: Any
    ) -> None:
        self.address = address
        self.requested = workers
        self.workers = int(workers) if workers else default_workers()
        self.chunksize = chunksize

    def describe(self) -> str:
        where = self.address or "local instance"
        return f"ray on {where} ({self.workers} CPU{'s' if self.workers != 1 else ''})"

    def _init(self) -> tuple[Any, bool]:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        try:
            import ray
        except ImportError:
            raise FollowbenchError("the ray executor needs Ray: pip install 'followbench-core[ray]'") from None
        if ray.is_initialized():
            return ray, False
        kw: dict[str, Any] = {"include_dashboard": False, "logging_level": "warning", "log_to_driver": True}
        try:
            with stdout_to_stderr():
                if self.address:
                    ray.init(address=self.address, **kw)
                else:
                    ray.init(num_cpus=self.workers, **kw)
        except Exception as exc:  # noqa: BLE001 - connection errors come in many types
            where = self.address or "a local instance"
            raise FollowbenchError(f"cannot start Ray on {where}: {type(exc).__name__}: {exc}") from None
        return ray, True

    def map(
        self,
        jobs: Sequence[EpisodeJob],
        log_dir: str | None = None,
        *,
        limits: TimeLimits | None = None,
        claim: Claim | None = None,
    ) -> Iterator[Batch]:
        ray, started = self._init()
        try:
            cpus = int(ray.cluster_resources().get("CPU", self.workers))
            self.workers = max(1, cpus if self.address or not self.requested else min(cpus, self.workers))
            # max_retries: a Ray worker lost with its node is retried; planner misbehaviour
            # never kills the Ray worker (it runs the chunk in a supervised child process)
            task = ray.remote(num_cpus=1, max_retries=2)(_worker.run_chunk_ray).options(
                runtime_env={"env_vars": {**_worker.THREAD_ENV, **_numerics_env()}}
            )
            size = self.chunksize or auto_chunksize(len(jobs), self.workers)
            queue = deque(_chunks(jobs, size))
            in_flight: list[Any] = []
            try:
                while queue or in_flight:
                    while queue and len(in_flight) < 2 * self.workers:
                        chunk = queue.popleft()
                        if claim is not None:
                            chunk = claim(chunk)
                        if chunk:
                            in_flight.append(task.remote(chunk, log_dir, limits))
                    if not in_flight:
                        continue
                    ready, in_flight = ray.wait(in_flight, num_returns=1)
                    for ref in ready:
                        try:
                            yield ray.get(ref)
                        except ray.exceptions.RayError as exc:
                            raise FollowbenchError(
                                f"a Ray task failed: {type(exc).__name__}: "
                                f"{str(exc).splitlines()[0] if str(exc) else ''}"
                            ) from None
            finally:
                for ref in in_flight:
                    with contextlib.suppress(Exception):
                        ray.cancel(ref, force=True)
        finally:
            if started:
                ray.shutdown()


EXECUTORS: dict[str, type[Executor]] = {"inline": InlineExecutor, "process": ProcessExecutor, "ray": RayExecutor}


def make_executor(name: str, workers: int | None = None, **kw: Any) -> Executor:
    """An executor by name (``inline``, ``process``, ``ray``)."""
    cls = EXECUTORS.get(name)
    if cls is None:
        raise ParamError(f"unknown executor {name!r} (known: {', '.join(EXECUTORS)})")
    if kw.get("address") and name != "ray":
        raise ParamError("--address is only for --executor ray")
    return cls(workers, **kw)
