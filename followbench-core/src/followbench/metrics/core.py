"""The built-in per-episode metrics (paper Sec. II-B Table II, Sec. III-D; docs/metrics.md).

Conventions shared by every metric here:

* Per-step quantities use the samples ``k = 1 .. n`` (the state after each step, as the
  paper's sums ``k = 1 .. N`` and the released code's per-step records); ``k = 0`` is the
  initial state and only enters as ``p_0`` / ``v_0`` of the first difference.
* Ratios are in percent. Their denominator is ``ratio_denominator``: ``steps`` = n (the
  steps the episode ran; ``followbench``) or ``n_max`` = N_max (``paper``, ``followbench-v1``).
  The averages of velocity, acceleration and jerk divide their sum over k = 1 .. n by
  ``average_denominator`` (``steps`` = n, or ``n_max`` = N_max: the paper's ``(1/N) sum``).
* Success metrics (SR, ASR, SSR) are 100 or 0 per episode, so their mean over seeds is the
  rate in percent.
* A metric the log cannot support is *not available* (``valid=False``), never a guess.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from followbench.episode import COLLISION_KINDS, COLLISION_NAMES
from followbench.metrics.base import MetricBase, MetricContext, MetricResult, not_available, ok
from followbench.metrics.geometry import (
    FloatArray,
    command_velocity_xy,
    executed_velocity_xy,
    robot_dims,
    robot_disk_gap,
    step_lengths,
    target_heading,
    target_radius,
    wrap,
)
from followbench.metrics.protocol import Loss, losses

if TYPE_CHECKING:  # pragma: no cover
    from followbench.episode import EpisodeLog

_NO_STEPS = "the episode has no steps"
_NO_VIS = "target visibility is not recorded in the log"
_NO_NMIN = "N_min is unknown (set n_min_steps in the log or pass --n-min)"
_NO_COLL = "collisions are not recorded in the log"


# --------------------------------------------------------------------------- helpers


def _denominator(log: EpisodeLog, ctx: MetricContext) -> tuple[int | None, str | None]:
    """Denominator of the ratio metrics and, when there is none, why."""
    if log.n_steps == 0:
        return None, _NO_STEPS
    if ctx.const("ratio_denominator") == "n_max":
        if ctx.max_steps is None:
            return None, "N_max is unknown (ratio_denominator n_max needs n_min_steps)"
        return int(ctx.max_steps), None
    return log.n_steps, None


def _ratio(count: int, log: EpisodeLog, ctx: MetricContext, **detail: Any) -> MetricResult:
    den, why = _denominator(log, ctx)
    if den is None:
        return not_available(str(why))
    return ok(100.0 * count / den, count=int(count), denominator=int(den), **detail)


def _visible(log: EpisodeLog) -> np.ndarray | None:
    return None if log.target_visible is None else np.asarray(log.target_visible, dtype=bool)


def _target_gap(log: EpisodeLog, ctx: MetricContext) -> FloatArray:
    """Robot-target gap (T,), m, under the profile's radius convention."""
    length, width = robot_dims(log)
    return robot_disk_gap(
        log.robot_pose,
        log.target_pos,
        target_radius(log, ctx.const("target_radius_m")),
        mode=ctx.const("robot_radius"),
        length_m=length,
        width_m=width,
    )


def _humans_available(log: EpisodeLog) -> str | None:
    """Why the other people cannot be evaluated, or ``None`` when they can."""
    if log.header.get("humans_recorded") is False:
        return "other people are not recorded in the log"
    if log.humans_ids.shape[0] > 0 and log.humans_pos is None:
        return "humans_pos is not recorded in the log"
    return None


def _human_gaps(log: EpisodeLog, ctx: MetricContext) -> FloatArray:
    """Nearest-human gap (T,), m; +inf where nobody else is present."""
    T, H = log.n_samples, int(log.humans_ids.shape[0])
    if H == 0 or log.humans_pos is None:
        return np.full(T, np.inf)
    length, width = robot_dims(log)
    if ctx.const("human_radius") == "target":
        radii: FloatArray | float = target_radius(log, ctx.const("target_radius_m"))
    else:
        radii = np.asarray(log.humans_radii, dtype=float)[None, :]
    gaps = robot_disk_gap(
        log.robot_pose, log.humans_pos, radii, mode=ctx.const("robot_radius"), length_m=length, width_m=width
    )
    return np.where(np.isnan(gaps), np.inf, gaps).min(axis=1)


