"""Metrics on a log written by the real runner and simulator (schema agreement)."""

from __future__ import annotations

import numpy as np
import pytest

from followbench.metrics import compute_metrics, make_context, results_dict, step_labels
from followbench.types import AgentSpec, Command, RobotState, WorldSpec


class _Pursuit:
    def reset(self, context, rng):  # type: ignore[no-untyped-def]
        pass

    def plan(self, obs):  # type: ignore[no-untyped-def]
        if obs.target is None:
            return Command(v=0.3, w=0.0)
        dx, dy = obs.target.x - obs.robot.x, obs.target.y - obs.robot.y
        err = (np.arctan2(dy, dx) - obs.robot.theta + np.pi) % (2 * np.pi) - np.pi
        return Command(v=float(np.clip(np.hypot(dx, dy) - 1.5 + 1.0, 0.0, 1.5)), w=float(np.clip(2 * err, -3, 3)))


@pytest.fixture(scope="module")
def sim_log():
    runner = pytest.importorskip("followbench.runner")
    world = WorldSpec(
        bounds=(0, 0, 30, 30),
        obstacles=(),
        robot_start=RobotState(x=6.5, y=15, theta=0),
        target=AgentSpec(id=0, start=(8, 15), waypoints=((20, 15),), plan_path=False, yields_to_robot=False),
        humans=(AgentSpec(id=1, start=(20, 17), waypoints=((8, 17),), plan_path=False),),
        n_min_steps=40,
    )
    return runner.run_episode(_Pursuit(), world, 0)


def test_runner_log_evaluates_in_both_profiles(sim_log):
    ctx = make_context(sim_log)
    assert (ctx.n_min_steps, ctx.max_steps, ctx.search_timeout_steps) == (40, 80, 20)
    paper, v1 = compute_metrics(sim_log), compute_metrics(sim_log, "followbench-v1")
    for name in (
        "asr",
        "tvr",
        "tin_tperson",
        "tin_private",
        "min_human_distance",
        "path_length",
        "jerk",
        "angle_deviation",
        "plan_time_p95_ms",
        "collisions",
    ):
        assert paper[name].valid, (name, paper[name].reason)
    n = sim_log.n_steps
    assert v1["tvr"].value == pytest.approx(paper["tvr"].value * n / 80)
    labels = step_labels(sim_log, ctx)
    counts = results_dict(sim_log)["label_counts"]
    assert sum(counts.values()) == n and labels.shape == (n + 1,)
    assert paper["termination"].category == sim_log.termination
