"""Per-episode metrics, the evaluation protocol, profiles, aggregation and real-robot logs.

``import followbench.metrics`` is cheap: it defines :data:`BUILTIN_METRICS` (what the core
plugin registers) and loads the rest on first attribute access.

Typical use::

    from followbench.episode import EpisodeLog
    from followbench.metrics import compute_metrics, results_dict

    log = EpisodeLog.load("episode.npz")
    res = compute_metrics(log)                      # profile "paper"
    res["tin_tperson"].value                        # percent
    results_dict(log, "followbench-v1")             # JSON-ready, records profile + constants

See docs/metrics.md for every definition.
"""

from __future__ import annotations

from typing import Any

_CORE = "followbench.metrics.core"

#: (name, "module:attr", summary) of every built-in metric, for the plugin registry.
BUILTIN_METRICS: list[tuple[str, str, str]] = [
    ("sr", f"{_CORE}:Success", "Success (SR): no collision and every search succeeded, 100 or 0"),
    ("asr", f"{_CORE}:AvoidanceSuccess", "Avoidance success (ASR): 100 if the robot never touched anything"),
    ("ssr", f"{_CORE}:SearchSuccess", "Search success (SSR): every loss of the target ended within 0.5 N_min steps"),
    ("spl", f"{_CORE}:SPL", "Search success weighted by path length, mean over losses of S l* / max(l, l*)"),
    ("search_path_length", f"{_CORE}:SearchPathLength", "Path driven while the target was not visible, m"),
    ("losses", f"{_CORE}:Losses", "Number of losses of the target"),
    ("reacquire_time_mean_s", f"{_CORE}:ReacquireTimeMean", "Mean time to see the target again after a loss, s"),
    ("reacquire_time_max_s", f"{_CORE}:ReacquireTimeMax", "Longest time to see the target again after a loss, s"),
    ("tvr", f"{_CORE}:TargetVisibilityRatio", "Target visibility ratio (TVR), %"),
    ("tin_tperson", f"{_CORE}:TinTPerson", "Time in the target's personal zone, gap in (0.45, 1.2) m, %"),
    ("tin_private", f"{_CORE}:TinPrivate", "Time in another person's private zone, gap < 0.45 m, %"),
    ("min_human_distance", f"{_CORE}:MinHumanDistance", "Smallest robot-person gap, m"),
    ("target_distance_mean", f"{_CORE}:TargetDistanceMean", "Mean centre-to-centre robot-target distance, m"),
    ("path_length", f"{_CORE}:PathLength", "Robot path length, m"),
    ("avg_velocity", f"{_CORE}:AvgVelocity", "Mean robot speed, m/s"),
    ("avg_acceleration", f"{_CORE}:AvgAcceleration", "Mean robot acceleration magnitude, m/s^2"),
    ("jerk", f"{_CORE}:Jerk", "Mean robot jerk magnitude (executed velocity), m/s^3"),
    ("angle_deviation", f"{_CORE}:AngleDeviation", "Mean deviation from the preferred following angle, deg"),
    ("plan_time_mean_ms", f"{_CORE}:PlanTimeMean", "Mean planning wall time, ms"),
    ("plan_time_p95_ms", f"{_CORE}:PlanTimeP95", "95th-percentile planning wall time, ms"),
    ("plan_time_max_ms", f"{_CORE}:PlanTimeMax", "Longest planning wall time, ms"),
    ("collisions", f"{_CORE}:Collisions", "Number of contact events (detail: what was hit)"),
    ("collisions_obstacle", f"{_CORE}:CollisionsObstacle", "Number of contact events with static obstacles"),
    ("collisions_human", f"{_CORE}:CollisionsHuman", "Number of contact events with other people"),
    ("collisions_target", f"{_CORE}:CollisionsTarget", "Number of contact events with the target"),
    ("termination", f"{_CORE}:Termination", "Why the episode ended (categorical)"),
]

_LAZY: dict[str, str] = {
    "MetricResult": "followbench.metrics.base",
    "MetricContext": "followbench.metrics.base",
    "MetricBase": "followbench.metrics.base",
    "compute_metrics": "followbench.metrics.compute",
    "compute_with_context": "followbench.metrics.compute",
    "results_dict": "followbench.metrics.compute",
    "metric_names": "followbench.metrics.compute",
    "make_context": "followbench.metrics.profiles",
    "profile_constants": "followbench.metrics.profiles",
    "PROFILES": "followbench.metrics.profiles",
    "DEFAULT_PROFILE": "followbench.metrics.profiles",
    "step_labels": "followbench.metrics.protocol",
    "find_losses": "followbench.metrics.protocol",
    "Loss": "followbench.metrics.protocol",
    "load_real_log": "followbench.metrics.realrobot",
    "summarize": "followbench.metrics.aggregate",
    "aggregate_results": "followbench.metrics.aggregate",
    "paired_difference": "followbench.metrics.aggregate",
    "paired_differences": "followbench.metrics.aggregate",
}

__all__ = ["BUILTIN_METRICS", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'followbench.metrics' has no attribute {name!r}")