def _velocity_series(log: EpisodeLog, ctx: MetricContext) -> tuple[FloatArray | None, str | None]:
    """Velocity vectors ``[v_0, v_1 .. v_n]`` (n+1, 2), m/s, from the profile's source.

    ``executed``: ``robot_vel`` along ``velocity_heading`` (chord or post-step heading).
    ``cmd``: the planner's commands for ``v_1 .. v_n`` along the post-step heading
    (``v_0`` is the executed initial velocity)."""
    executed = executed_velocity_xy(log, str(ctx.const("velocity_heading")))
    if ctx.const("velocity_source") == "executed":
        return executed, None
    cmd = command_velocity_xy(log)
    if cmd is None:
        return None, "commands (cmd) are not recorded in the log"
    return np.vstack((executed[:1], cmd)), None


def _average(values: FloatArray, log: EpisodeLog, ctx: MetricContext, **detail: Any) -> MetricResult:
    """Mean of the per-step ``values`` (k = 1 .. n) under ``average_denominator``:
    ``steps`` divides by n, ``n_max`` by N_max (the paper's ``(1/N) sum_{k=1..N}``; steps an
    early-terminated episode did not run add nothing)."""
    if ctx.const("average_denominator") == "n_max":
        if ctx.max_steps is None:
            return not_available("N_max is unknown (average_denominator n_max needs n_min_steps)")
        den = int(ctx.max_steps)
    else:
        den = int(values.shape[0])
    if den <= 0:
        return not_available(_NO_STEPS)
    return ok(float(values.sum()) / den, denominator=den, **detail)


def _kinematics(log: EpisodeLog, ctx: MetricContext) -> tuple[FloatArray, FloatArray] | str:
    """(||a_k||, ||j_k||), each shape (n,), in m/s^2 and m/s^3, or why not.

    ``paper``: a_k = (v_k - v_{k-1}) / dt_k for k = 1..n, j_k = (a_k - a_{k-1}) / dt_k for
    k = 2..n and j_1 = 0 (boundary samples zero); with a uniform dt, j_k = (v_k - 2 v_{k-1}
    + v_{k-2}) / dt^2. ``v1``: the released code's ``np.diff(v, prepend=v[:1]) / dt`` and
    ``np.diff(v, n=2, prepend=v[:2]) / dt^2`` on the per-step records ``v_1 .. v_n``.
    """
    if log.n_steps == 0:
        return _NO_STEPS
    series, why = _velocity_series(log, ctx)
    if series is None:
        return str(why)
    if ctx.const("derivatives") == "v1":
        v = series[1:]
        dt = log.dt_s
        acc = np.diff(v, axis=0, prepend=v[:1]) / dt
        jerk = np.diff(v, n=2, axis=0, prepend=v[:2]) / dt**2
        return np.linalg.norm(acc, axis=1), np.linalg.norm(jerk, axis=1)
    dts = np.diff(np.asarray(log.t_s, dtype=float))
    acc = np.diff(series, axis=0) / dts[:, None]
    jerk = np.zeros_like(acc)
    if acc.shape[0] > 1:
        jerk[1:] = np.diff(acc, axis=0) / dts[1:, None]
    return np.linalg.norm(acc, axis=1), np.linalg.norm(jerk, axis=1)


