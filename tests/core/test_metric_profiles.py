"""The three metric profiles on hand-worked logs (docs/metrics.md, "Profiles").

``paper``: the paper's equations (N = N_max in ratios and averages, executed velocity, tracking
resumed before the end); ``followbench``: ours (steps run, open losses censored);
``followbench-v1``: the released evaluator (MedlarTea/follow-bench ``EnvEval.eval``: N_max in ratios,
means over the records, the executed velocity along the post-step heading, prepended diffs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.metrics import compute_metrics
from followbench.metrics.geometry import executed_velocity_xy
from followbench.metrics.profiles import PROFILES
from followbench.metrics.synthetic import make_log, straight_following_log

PAPER, OURS, V1 = "paper", "followbench", "followbench-v1"


def values(log, profile, **kw):
    return {k: r.value for k, r in compute_metrics(log, profile, **kw).items()}


def test_three_profiles_are_registered_and_paper_is_literal():
    assert set(PROFILES) == {PAPER, OURS, V1}
    p = PROFILES[PAPER]
    assert p["ratio_denominator"] == p["average_denominator"] == "n_max"
    assert p["require_visible_at_end"] is True and p["velocity_source"] == "executed"
    assert PROFILES[OURS]["ratio_denominator"] == PROFILES[OURS]["average_denominator"] == "steps"
    v1 = PROFILES[V1]
    got = (v1["velocity_source"], v1["velocity_heading"], v1["average_denominator"])
    assert got == ("executed", "post_step", "steps")


# --------------------------------------------------------------------------- an episode that ends early


def early_log():
    """A collision at step 50 of N_max = 100 (N_min 50, one human far away); the robot starts at rest
    and drives 1 m/s from step 1 on: v_0 = 0, v_1..v_50 = 1 m/s along +x."""
    n = 50
    v = np.ones(n + 1)
    v[0] = 0.0
    x = np.concatenate(([0.0], np.cumsum(v[1:] * 0.1)))
    robot = np.column_stack((x, np.zeros(n + 1)))
    kind = np.zeros(n + 1, np.int8)
    kind[n] = 1
    humans = (robot + np.array([0.0, 0.9]))[:, None, :]  # 0.9 m beside: gap 0.155 m < 0.45 every step
    return make_log(
        robot,
        robot + np.array([1.5, 0.0]),
        robot_theta=np.zeros(n + 1),
        robot_v=v,
        visible=np.ones(n + 1, bool),
        collision_kind=kind,
        termination="collision",
        humans_xy=humans,
        n_min_steps=50,
    )


def test_early_termination_ratios_and_averages():
    log = early_log()
    paper, ours, v1 = values(log, PAPER), values(log, OURS), values(log, V1)
    # ratios: 50 of 50 steps visible / in the zone; N_max = 100
    for m in ("tvr", "tin_tperson", "tin_private"):
        assert paper[m] == pytest.approx(50.0) and v1[m] == pytest.approx(50.0) and ours[m] == pytest.approx(100.0)
    # speed: 50 steps at 1 m/s; the paper's (1/N) sum over N = 100, ours and the release over the 50 run
    assert paper["avg_velocity"] == pytest.approx(0.5)
    assert ours["avg_velocity"] == v1["avg_velocity"] == pytest.approx(1.0)
    # a_1 = (1 - 0) / 0.1 = 10, the rest 0; j_1 = 0 (boundary), j_2 = -100, the rest 0
    assert paper["avg_acceleration"] == pytest.approx(10.0 / 100) and paper["jerk"] == pytest.approx(100.0 / 100)
    assert ours["avg_acceleration"] == pytest.approx(10.0 / 50) and ours["jerk"] == pytest.approx(100.0 / 50)
    # the release records v_1..v_50 only (all 1 m/s): the start from rest is invisible to its diffs
    assert v1["avg_acceleration"] == pytest.approx(0.0) and v1["jerk"] == pytest.approx(0.0)
    for r in (paper, ours, v1):
        assert r["asr"] == 0.0 and r["sr"] == 0.0


# --------------------------------------------------------------------------- a loss still open at the end


def open_loss_log(length: int):
    """20 steps, N_min 20 (no humans: N_max 20, timeout 10); the target unseen in the last ``length`` samples."""
    vis = np.ones(21, bool)
    vis[21 - length :] = False
    return straight_following_log(20, n_min_steps=20, visible=vis)


def test_open_loss_within_the_timeout():
    log = open_loss_log(6)
    paper, ours, v1 = values(log, PAPER), values(log, OURS), values(log, V1)
    assert paper["ssr"] == 0.0 and paper["sr"] == 0.0  # "resumes tracking ... before the simulation terminates"
    assert ours["ssr"] == 100.0 and ours["sr"] == 100.0  # censored: no verdict
    assert v1["ssr"] == 100.0 and v1["sr"] == 100.0  # released: consecutive invisible steps 6 <= 10
    assert paper["tvr"] == ours["tvr"] == v1["tvr"] == pytest.approx(70.0)  # 14 of 20 steps


def test_open_loss_beyond_the_timeout_fails_everywhere():
    log = open_loss_log(12)
    for profile in (PAPER, OURS, V1):
        assert values(log, profile)["ssr"] == 0.0, profile


# --------------------------------------------------------------------------- a command the limits clip


def ramp_log():
    """The planner commands 2 m/s from rest every step; the robot (2 m/s^2, dt 0.1 s) executes
    0.2, 0.4, .., 2.0 m/s (steps 1..10), then 2.0 m/s (steps 11..20). Straight along +x; N_max 20."""
    n = 20
    v = np.minimum(0.2 * np.arange(n + 1), 2.0)
    x = np.concatenate(([0.0], np.cumsum(v[1:] * 0.1)))
    robot = np.column_stack((x, np.zeros(n + 1)))
    return make_log(
        robot,
        robot + np.array([1.5, 0.0]),
        robot_theta=np.zeros(n + 1),
        robot_v=v,
        visible=np.ones(n + 1, bool),
        cmd=np.column_stack((np.full(n, 2.0), np.zeros(n))),
        n_min_steps=20,
    )


def test_clipped_command_the_velocity_source():
    log = ramp_log()
    paper, ours, v1 = values(log, PAPER), values(log, OURS), values(log, V1)
    # executed: (0.2 + .. + 2.0 + 10 x 2.0) / 20 = (11 + 20) / 20
    for r in (paper, ours, v1):
        assert r["avg_velocity"] == pytest.approx(1.55)
    # paper / ours: a_1..a_10 = 2 m/s^2, then 0; j_11 = -20 m/s^3, the rest 0 (j_1 = 0)
    assert paper["avg_acceleration"] == pytest.approx(1.0) and paper["jerk"] == pytest.approx(1.0)
    # release: diff(r, prepend r_1) / dt = 0, 2 x 9, 0 ...; diff(r, n=2, prepend r_1, r_2) / dt^2 =
    # -0.4, 0.4, 0 .., -0.2 (at the end of the ramp) / 0.01 -> 40 + 40 + 20 over 20 records
    assert v1["avg_acceleration"] == pytest.approx(18.0 / 20) and v1["jerk"] == pytest.approx(100.0 / 20)
    # the command (what followbench-v1 used before it followed the released recorder): constant, no jerk
    cmd = values(log, V1, constants={"velocity_source": "cmd"})
    assert cmd["avg_velocity"] == pytest.approx(2.0) and cmd["jerk"] == pytest.approx(0.0)


def test_post_step_and_chord_headings():
    th = np.array([0.0, 0.2, 0.4])
    log = make_log(np.zeros((3, 2)), np.ones((3, 2)), robot_theta=th, robot_v=np.ones(3), robot_w=np.full(3, 2.0))
    post = executed_velocity_xy(log, "post_step")
    assert post == pytest.approx(np.column_stack((np.cos(th), np.sin(th))))
    chord = executed_velocity_xy(log, "chord")
    head = np.array([-0.1, 0.1, 0.3])  # theta_0 - w_0 dt / 2, then the mid-step headings
    assert chord == pytest.approx(np.column_stack((np.cos(head), np.sin(head))))
    assert math.hypot(*post[1]) == pytest.approx(1.0)
