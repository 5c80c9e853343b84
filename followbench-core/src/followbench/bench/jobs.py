"""Episode jobs: one (planner, scenario, parameters, seed, profile, options) with a content-hash key.

A job is built by :class:`JobFactory` (or :func:`make_job`), which resolves the planner and
scenario names through the registry and their parameters through their declared
:class:`~followbench.params.ParamSpec` first, so ``humans=20`` and the default 20 give the
same key. The key hashes::

    {"planner":  {"name", "version", "params"},   # resolved params
     "scenario": {"name", "version", "params"},   # resolved params, incl. follow/distance/side
     "seed", "profile", "compat",
     "options":  {"realtime", "max_steps", "simulator"}}

Parameters declared with ``keyed_at_default=False`` (added to a component after stores of it
existed) are left out of ``params`` while they hold their default, so adding a parameter does
not orphan the rows already stored (:attr:`EpisodeJob.unkeyed`). Those declared
``keyed_at_released=False`` (a fix added later, whose released value is the old behaviour) are
left out under ``compat=released`` while they hold their released value: the released rows keep
resuming, and the default, a new behaviour, gets new keys.

(``options`` is part of the identity because real-time mode, an N_max override or another
simulator change the episode; ``compat`` (:mod:`followbench.compat`) so that a released and a
default run of the same job never share a key, even where every parameter was given.) Package
versions are recorded in the row but are not part of the key: upgrading a package does not
invalidate a store (the row says what produced it).

:func:`run_job` runs a job in the current process and returns its result row (a flat dict,
the columns of :mod:`followbench.bench.store`). It never raises for a failing planner,
scenario instance or simulator: those become rows with termination ``planner_error``,
``scenario_error`` or ``error`` and the error text.
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from followbench.errors import FollowbenchError, ParamError

__all__ = ["KEY_LENGTH", "TIMING_COLUMNS", "EpisodeJob", "JobFactory", "make_job", "run_job"]

#: Hex digits of the SHA-256 content hash used as the store's primary key (96 bits).
KEY_LENGTH = 24
#: Row columns that measure the machine or the run, not the episode (excluded when comparing stores).
TIMING_COLUMNS: tuple[str, ...] = (
    "wall_s",
    "cpu_s",
    "plan_time_mean_ms",
    "worker",
    "finished_at",
    "log_path",
    "versions",
)
#: Metrics that are wall-time measurements.
TIMING_METRICS: tuple[str, ...] = ("plan_time_mean_ms", "plan_time_p95_ms", "plan_time_max_ms")
_FOLLOW_KEYS = ("follow", "distance", "side")


def _freeze(params: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((str(k), v) for k, v in params.items()))


@dataclass(frozen=True, slots=True, kw_only=True)
class EpisodeJob:
    """One episode to run, fully resolved. Picklable (sent to pool workers and Ray tasks).

    ``planner``/``scenario`` are registry names and ``*_dist`` their distributions (workers
    resolve ``dist:name``, so an ambiguous name cannot change meaning between processes).
    ``*_params`` are the complete, validated parameters as sorted pairs.
    """

    planner: str
    planner_dist: str
    planner_version: str
    planner_params: tuple[tuple[str, Any], ...]
    scenario: str
    scenario_dist: str
    scenario_version: int
    scenario_params: tuple[tuple[str, Any], ...]
    family: str | None
    seed: int
    profile: str = "paper"
    realtime: bool = False
    max_steps: int | None = None
    simulator: str = "reference"
    compat: str = "followbench"
    #: Parameters left out of the key: ``("planner", name)`` / ``("scenario", name)`` of those
    #: declared ``keyed_at_default=False`` that hold their default, or ``keyed_at_released=False``
    #: that hold their released value under compat released (module docstring).
    unkeyed: tuple[tuple[str, str], ...] = ()
    key: str = ""

    def identity(self) -> dict[str, Any]:
        """What the key hashes (see the module docstring)."""
        skip = set(self.unkeyed)

        def keyed(kind: str, params: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
            return {k: v for k, v in params if (kind, k) not in skip}

        return {
            "planner": {
                "name": self.planner,
                "version": self.planner_version,
                "params": keyed("planner", self.planner_params),
            },
            "scenario": {
                "name": self.scenario,
                "version": self.scenario_version,
                "params": keyed("scenario", self.scenario_params),
            },
            "seed": int(self.seed),
            "profile": self.profile,
            "compat": self.compat,
            "options": {"realtime": bool(self.realtime), "max_steps": self.max_steps, "simulator": self.simulator},
        }

    def compute_key(self) -> str:
        from followbench.serialize import content_hash

        return content_hash(self.identity(), length=KEY_LENGTH)

    @property
    def follow(self) -> str | None:
        return dict(self.scenario_params).get("follow")

    def label(self) -> str:
        ps = " ".join(f"{k}={v}" for k, v in self.scenario_params if k not in ("crowd", "side"))
        return f"{self.planner} on {self.scenario} {ps} seed={self.seed}"


class JobFactory:
    """Builds :class:`EpisodeJob` objects, caching registry look-ups and loaded classes.

    Unknown planner or scenario names raise :class:`~followbench.errors.UnknownNameError`
    (with close-match suggestions) and bad parameters :class:`~followbench.errors.ParamError`
    at build time, before anything runs.
    """

    def __init__(self, registry: Any = None) -> None:
        if registry is None:
            from followbench.plugins import get_registry

            registry = get_registry()
        self.registry = registry
        self._planners: dict[str, tuple[Any, Any]] = {}
        self._scenarios: dict[str, tuple[Any, Any]] = {}
        self._simulators: set[str] = set()

    def planner(self, name: str) -> tuple[Any, Any]:
        """(registry entry, class) of a planner name (cached)."""
        if name not in self._planners:
            entry = self.registry.get("planner", name)
            self._planners[name] = (entry, entry.load())
        return self._planners[name]

    def scenario(self, name: str) -> tuple[Any, Any]:
        """(registry entry, class) of a scenario name (cached)."""
        if name not in self._scenarios:
            entry = self.registry.get("scenario", name)
            self._scenarios[name] = (entry, entry.load())
        return self._scenarios[name]

    def check_simulator(self, name: str) -> None:
        if name not in self._simulators:
            self.registry.get("simulator", name)
            self._simulators.add(name)

    def make(
        self,
        planner: str,
        scenario: str,
        seed: int,
        *,
        planner_params: Mapping[str, Any] | None = None,
        scenario_params: Mapping[str, Any] | None = None,
        profile: str | None = None,
        realtime: bool = False,
        max_steps: int | None = None,
        simulator: str | None = None,
        compat: str | None = None,
    ) -> EpisodeJob:
        """A resolved job; its ``key`` is set. ``compat`` (:func:`followbench.compat.apply_compat`)
        fills in the released parameter values under the explicit ones; ``profile`` ``None`` is
        the compat mode's profile (``paper``, or ``followbench-v1`` when released), ``simulator``
        ``None`` its simulator (``reference``, or ``released-sim`` when released)."""
        from followbench.compat import apply_compat
        from followbench.params import check_seed, resolve_params
        from followbench.runner import planner_params_spec

        check_seed(seed)
        if max_steps is not None:
            from followbench.runner import MAX_STEPS

            if isinstance(max_steps, bool) or not isinstance(max_steps, int) or not 1 <= max_steps <= MAX_STEPS:
                raise ParamError(f"max_steps must be an integer in [1, {MAX_STEPS}], got {max_steps!r}")
        p_entry, p_cls = self.planner(planner)
        s_entry, s_cls = self.scenario(scenario)
        cp = apply_compat(
            compat,
            planner_cls=p_cls,
            scenario_cls=s_cls,
            planner_params=planner_params,
            scenario_params=scenario_params,
            profile=profile,
            simulator=simulator,
        )
        planner_params, scenario_params, simulator = cp.planner_params, cp.scenario_params, cp.simulator
        p_resolved = resolve_params(planner_params_spec(p_cls), planner_params, owner=f"planner {p_entry.name!r}")
        s_spec = tuple(getattr(s_cls, "params_spec", ()) or ())
        declared = {s.name for s in s_spec}
        values = {k: v for k, v in (scenario_params or {}).items() if k in declared or k not in _FOLLOW_KEYS}
        s_resolved = resolve_params(s_spec, values, owner=f"scenario {s_entry.name!r}")
        self.check_simulator(simulator)
        unkeyed = tuple(
            (kind, spec.name)
            for kind, specs, resolved in (
                ("planner", planner_params_spec(p_cls), p_resolved),
                ("scenario", s_spec, s_resolved),
            )
            for spec in specs
            if spec.name in resolved
            and (
                (not spec.keyed_at_default and resolved[spec.name] == spec.default)
                or (
                    # keyed_at_released=False implies a released value (ParamSpec checks it)
                    not spec.keyed_at_released and cp.compat == "released" and resolved[spec.name] == spec.released
                )
            )
        )
        job = EpisodeJob(
            planner=p_entry.name,
            planner_dist=p_entry.dist,
            planner_version=str(getattr(p_cls, "version", p_entry.dist_version)),
            planner_params=_freeze(p_resolved),
            scenario=s_entry.name,
            scenario_dist=s_entry.dist,
            scenario_version=int(getattr(s_cls, "version", 1)),
            scenario_params=_freeze(s_resolved),
            family=getattr(s_cls, "family", None),
            seed=int(seed),
            profile=cp.profile,
            realtime=bool(realtime),
            max_steps=max_steps,
            simulator=simulator,
            compat=cp.compat,
            unkeyed=unkeyed,
        )
        return _with_key(job)


def _with_key(job: EpisodeJob) -> EpisodeJob:
    from dataclasses import replace

    return replace(job, key=job.compute_key())


def make_job(planner: str, scenario: str, seed: int, *, registry: Any = None, **kw: Any) -> EpisodeJob:
    """One-off :meth:`JobFactory.make` (use a factory for many jobs)."""
    return JobFactory(registry).make(planner, scenario, seed, **kw)


# ---------------------------------------------------------------------- running


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, FollowbenchError):
        return str(exc)
    from followbench.runner import _error_text as text

    return text(exc)


def _finite(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if hasattr(x, "item") and callable(x.item):  # numpy scalars
        try:
            return _finite(x.item())
        except (TypeError, ValueError):
            return x
    return x


def dumps(obj: Any) -> str:
    """Compact, deterministic JSON (sorted keys, non-finite floats as null)."""
    return json.dumps(_finite(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def base_row(job: EpisodeJob) -> dict[str, Any]:
    """The row's identity columns, before anything runs."""
    sp = dict(job.scenario_params)
    return {
        "key": job.key or job.compute_key(),
        "planner": job.planner,
        "planner_version": job.planner_version,
        "planner_params": dumps(dict(job.planner_params)),
        "scenario": job.scenario,
        "scenario_version": job.scenario_version,
        "scenario_params": dumps(sp),
        "family": job.family,
        "seed": job.seed,
        "follow": sp.get("follow"),
        "distance": sp.get("distance"),
        "side": sp.get("side"),
        "n_humans": sp.get("humans"),
        "profile": job.profile,
        "compat": job.compat,
        "realtime": int(job.realtime),
        "simulator": job.simulator,
        "termination": None,
        "success": None,
        "error": None,
        "steps": 0,
        "max_steps": job.max_steps,
        "wall_s": None,
        "cpu_s": None,
        "plan_time_mean_ms": None,
        "metrics": "{}",
        "not_available": "{}",
        "versions": "{}",
        "log_path": None,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "finished_at": None,
    }


