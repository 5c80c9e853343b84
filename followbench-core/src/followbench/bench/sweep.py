"""Sweeps: a suite becomes jobs; the driver runs the jobs not yet stored and writes each
result batch to the store as it arrives.

Resume semantics: a job is done when its key is in the store. Rerunning the same command
after an interruption (Ctrl-C, ``kill -9``, a full disk) runs only the missing keys; a key
is never written twice. Failed episodes (planner errors, ...) are results like any other
and are not rerun, except rows with termination ``error`` / ``scenario_error`` when
``retry_errors`` is set (infrastructure failures rather than planner behaviour).

Sharing: the driver claims each chunk in the store right before it is sent
(:meth:`~followbench.bench.store.ResultStore.claim`), so two ``fb bench`` processes on one
store split the sweep; when its own share is done a driver waits for the episodes the other
one holds (taking them over if that driver dies), so each returns when the sweep is complete.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from followbench.bench.executors import Executor
from followbench.bench.jobs import EpisodeJob, JobFactory
from followbench.bench.store import ResultStore
from followbench.errors import FollowbenchError, ParamError, UnknownNameError
from followbench.guard import Terminated, TimeLimits
from followbench.suite import SeedSelection, seed_slice

__all__ = ["Progress", "SweepSummary", "jobs_from_suite", "run_sweep", "select_planners"]

#: Terminations that ``retry_errors`` reruns (not the planner's doing).
RETRYABLE = ("error", "scenario_error")
#: The most jobs one sweep builds (each is a small object in memory; the paper's whole
#: protocol is about 150,000): larger sweeps are refused before anything runs.
MAX_JOBS = 2_000_000
#: How often (s) a driver whose share is done looks at the episodes another driver holds.
WAIT_POLL_S = 1.0


@dataclass(slots=True)
class Progress:
    """What a progress callback is told after each stored batch (and once at the start)."""

    total: int  # jobs to run in this invocation (not counting skipped ones)
    done: int = 0
    failed: int = 0  # rows whose episode did not succeed because of an error (not a planner's failure to follow)
    unsuccessful: int = 0  # rows with success == 0 (collisions, losses, planner errors)
    others: int = 0  # rows stored meanwhile by another driver on the same store
    started: float = field(default_factory=time.perf_counter)

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.started

    @property
    def rate(self) -> float:
        """Episodes per second so far."""
        e = self.elapsed_s
        return self.done / e if e > 0 else 0.0

    @property
    def eta_s(self) -> float | None:
        r = self.rate
        return (self.total - self.done - self.others) / r if r > 0 else None


@dataclass(slots=True)
class SweepSummary:
    """What a sweep did."""

    total: int  # distinct jobs in the sweep
    skipped: int  # already in the store
    done: int  # run and stored now
    failed: int  # stored now with an error termination (planner_error, scenario_error, error)
    unsuccessful: int  # stored now with success == 0
    interrupted: bool
    elapsed_s: float
    store: str
    executor: str
    recovered: int = 0  # rows imported from the store's side file at opening
    others: int = 0  # stored meanwhile by another driver sharing the store
    signal: str | None = None  # SIGINT / SIGTERM when interrupted

    @property
    def remaining(self) -> int:
        return self.total - self.skipped - self.done - self.others

    def as_dict(self) -> dict[str, Any]:
        return {
            "total": self.total,
            "skipped": self.skipped,
            "done": self.done,
            "failed": self.failed,
            "unsuccessful": self.unsuccessful,
            "remaining": self.remaining,
            "interrupted": self.interrupted,
            "elapsed_s": round(self.elapsed_s, 3),
            "episodes_per_s": round(self.done / self.elapsed_s, 3) if self.elapsed_s > 0 else None,
            "store": self.store,
            "executor": self.executor,
            "recovered": self.recovered,
            "by_others": self.others,
            "signal": self.signal,
        }


def select_planners(suite_planners: Sequence[str] | None, requested: Sequence[str] | None, registry: Any) -> list[str]:
    """The planners of a sweep: ``requested`` (``--planners``) if given, else the suite's,
    else every registered planner. Every name is checked (close-match suggestions)."""
    if requested is not None:
        names = list(dict.fromkeys(n.strip() for n in requested if n.strip()))
        if not names:
            raise ParamError("--planners: expected a comma-separated list of planner names, got none")
        where = "--planners"
    elif suite_planners:
        names, where = list(dict.fromkeys(suite_planners)), "suite planners"
    else:
        names, where = registry.names("planner"), "registered planners"
        if not names:
            raise UnknownNameError("no planner is installed (fb list planners); install one or pass --planners")
    for n in names:
        try:
            registry.get("planner", n)
        except FollowbenchError as exc:
            raise type(exc)(f"{where}: {exc}") from None
    return names


def jobs_from_suite(
    suite: Any,
    planners: Sequence[str] | None = None,
    *,
    seeds: SeedSelection = None,
    profile: str | None = None,
    realtime: bool = False,
    max_steps: int | None = None,
    simulator: str | None = None,
    registry: Any = None,
    compat: str | None = None,
    planner_params: Mapping[str, Any] | None = None,
    scenario_params: Mapping[str, Any] | None = None,
) -> list[EpisodeJob]:
    """Every (planner x episode) job of ``suite`` (a :class:`followbench.suite.Suite`), in
    the suite's order, planners innermost (so an interrupted sweep has comparable data for
    every planner). Validates every name and parameter before returning; duplicates
    (same key) are dropped. ``seeds``: keep only those seeds of each entry (``N``: the first N;
    a ``slice``: those positions of its seed list, :func:`followbench.suite.seed_slice`).
    ``compat``: the compatibility mode (default the suite's ``compat``, else ``followbench``);
    ``profile`` ``None``: the mode's profile (:func:`followbench.compat.compat_profile`),
    ``simulator`` ``None`` its simulator (:func:`followbench.compat.compat_simulator`).
    ``planner_params``: parameter values given to every planner (each must declare them; they win
    over the compat values), e.g. an ablation's variant; ``scenario_params`` likewise for every
    episode's scenario (on top of the suite entry's values)."""
    factory = JobFactory(registry)
    names = select_planners(getattr(suite, "planners", None), planners, factory.registry)
    try:
        selected = seed_slice(seeds)
    except ParamError as exc:
        raise ParamError(f"--seeds: {exc}") from None
    source = getattr(suite, "source", getattr(suite, "name", "suite"))
    count = getattr(suite, "n_episodes", None)
    if count is not None:
        n_jobs = count(first_seeds=selected) * len(names)
        if n_jobs > MAX_JOBS:
            raise ParamError(
                f"suite {source}: {n_jobs:,} episodes ({len(names)} planner(s)) are more than one sweep holds "
                f"({MAX_JOBS:,}); use --seeds N or a shard --seeds A:B, fewer grid values, or split the suite"
            )
        episodes = suite.episodes(first_seeds=selected)
        keep = None
    else:  # a suite-like object without the counting API
        episodes = suite.episodes()
        keep = None if selected is None else _selected_seeds(suite, selected)
    if compat is None:
        compat = getattr(suite, "compat", None)
    jobs: dict[str, EpisodeJob] = {}
    for ep in episodes:
        if keep is not None and ep.seed not in keep.get(ep.scenario, ()):
            continue
        for p in names:
            try:
                job = factory.make(
                    p,
                    ep.scenario,
                    ep.seed,
                    planner_params=planner_params,
                    scenario_params={**ep.scenario_params(), **dict(scenario_params or {})},
                    profile=profile,
                    realtime=realtime,
                    max_steps=max_steps,
                    simulator=simulator,
                    compat=compat,
                )
            except UnknownNameError as exc:
                raise UnknownNameError(f"suite {source}: {exc}") from None
            except FollowbenchError as exc:
                raise type(exc)(f"suite {source}: {exc}") from None
            jobs.setdefault(job.key, job)
    return list(jobs.values())


def _selected_seeds(suite: Any, sl: slice) -> dict[str, set[int]]:
    """scenario name -> the seeds at positions ``sl`` of its list (entry seeds or the suite's)."""
    out: dict[str, set[int]] = {}
    for entry in getattr(suite, "scenarios", ()):
        seeds = entry.seeds if getattr(entry, "seeds", None) is not None else suite.seeds
        out.setdefault(entry.scenario, set()).update(list(seeds)[sl])
    if not out:  # a suite-like object without entries: those positions of the distinct seeds overall
        seen = list(dict.fromkeys(ep.seed for ep in suite.episodes()))
        return {ep.scenario: set(seen[sl]) for ep in suite.episodes()}
    return out


def _is_failure(row: dict[str, Any]) -> bool:
    return row.get("termination") in ("planner_error", "scenario_error", "error")


def run_sweep(
    jobs: Iterable[EpisodeJob],
    store: ResultStore,
    executor: Executor,
    *,
    log_dir: str | None = None,
    on_progress: Callable[[Progress], None] | None = None,
    retry_errors: bool = False,
    limit: int | None = None,
    limits: TimeLimits | None = None,
    share: bool = True,
) -> SweepSummary:
    """Run the ``jobs`` not yet in ``store`` with ``executor``; store rows as they arrive.

    ``limit`` runs at most that many new jobs (then stops, resumable); ``limits`` are the
    wall-time limits (default: :class:`~followbench.guard.TimeLimits`). KeyboardInterrupt and
    :class:`~followbench.guard.Terminated` (SIGTERM) stop the sweep cleanly (workers ended,
    stored rows kept): the summary says ``interrupted`` and which ``signal``. A full disk
    raises :class:`~followbench.bench.store.StoreFullError` after ending the workers (the
    store is intact, unsaved rows are in its side file). ``share``: claim jobs in the store
    so that other drivers on it share the work (see the module docstring).
    """
    t0 = time.perf_counter()
    unique = list({j.key: j for j in jobs}.values())
    if retry_errors:
        stale = store.keys_where("termination", RETRYABLE) & {j.key for j in unique}
        store.delete(stale)
    done_keys = store.done_keys()
    todo = [j for j in unique if j.key not in done_keys]
    skipped = len(unique) - len(todo)
    if limit is not None:
        todo = todo[: max(0, limit)]
    prog = Progress(total=len(todo))
    if on_progress is not None:
        on_progress(prog)
    interrupted: str | None = None

    def claim(chunk: list[EpisodeJob]) -> list[EpisodeJob]:
        got = store.claim([j.key for j in chunk])
        return [j for j in chunk if j.key in got]

    left = todo
    try:
        while left:
            stream = executor.map(left, log_dir=log_dir, limits=limits, claim=claim if share else None)
            try:
                for batch in stream:
                    store.insert(batch)
                    prog.done += len(batch)
                    prog.failed += sum(1 for r in batch if _is_failure(r))
                    prog.unsuccessful += sum(1 for r in batch if r.get("success") == 0)
                    if on_progress is not None:
                        on_progress(prog)
            finally:
                _close(stream)
            if not share:
                break
            stored = store.stored(j.key for j in left)
            left = [j for j in left if j.key not in stored]
            prog.others = len(todo) - prog.done - len(left)
            if left:  # held by another driver: wait for them, or take them over when it dies
                if on_progress is not None:
                    on_progress(prog)
                time.sleep(WAIT_POLL_S)
    except KeyboardInterrupt:
        interrupted = "SIGINT"
    except Terminated:
        interrupted = "SIGTERM"
    return SweepSummary(
        total=len(unique),
        skipped=skipped,
        done=prog.done,
        failed=prog.failed,
        unsuccessful=prog.unsuccessful,
        interrupted=interrupted is not None,
        elapsed_s=time.perf_counter() - t0,
        store=store.label,
        executor=executor.describe(),
        recovered=store.recovered,
        others=prog.others,
        signal=interrupted,
    )


def _close(stream: Any) -> None:
    close = getattr(stream, "close", None)
    if close is not None:
        with contextlib.suppress(KeyboardInterrupt, Terminated):  # a second Ctrl-C while the workers are ended
            close()