def _collision_events(log: EpisodeLog) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sample, kind, index) of each contact event: a sample where the footprint touches
    something it did not touch at the previous sample (a new kind or index counts anew)."""
    assert log.collision is not None
    c = np.asarray(log.collision, dtype=bool)
    T = c.shape[0]
    kind = np.zeros(T, np.int64) if log.collision_kind is None else np.asarray(log.collision_kind, np.int64)
    index = np.full(T, -1, np.int64) if log.collision_index is None else np.asarray(log.collision_index, np.int64)
    prev_c = np.concatenate(([False], c[:-1]))
    prev_kind = np.concatenate(([-1], kind[:-1]))
    prev_index = np.concatenate(([-2], index[:-1]))
    start = c & (~prev_c | (kind != prev_kind) | (index != prev_index))
    k = np.flatnonzero(start)
    return k, kind[k], index[k]


def _scored_losses(found: list[Loss]) -> list[Loss]:
    """Losses with a verdict (censored ones, still open at the end, have none)."""
    return [loss for loss in found if not loss.censored]


# --------------------------------------------------------------------------- safety


class AvoidanceSuccess(MetricBase):
    name = "asr"
    unit = "%"
    higher_is_better = True
    summary = "Avoidance success (ASR): 100 if the robot never touched anything, else 0"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        if log.collision is None:
            if log.termination == "collision":
                return ok(0.0, collided=True, first_collision_sample=None)
            return not_available(_NO_COLL)
        c = np.asarray(log.collision, dtype=bool)
        collided = bool(c.any()) or log.termination == "collision"
        first = int(np.argmax(c)) if c.any() else None
        return ok(0.0 if collided else 100.0, collided=collided, first_collision_sample=first)


class SearchSuccess(MetricBase):
    name = "ssr"
    unit = "%"
    higher_is_better = True
    summary = "Search success (SSR): 100 if every loss of the target ended within 0.5 N_min steps, else 0"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        found = losses(log, ctx)
        if found is None:
            return not_available(_NO_VIS)
        if ctx.search_timeout_steps is None:
            return not_available(_NO_NMIN)
        failed = [loss for loss in found if loss.failed]
        lost_end = log.termination == "lost" and "lost" in ctx.const("fail_terminations")
        success = not failed and not lost_end
        return ok(
            100.0 if success else 0.0,
            n_losses=len(found),
            n_failed=len(failed),
            timeout_steps=ctx.search_timeout_steps,
            longest_loss_steps=max((loss.n_invisible for loss in found), default=0),
        )


class Success(MetricBase):
    name = "sr"
    unit = "%"
    higher_is_better = True
    summary = "Success (SR): no collision and every search succeeded (ASR x SSR), 100 or 0"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        asr = AvoidanceSuccess().compute(log, ctx)
        ssr = SearchSuccess().compute(log, ctx)
        for part, res in (("asr", asr), ("ssr", ssr)):
            if not res.valid:
                return not_available(f"{part} not available: {res.reason}")
        bad_end = log.termination in ctx.const("fail_terminations")
        success = asr.value == 100.0 and ssr.value == 100.0 and not bad_end
        return ok(100.0 if success else 0.0, asr=asr.value, ssr=ssr.value, termination=log.termination)


class SearchPathLength(MetricBase):
    name = "search_path_length"
    unit = "m"
    higher_is_better = None
    summary = "Path driven while the target was not visible (the released code's 'SPL'), m"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        vis = _visible(log)
        if vis is None:
            return not_available(_NO_VIS)
        if log.n_steps == 0:
            return not_available(_NO_STEPS)
        lengths = step_lengths(log.robot_pose)
        return ok(float(lengths[~vis[1:]].sum()), n_steps_invisible=int(np.count_nonzero(~vis[1:])))


class SPL(MetricBase):
    name = "spl"
    unit = "-"
    higher_is_better = True
    summary = "Search success weighted by path length: mean over losses of S_i l*_i / max(l_i, l*_i)"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        if ctx.const("spl") == "search_path_length":
            res = SearchPathLength().compute(log, ctx)
            if not res.valid:
                return res
            assert res.value is not None
            return ok(
                res.value,
                semantics="search_path_length",
                unit="m",
                note="followbench-v1: the released code's 'SPL' is the search path length in m",
            )
        found = losses(log, ctx)
        if found is None:
            return not_available(_NO_VIS)
        if ctx.search_timeout_steps is None:
            return not_available(_NO_NMIN)
        scored = _scored_losses(found)
        if not scored:
            return not_available("no loss of the target with a verdict: SPL applies to episodes with a loss")
        pos = np.asarray(log.robot_pose[:, :2], dtype=float)
        lengths = step_lengths(pos)
        T = log.n_samples
        per_loss = []
        for loss in scored:
            a = max(loss.start - 1, 0)  # last sample with the target in view
            b = min(loss.end, T - 1)  # where it is seen again (or the last sample)
            driven = float(lengths[a:b].sum())
            straight = float(np.linalg.norm(pos[b] - pos[a]))
            s = 1.0 if (loss.resolved and not loss.failed) else 0.0
            longest = max(driven, straight)
            per_loss.append(s if longest <= 1e-12 else s * straight / longest)
        return ok(
            float(np.mean(per_loss)), per_loss=per_loss, n_losses=len(scored), n_censored=len(found) - len(scored)
        )


class Losses(MetricBase):
    name = "losses"
    unit = "count"
    higher_is_better = False
    summary = "Number of losses of the target (maximal runs of invisible samples)"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        found = losses(log, ctx)
        if found is None:
            return not_available(_NO_VIS)
        return ok(
            len(found),
            starts=[loss.start for loss in found],
            lengths=[loss.n_invisible for loss in found],
            n_failed=sum(loss.failed for loss in found),
        )


class _ReacquireBase(MetricBase):
    unit = "s"
    higher_is_better = False
    _stat = "mean"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        found = losses(log, ctx)
        if found is None:
            return not_available(_NO_VIS)
        if not found:
            return not_available("no loss of the target")
        t = np.asarray(log.t_s, dtype=float)
        times = np.array([t[loss.end] - t[loss.start] for loss in found if loss.resolved])
        if times.size == 0:
            return not_available("the target was never re-acquired after a loss")
        value = times.mean() if self._stat == "mean" else times.max()
        return ok(value, per_loss_s=times.tolist(), n_unresolved=sum(not loss.resolved for loss in found))


class ReacquireTimeMean(_ReacquireBase):
    name = "reacquire_time_mean_s"
    summary = "Mean time from a loss of the target to seeing it again, s (re-acquired losses)"
    _stat = "mean"


class ReacquireTimeMax(_ReacquireBase):
    name = "reacquire_time_max_s"
    summary = "Longest time from a loss of the target to seeing it again, s (re-acquired losses)"
    _stat = "max"


class _CollisionsBase(MetricBase):
    unit = "count"
    higher_is_better = False
    _kind: str | None = None

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        if log.collision is None:
            return not_available(_NO_COLL)
        k, kind, index = _collision_events(log)
        as_obstacle = ctx.const("target_collision_as") == "obstacle"
        if as_obstacle:
            kind = np.where(kind == COLLISION_KINDS["target"], COLLISION_KINDS["obstacle"], kind)
        if self._kind is None:
            counts = {
                name: int(np.count_nonzero(kind == code)) for name, code in COLLISION_KINDS.items() if name != "none"
            }
            hits = [
                {"sample": int(s), "kind": COLLISION_NAMES.get(int(c), "unknown"), "index": int(i)}
                for s, c, i in zip(k, kind, index, strict=True)
            ]
            return ok(len(k), counts=counts, hits=hits)
        if log.collision_kind is None:
            return not_available("collision_kind is not recorded in the log")
        if self._kind == "target" and as_obstacle:
            return not_available("target collisions count as obstacle collisions in this profile")
        return ok(int(np.count_nonzero(kind == COLLISION_KINDS[self._kind])))


class Collisions(_CollisionsBase):
    name = "collisions"
    summary = "Number of contact events of the robot footprint with anything (detail: what was hit)"


class CollisionsObstacle(_CollisionsBase):
    name = "collisions_obstacle"
    summary = "Number of contact events with static obstacles"
    _kind = "obstacle"


class CollisionsHuman(_CollisionsBase):
    name = "collisions_human"
    summary = "Number of contact events with other people"
    _kind = "human"


class CollisionsTarget(_CollisionsBase):
    name = "collisions_target"
    summary = "Number of contact events with the target person"
    _kind = "target"


class Termination(MetricBase):
    name = "termination"
    unit = ""
    higher_is_better = None
    categorical = True
    summary = "Why the episode ended: completed, collision, lost, planner_error or timeout"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        return MetricResult(None, True, {"category": log.termination, "error": log.header.get("error")})


class MinHumanDistance(MetricBase):
    name = "min_human_distance"
    unit = "m"
    higher_is_better = True
    summary = "Smallest gap between the robot and another person over the episode, m"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        why = _humans_available(log)
        if why:
            return not_available(why)
        if log.n_steps == 0:
            return not_available(_NO_STEPS)
        gaps = _human_gaps(log, ctx)[1:]
        if not np.isfinite(gaps).any():
            return not_available("no other people in the episode")
        k = int(np.argmin(gaps))
        return ok(float(gaps[k]), sample=k + 1)


# --------------------------------------------------------------------------- comfort


class TargetVisibilityRatio(MetricBase):
    name = "tvr"
    unit = "%"
    higher_is_better = True
    summary = "Target visibility ratio (TVR): samples with the target visible / N, %"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        vis = _visible(log)
        if vis is None:
            return not_available(_NO_VIS)
        return _ratio(int(np.count_nonzero(vis[1:])), log, ctx)


class TinTPerson(MetricBase):
    name = "tin_tperson"
    unit = "%"
    higher_is_better = True
    summary = "Time in the target's personal zone (TinTPerson): gap in (0.45, 1.2) m, % of N"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        lo, hi = ctx.const("personal_zone_m")
        gap = _target_gap(log, ctx)[1:]
        inside = (gap > lo) & (gap < hi)
        return _ratio(int(np.count_nonzero(inside)), log, ctx, zone_m=[lo, hi])


class TinPrivate(MetricBase):
    name = "tin_private"
    unit = "%"
    higher_is_better = False
    summary = "Time in another person's private zone (TinPrivate): gap < 0.45 m, % of N"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        why = _humans_available(log)
        if why:
            return not_available(why)
        limit = float(ctx.const("private_zone_m"))
        gaps = _human_gaps(log, ctx)[1:]
        return _ratio(int(np.count_nonzero(gaps < limit)), log, ctx, zone_m=limit)


class TargetDistanceMean(MetricBase):
    name = "target_distance_mean"
    unit = "m"
    higher_is_better = None
    summary = "Mean centre-to-centre robot-target distance, m"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        if log.n_steps == 0:
            return not_available(_NO_STEPS)
        d = np.linalg.norm(np.asarray(log.robot_pose[1:, :2]) - np.asarray(log.target_pos[1:]), axis=1)
        return ok(float(d.mean()))


class PathLength(MetricBase):
    name = "path_length"
    unit = "m"
    higher_is_better = False
    summary = "Robot path length: sum of ||p_k - p_(k-1)||, m"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        if log.n_steps == 0:
            return not_available(_NO_STEPS)
        return ok(float(step_lengths(log.robot_pose).sum()))


class AvgVelocity(MetricBase):
    name = "avg_velocity"
    unit = "m/s"
    higher_is_better = None
    summary = "Mean robot speed ||v_k|| over the steps (the executed velocity), m/s"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        if log.n_steps == 0:
            return not_available(_NO_STEPS)
        series, why = _velocity_series(log, ctx)
        if series is None:
            return not_available(str(why))
        return _average(np.linalg.norm(series[1:], axis=1), log, ctx, source=ctx.const("velocity_source"))


class AvgAcceleration(MetricBase):
    name = "avg_acceleration"
    unit = "m/s^2"
    higher_is_better = None
    summary = "Mean ||a_k||, a_k = (v_k - v_(k-1)) / dt, m/s^2"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        kin = _kinematics(log, ctx)
        if isinstance(kin, str):
            return not_available(kin)
        return _average(kin[0], log, ctx)


class Jerk(MetricBase):
    name = "jerk"
    unit = "m/s^3"
    higher_is_better = False
    summary = "Mean ||j_k||, j_k = (v_k - 2 v_(k-1) + v_(k-2)) / dt^2, boundary samples zero, m/s^3"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        kin = _kinematics(log, ctx)
        if isinstance(kin, str):
            return not_available(kin)
        return _average(kin[1], log, ctx)


class AngleDeviation(MetricBase):
    name = "angle_deviation"
    unit = "deg"
    higher_is_better = False
    summary = "Mean |deviation| of the robot's bearing from the target from the preferred following angle, deg"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        if not ctx.const("angle_deviation"):
            return not_available(f"angle deviation is not defined in profile {ctx.profile!r}")
        follow = log.header.get("follow")
        if not isinstance(follow, dict) or "mode" not in follow:
            return not_available("the follow configuration (header.follow.mode) is not recorded in the log")
        if log.n_steps == 0:
            return not_available(_NO_STEPS)
        heading = target_heading(log, float(ctx.const("heading_speed_threshold_mps")))
        if heading is None:
            return not_available("the target never moves, so it has no heading")
        rel = np.asarray(log.robot_pose[:, :2]) - np.asarray(log.target_pos)
        bearing = np.arctan2(rel[:, 1], rel[:, 0]) - heading
        mode, side = str(follow["mode"]), str(follow.get("side", "left"))
        if mode == "back":
            dev = np.abs(wrap(bearing - np.pi))
        elif mode == "front":
            dev = np.abs(wrap(bearing))
        elif mode == "side" and side == "adaptive":
            dev = np.minimum(np.abs(wrap(bearing - 0.5 * np.pi)), np.abs(wrap(bearing + 0.5 * np.pi)))
        elif mode == "side":
            dev = np.abs(wrap(bearing - (-0.5 * np.pi if side == "right" else 0.5 * np.pi)))
        else:
            return not_available(f"unknown follow mode {mode!r} in header.follow")
        dev = np.degrees(dev[1:])
        vis = _visible(log)
        mask = np.ones_like(dev, dtype=bool) if vis is None else vis[1:]
        if not mask.any():
            return not_available("the target is never visible")
        return ok(
            float(dev[mask].mean()),
            max_deg=float(dev[mask].max()),
            n_samples=int(mask.sum()),
            samples="visible" if vis is not None else "all (visibility not recorded)",
        )


class _PlanTimeBase(MetricBase):
    unit = "ms"
    higher_is_better = False
    _stat = "mean"

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:
        if log.plan_time_s is None:
            return not_available("planning times (plan_time_s) are not recorded in the log")
        ms = 1000.0 * np.asarray(log.plan_time_s, dtype=float)
        keep = np.isfinite(ms)
        if log.planner_mode is not None and log.planner_mode.shape == ms.shape:
            keep &= np.asarray(log.planner_mode).astype(str) != "overrun"  # real-time mode: no plan() call
        ms = ms[keep]
        if ms.size == 0:
            return not_available("no planning time recorded")
        if self._stat == "mean":
            return ok(float(ms.mean()), n=int(ms.size))
        if self._stat == "p95":
            return ok(float(np.percentile(ms, 95.0)), n=int(ms.size))
        return ok(float(ms.max()), n=int(ms.size))


class PlanTimeMean(_PlanTimeBase):
    name = "plan_time_mean_ms"
    summary = "Mean wall time of a plan() call, ms"
    _stat = "mean"


class PlanTimeP95(_PlanTimeBase):
    name = "plan_time_p95_ms"
    summary = "95th percentile of the wall time of a plan() call, ms"
    _stat = "p95"


class PlanTimeMax(_PlanTimeBase):
    name = "plan_time_max_ms"
    summary = "Longest wall time of a plan() call, ms"
    _stat = "max"


#: Every built-in metric class, in report order.
METRIC_CLASSES: tuple[type[MetricBase], ...] = (
    Success,
    AvoidanceSuccess,
    SearchSuccess,
    SPL,
    SearchPathLength,
    Losses,
    ReacquireTimeMean,
    ReacquireTimeMax,
    TargetVisibilityRatio,
    TinTPerson,
    TinPrivate,
    MinHumanDistance,
    TargetDistanceMean,
    PathLength,
    AvgVelocity,
    AvgAcceleration,
    Jerk,
    AngleDeviation,
    PlanTimeMean,
    PlanTimeP95,
    PlanTimeMax,
    Collisions,
    CollisionsObstacle,
    CollisionsHuman,
    CollisionsTarget,
    Termination,
)