def _log_name(job: EpisodeJob) -> str:
    sp = dict(job.scenario_params)
    follow = f"{sp.get('follow', 'na')}{sp.get('distance', '')}"
    return f"{job.planner}/{job.scenario}_{follow}_s{job.seed}_{job.key[:10]}.npz"


def no_log_metrics(profile: str, termination: str) -> dict[str, Any]:
    """The metrics of an episode that has no log (the planner failed before or while it
    ran, and its worker had to be stopped): SR 0 when the profile fails ``termination``
    (so the failure counts in SR like any other), and the termination label."""
    out: dict[str, Any] = {"termination": termination}
    try:
        from followbench.metrics.profiles import profile_constants

        fails = termination in profile_constants(profile)["fail_terminations"]
    except FollowbenchError:  # an unknown profile: the planner's failure still fails
        fails = True
    if fails:
        out["sr"] = 0.0
    return out


def failed_row(job: EpisodeJob, termination: str, error: str, *, steps: int = 0) -> dict[str, Any]:
    """The row of an episode stopped from outside or lost with its worker (no log):
    ``planner_error`` / ``timeout`` count as the planner's failures; ``error`` is an
    infrastructure failure (``--retry-errors`` reruns it)."""
    row = base_row(job)
    row.update(termination=termination, error=error, steps=int(steps))
    if termination != "error":
        metrics = no_log_metrics(job.profile, termination)
        row["metrics"] = dumps(metrics)
        row["success"] = 0 if "sr" in metrics else None
    row["finished_at"] = datetime.now(UTC).isoformat(timespec="seconds")
    return row


