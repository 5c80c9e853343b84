"""The episode runner with a simulator double: logging, termination, planner misbehaviour."""

from __future__ import annotations

import math
import time

import numpy as np

from followbench.episode import EpisodeLog
from followbench.runner import RunOptions, run_episode
from followbench.types import Command, PlanDebug

from .doubles import FakeSimulator, tiny_world


class Pursue:
    def __init__(self, fail_at: int | None = None, bad_at: int | None = None, sleep_s: float = 0.0) -> None:
        self.fail_at, self.bad_at, self.sleep_s = fail_at, bad_at, sleep_s

    def reset(self, context, rng) -> None:
        self.rng = rng
        self.k = 0

    def plan(self, obs) -> Command:
        self.k += 1
        if self.k == self.fail_at:
            raise ZeroDivisionError("boom")
        if self.k == self.bad_at:
            return Command(v=math.nan, w=0.0)
        if self.sleep_s:
            time.sleep(self.sleep_s)
        mode = "follow" if obs.target is not None else "search"
        path = np.array([[obs.robot.x, obs.robot.y], [obs.robot.x + 1, obs.robot.y]])
        return Command(v=1.0 + 0.01 * float(self.rng.random()), w=0.0, debug=PlanDebug(mode=mode, path=path))


def test_log_shapes_and_content() -> None:
    log = run_episode(Pursue(), tiny_world(n_humans=2, steps=30), 3, simulator=FakeSimulator())
    assert log.termination == "completed"
    assert log.n_steps == 30 and log.n_samples == 31
    assert log.humans_pos.shape == (31, 2, 2)
    assert log.t_s[0] == 0.0 and math.isclose(log.t_s[-1], 3.0)
    assert list(log.target_visible[9:16]) == [True, False, False, False, False, False, True]
    assert list(log.planner_mode[9:16]) == ["follow"] * 1 + ["search"] * 5 + ["follow"]
    # the robot accelerates by at most 0.1 m/s per step in the double: early commands are clipped
    assert log.cmd_clipped[:9].all() and log.header["clipped_count"] >= 9
    assert log.planned_path(4).shape == (2, 2)
    assert log.header["max_steps"] == 30 and log.header["seed"] == 3


def test_same_seed_same_log_and_roundtrip(tmp_path) -> None:
    a = run_episode(Pursue(), tiny_world(), 5, simulator=FakeSimulator())
    b = run_episode(Pursue(), tiny_world(), 5, simulator=FakeSimulator())
    c = run_episode(Pursue(), tiny_world(), 6, simulator=FakeSimulator())
    assert a.equals_ignoring_timing(b)
    assert not a.equals_ignoring_timing(c)  # the planner's rng stream depends on the seed
    path = a.save(tmp_path / "ep.npz")
    back = EpisodeLog.load(path)
    assert back.equals(a)
    # readable with numpy alone
    with np.load(path, allow_pickle=False) as z:
        assert "header" in z.files and z["robot_pose"].shape == (31, 3)


def test_planner_exception_ends_episode_with_error() -> None:
    log = run_episode(Pursue(fail_at=7), tiny_world(), 0, simulator=FakeSimulator())
    assert log.termination == "planner_error"
    assert log.n_steps == 6
    assert log.header["error"].startswith("plan() raised ZeroDivisionError: boom at ")


def test_non_finite_command_is_a_planner_error() -> None:
    log = run_episode(Pursue(bad_at=3), tiny_world(), 0, simulator=FakeSimulator())
    assert log.termination == "planner_error"
    assert log.header["error"] == "plan() returned a non-finite command (v=nan, w=0.0)"


def test_wrong_return_type_is_a_planner_error() -> None:
    class Bad(Pursue):
        def plan(self, obs):  # type: ignore[override]
            return (1.0, 0.0)

    log = run_episode(Bad(), tiny_world(), 0, simulator=FakeSimulator())
    assert log.header["error"] == "plan() returned tuple, expected followbench.types.Command"
    assert log.n_steps == 0


def test_time_cap() -> None:
    t0 = time.perf_counter()
    log = run_episode(
        Pursue(sleep_s=10.0), tiny_world(), 0, simulator=FakeSimulator(), options=RunOptions(plan_time_cap_s=0.05)
    )
    assert time.perf_counter() - t0 < 5.0  # the call was interrupted at the limit, not waited for
    assert log.termination == "planner_error" and log.n_steps == 0
    assert log.header["error"] == "plan() did not return within the per-call limit of 0.05 s"
    assert log.header["limits"] == {"call_s": 0.05, "episode_s": 600.0}


def test_collision_ends_episode() -> None:
    log = run_episode(Pursue(), tiny_world(collide_at=12), 0, simulator=FakeSimulator())
    assert log.termination == "collision"
    assert log.n_steps == 12 and log.collision[-1] and log.collision_kind[-1] == 2


def test_stop_on_lost() -> None:
    # N_min = 15 -> search timeout 7 steps; the double hides the target for 5 steps: not lost
    log = run_episode(
        Pursue(), tiny_world(steps=30), 0, simulator=FakeSimulator(), options=RunOptions(stop_on_lost=True)
    )
    assert log.termination == "completed"


def test_realtime_mode_holds_the_last_command() -> None:
    log = run_episode(
        Pursue(sleep_s=0.25), tiny_world(steps=9), 0, simulator=FakeSimulator(), options=RunOptions(realtime=True)
    )
    # each 0.25 s call costs 3 steps: the command computed at step 0 is applied from step 3 on
    assert list(log.planner_mode[:3]) == ["follow", "overrun", "overrun"]
    assert log.robot_vel[1, 0] == 0.0 and log.robot_vel[2, 0] == 0.0
    assert log.robot_vel[4, 0] > 0.0