def run_job(
    job: EpisodeJob,
    log_dir: str | os.PathLike[str] | None = None,
    *,
    registry: Any = None,
    simulator: Any = None,
    limits: Any = None,
    log_path: str | os.PathLike[str] | None = None,
    beat: Any = None,
    started_at: float | None = None,
) -> dict[str, Any]:
    """Run ``job`` here and return its result row; never raises for planner/scenario/simulator failures.

    ``log_dir``: write the episode log under it (path recorded in ``log_path``), or
    ``log_path``: write it there. ``simulator``: a simulator instance to use instead of the
    job's registered one (tests). ``limits``: the :class:`~followbench.guard.TimeLimits`
    (default: the documented defaults), counted from ``started_at`` (``time.monotonic()``;
    default: now); ``beat``: the worker's :class:`~followbench.guard.Heartbeat`.

    Whatever planner or scenario code raises (any ``BaseException`` but an interrupt of
    this process) becomes the row's termination and error; whatever it prints goes to
    stderr; a failure to write the log leaves the row's outcome as it was and is noted in
    ``error``.
    """
    from followbench.guard import CallGuard, LimitExceeded, TimeLimits, is_user_interrupt, stdout_to_stderr
    from followbench.runner import (
        RunOptions,
        _limit_outcome,
        installed_versions,
        make_planner,
        make_world,
        run_episode,
    )

    t0, c0 = time.perf_counter(), time.process_time()
    started = time.monotonic() if started_at is None else started_at
    limits = limits if limits is not None else TimeLimits()
    row = base_row(job)
    if registry is None:
        from followbench.plugins import get_registry

        registry = get_registry()
    stage = "planner_error"
    with stdout_to_stderr(), CallGuard(limits.call_s, limits.episode_s, started_at=started, beat=beat) as guard:
        try:
            guard.enter("the planner's constructor", 0, per_call=False)
            planner = make_planner(f"{job.planner_dist}:{job.planner}", dict(job.planner_params), registry=registry)
            guard.exit()
            stage = "scenario_error"
            world = make_world(
                f"{job.scenario_dist}:{job.scenario}", dict(job.scenario_params), job.seed, registry=registry
            )
            row["n_humans"] = len(world.obj.humans)
            stage = "error"
            if simulator is None:
                simulator = registry.get("simulator", job.simulator).load()()
            versions = installed_versions(registry)
            header = {
                "planner": planner.info,
                "scenario": world.info,
                "versions": versions,
                "job": {"key": row["key"], "profile": job.profile, "simulator": job.simulator, "compat": job.compat},
                "compat": job.compat,
            }
            log = run_episode(
                planner.obj,
                world.obj,
                job.seed,
                simulator=simulator,
                header=header,
                options=RunOptions(
                    realtime=job.realtime,
                    max_steps=job.max_steps,
                    plan_time_cap_s=limits.call_s,
                    episode_time_cap_s=limits.episode_s,
                ),
                guard=guard,
            )
            row.update(
                termination=log.termination,
                error=log.header.get("error"),
                steps=log.n_steps,
                max_steps=log.header.get("max_steps"),
                versions=dumps(versions),
            )
            if log.plan_time_s is not None and len(log.plan_time_s):
                row["plan_time_mean_ms"] = float(log.plan_time_s.mean() * 1e3)
            if log_dir is not None or log_path is not None:
                target = Path(log_path) if log_path is not None else Path(log_dir).absolute() / _log_name(job)  # type: ignore[arg-type]
                try:
                    row["log_path"] = str(log.save(target))
                except Exception as exc:  # noqa: BLE001 - a full disk must not change the episode's outcome
                    note = f"episode log not written to {target}: {_error_text(exc)}"
                    row["error"] = f"{row['error']}; {note}" if row["error"] else note
            from followbench.metrics import results_dict

            res = results_dict(log, profile=job.profile)
            metrics = res["metrics"]
            row.update(metrics=dumps(metrics), not_available=dumps(res.get("not_available", {})))
            sr = metrics.get("sr")
            row["success"] = None if sr is None else int(float(sr) >= 100.0 - 1e-9)
        except BaseException as exc:  # one broken episode must not end a sweep
            guard.exit()
            if is_user_interrupt(exc):
                raise
            if isinstance(exc, LimitExceeded):
                stage, text = _limit_outcome(exc, "the planner's constructor")
            else:
                text = _error_text(exc)
            row.update(termination=stage, error=text, success=None)
            if stage in ("planner_error", "timeout"):
                metrics = no_log_metrics(job.profile, stage)
                row.update(metrics=dumps(metrics), success=0 if "sr" in metrics else None)
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0
    row["finished_at"] = datetime.now(UTC).isoformat(timespec="seconds")
    return row
