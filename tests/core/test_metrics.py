"""Per-episode metrics on synthetic logs with hand-computed expectations (docs/metrics.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from followbench.errors import ParamError, UnknownNameError
from followbench.metrics import BUILTIN_METRICS, compute_metrics, make_context, results_dict, step_labels
from followbench.metrics.core import METRIC_CLASSES
from followbench.metrics.geometry import robot_disk_gap
from followbench.metrics.synthetic import make_log, straight_following_log

V1 = "followbench-v1"
FB = "followbench"


def values(log, profile="paper", **kw):
    return {k: r.value for k, r in compute_metrics(log, profile, **kw).items()}


# --------------------------------------------------------------------------- registry list


def test_builtin_metrics_list_matches_classes():
    names = [n for n, _, _ in BUILTIN_METRICS]
    assert names == [c.name for c in METRIC_CLASSES]
    assert len(set(names)) == len(names)
    import importlib

    for name, target, summary in BUILTIN_METRICS:
        mod, attr = target.split(":")
        cls = getattr(importlib.import_module(mod), attr)
        assert cls.name == name and summary and cls.unit is not None
        assert cls.higher_is_better in (True, False, None)


# --------------------------------------------------------------------------- personal zone


def test_gap_is_centre_distance_minus_circumradius_and_target_radius():
    gap = robot_disk_gap(
        np.array([[0.0, 0.0, 0.0]]), np.array([[1.5, 0.0]]), 0.3, mode="circumradius", length_m=0.7, width_m=0.55
    )
    assert gap[0] == pytest.approx(1.5 - (0.5 * math.hypot(0.7, 0.55) + 0.3))  # 0.755 m
    gap = robot_disk_gap(
        np.array([[0.0, 0.0, 0.0]]), np.array([[1.5, 0.0]]), 0.3, mode="footprint", length_m=0.7, width_m=0.55
    )
    assert gap[0] == pytest.approx(1.5 - 0.35 - 0.3)  # front edge to disk: 0.85 m
    gap = robot_disk_gap(
        np.array([[0.0, 0.0, math.pi / 2]]), np.array([[1.5, 0.0]]), 0.3, mode="footprint", length_m=0.7, width_m=0.55
    )
    assert gap[0] == pytest.approx(1.5 - 0.275 - 0.3)  # side edge


def test_tintperson_back_following_1p5m_is_100_in_every_profile_when_run_to_n_max():
    log = straight_following_log(100, gap_m=1.5, n_min_steps=100)  # no humans: N_max = N_min = 100
    for profile in ("paper", FB, V1):  # centre 1.5 -> gap 0.755 in (0.45, 1.2)
        assert values(log, profile)["tin_tperson"] == pytest.approx(100.0)


def test_tintperson_profiles_differ_after_early_termination():
    # 50 of N_max = 100 steps, then a collision ended the episode: the paper (N = N_max) and the
    # released code divide by N_max (50 %), ours by the steps run (100 %).
    kind = np.zeros(51, np.int8)
    kind[50] = 1
    log = straight_following_log(50, n_min_steps=100, collision_kind=kind, termination="collision")
    assert values(log, FB)["tin_tperson"] == pytest.approx(100.0)
    assert values(log)["tin_tperson"] == pytest.approx(50.0)
    assert values(log, V1)["tin_tperson"] == pytest.approx(50.0)
    assert values(log, FB)["tvr"] == pytest.approx(100.0)
    assert values(log)["tvr"] == pytest.approx(50.0)
    assert values(log, V1)["tvr"] == pytest.approx(50.0)


def test_tintperson_2p5m_follower_never_in_zone():
    log = straight_following_log(40, gap_m=2.5, n_min_steps=40)  # gap 1.755 m
    assert values(log)["tin_tperson"] == 0.0
    assert values(log, V1)["tin_tperson"] == 0.0


def test_tintperson_footprint_mode():
    log = straight_following_log(20, gap_m=1.9, n_min_steps=20)
    assert values(log)["tin_tperson"] == 100.0  # circumradius gap 1.155 m
    assert values(log, constants={"robot_radius": "footprint"})["tin_tperson"] == 0.0  # 1.25 m


def test_zone_bounds_are_parameters():
    log = straight_following_log(20, gap_m=1.5, n_min_steps=20)  # gap 0.755
    assert values(log, constants={"personal_zone_m": [0.8, 1.2]})["tin_tperson"] == 0.0
    res = compute_metrics(log, constants={"personal_zone_m": [0.46, 1.2]})["tin_tperson"]
    assert res.value == 100.0 and res.detail["zone_m"] == [0.46, 1.2]


# --------------------------------------------------------------------------- private zone


def test_tin_private_profiles_and_min_distance():
    n = 20
    log = straight_following_log(n, n_min_steps=n // 2)  # humans present: N_max = 2 N_min = n
    robot = log.robot_pose[:, :2]
    humans = (robot + np.array([0.0, 1.1]))[:, None, :]  # a person 1.1 m to the side, radius 0.2
    log = make_log(
        robot,
        log.target_pos,
        robot_theta=np.zeros(n + 1),
        robot_v=np.ones(n + 1),
        visible=np.ones(n + 1, bool),
        humans_xy=humans,
        humans_radii=[0.2],
        n_min_steps=n // 2,
    )
    paper, v1 = values(log), values(log, V1)
    assert paper["min_human_distance"] == pytest.approx(1.1 - 0.445 - 0.2, abs=1e-3)  # 0.455 m: outside
    assert paper["tin_private"] == 0.0
    assert v1["tin_private"] == pytest.approx(100.0)  # 1.1 - (0.445 + r_target 0.3) = 0.355 < 0.45


def test_tin_private_without_humans_is_zero_and_min_distance_not_available():
    res = compute_metrics(straight_following_log(10, n_min_steps=10))
    assert res["tin_private"].value == 0.0
    assert not res["min_human_distance"].valid and res["min_human_distance"].value is None


# --------------------------------------------------------------------------- kinematics


def test_constant_velocity_has_zero_jerk_and_acceleration():
    log = straight_following_log(50, speed_mps=1.2, n_min_steps=50)
    for profile in ("paper", V1):
        v = values(log, profile)
        assert v["jerk"] == pytest.approx(0.0, abs=1e-9)
        assert v["avg_acceleration"] == pytest.approx(0.0, abs=1e-9)
        assert v["avg_velocity"] == pytest.approx(1.2)
    assert values(log)["path_length"] == pytest.approx(50 * 0.12)


def step_log(**kw):
    # v_0..v_10 = 0, 0, 1, 1, ..., 1 m/s along +x, dt 0.1
    v = np.array([0.0, 0.0] + [1.0] * 9)
    x = np.concatenate(([0.0], np.cumsum(v[1:] * 0.1)))
    robot = np.column_stack((x, np.zeros(11)))
    return make_log(
        robot,
        robot + np.array([1.5, 0.0]),
        robot_theta=np.zeros(11),
        robot_v=v,
        visible=np.ones(11, bool),
        n_min_steps=10,
        **kw,
    )


def test_jerk_paper_equation_with_zero_boundary():
    # a_k = 0, 10, 0, ... (k = 1..10); j_1 = 0, j_2 = 100, j_3 = -100, rest 0 -> mean 200/10
    v = values(step_log())
    assert v["avg_acceleration"] == pytest.approx(1.0)
    assert v["jerk"] == pytest.approx(20.0)


def test_jerk_v1_reproduces_prepended_diff():
    # released code on v_1..v_10 = 0, 1, 1, ...: diff(n=2, prepend [0, 1]) -> -2, 2, -1, 0... / dt^2
    v = values(step_log(), V1)
    assert v["avg_acceleration"] == pytest.approx(1.0)
    assert v["jerk"] == pytest.approx(50.0)


def test_v1_velocity_is_the_executed_one_and_the_command_is_a_constant():
    log = straight_following_log(
        20, speed_mps=1.0, n_min_steps=20, cmd=np.column_stack((np.full(20, 0.8), np.zeros(20)))
    )
    assert values(log)["avg_velocity"] == pytest.approx(1.0)
    assert values(log, V1)["avg_velocity"] == pytest.approx(1.0)  # the released recorder: the executed v
    assert values(log, V1, constants={"velocity_source": "cmd"})["avg_velocity"] == pytest.approx(0.8)
    nocmd = make_log(log.robot_pose[:, :2], log.target_pos, n_min_steps=20, visible=np.ones(21, bool))
    assert not compute_metrics(nocmd, V1, constants={"velocity_source": "cmd"})["avg_velocity"].valid


def test_turning_at_constant_speed_has_centripetal_jerk():
    # circle of radius 1 at v = 1 m/s, w = 1 rad/s: |j| = v w^2 = 1 m/s^3 after the boundary samples
    n, dt = 200, 0.05
    th = np.arange(n + 1) * dt
    robot = np.column_stack((np.sin(th), 1 - np.cos(th)))
    log = make_log(
        robot,
        robot + 3.0,
        dt_s=dt,
        robot_theta=th,
        robot_v=np.ones(n + 1),
        robot_w=np.ones(n + 1),
        visible=np.ones(n + 1, bool),
        n_min_steps=n,
    )
    assert values(log)["jerk"] == pytest.approx(1.0 * (n - 1) / n, rel=2e-3)
    assert values(log)["avg_acceleration"] == pytest.approx(1.0, rel=2e-3)


# --------------------------------------------------------------------------- search protocol


def loss_log(start: int, length: int, n_steps: int = 20, n_min: int = 20, **kw):
    vis = np.ones(n_steps + 1, bool)
    vis[start : start + length] = False
    return straight_following_log(n_steps, n_min_steps=n_min, visible=vis, **kw)


def test_12_step_loss_at_nmin_20_fails_search():
    log = loss_log(5, 12)  # timeout int(0.5 * 20) = 10
    res = compute_metrics(log)
    assert res["ssr"].value == 0.0 and res["sr"].value == 0.0 and res["asr"].value == 100.0
    assert res["ssr"].detail["timeout_steps"] == 10 and res["ssr"].detail["longest_loss_steps"] == 12
    assert res["spl"].value == 0.0
    assert values(log, V1)["ssr"] == 0.0


def test_10_step_loss_at_nmin_20_succeeds():
    res = compute_metrics(loss_log(5, 10))
    assert res["ssr"].value == 100.0 and res["sr"].value == 100.0
    assert res["reacquire_time_mean_s"].value == pytest.approx(1.0)


def test_step_labels():
    log = loss_log(5, 12)
    lab = step_labels(log, make_context(log))
    assert lab.shape == (21,)
    assert list(lab[:5]) == ["follow"] * 5
    assert list(lab[5:15]) == ["search"] * 10
    assert list(lab[15:17]) == ["lost"] * 2
    assert list(lab[17:]) == ["follow"] * 4
    no_nmin = loss_log(5, 12, n_min=None)
    lab = step_labels(no_nmin, make_context(no_nmin))
    assert set(lab[5:17]) == {"unknown"} and set(lab[:5]) == {"follow"}
    counts = results_dict(log)["label_counts"]
    assert counts == {"follow": 8, "search": 10, "lost": 2, "unknown": 0}  # samples 1..20


def test_open_loss_at_the_end_within_timeout_is_censored_in_ours_and_fails_in_paper():
    log = loss_log(15, 6)  # invisible 15..20, episode ends
    res = compute_metrics(log, FB)
    assert res["ssr"].value == 100.0
    assert not res["spl"].valid  # no loss with a verdict
    assert not res["reacquire_time_mean_s"].valid
    paper = compute_metrics(log)  # the paper: tracking must have resumed before the end
    assert paper["ssr"].value == 0.0 and paper["sr"].value == 0.0 and paper["spl"].value == 0.0
    assert values(log, V1)["sr"] == 100.0  # the released code: a shorter open loss passes


def test_lost_termination_fails_sr_in_paper_profile():
    log = straight_following_log(20, n_min_steps=20, termination="lost")
    assert values(log)["sr"] == 0.0 and values(log)["ssr"] == 0.0
    assert values(log, V1)["sr"] == 100.0
    assert compute_metrics(log)["termination"].category == "lost"
    assert results_dict(log)["metrics"]["termination"] == "lost"


def test_ssr_not_available_without_nmin_until_given():
    log = loss_log(5, 12, n_min=None)
    res = compute_metrics(log)
    assert not res["ssr"].valid and "N_min" in res["ssr"].reason and not res["sr"].valid
    assert compute_metrics(log, n_min_steps=20)["ssr"].value == 0.0
    assert compute_metrics(log, n_min_steps=30)["ssr"].value == 100.0  # timeout 15


# --------------------------------------------------------------------------- SPL


def test_spl_is_one_for_a_straight_search():
    res = compute_metrics(loss_log(5, 8))  # the robot keeps driving straight during the loss
    assert res["spl"].value == pytest.approx(1.0)
    assert res["search_path_length"].value == pytest.approx(8 * 0.1)


def test_spl_detour_and_failed_search():
    # visible until k=5 at (0,0); during the loss up 3 m, then right 4 m; re-seen at k=13
    pts = [(0, 0)] * 6 + [(0, 1), (0, 2), (0, 3), (1, 3), (2, 3), (3, 3), (4, 3), (4, 3)]
    pts += [(4, 3)] * (21 - len(pts))
    robot = np.array(pts, dtype=float)
    vis = np.ones(21, bool)
    vis[6:13] = False
    log = make_log(
        robot, robot + np.array([1.5, 0.0]), robot_theta=np.zeros(21), robot_v=np.zeros(21), visible=vis, n_min_steps=20
    )
    res = compute_metrics(log)
    assert res["spl"].value == pytest.approx(5.0 / 7.0)
    assert res["search_path_length"].value == pytest.approx(7.0)
    assert values(log, V1)["spl"] == pytest.approx(7.0)  # the released "SPL" is the search path length
    # a second loss that times out counts S = 0: mean of 5/7 and 0
    vis2 = vis.copy()
    vis2[15:21] = False
    res2 = compute_metrics(
        make_log(
            robot,
            robot + np.array([1.5, 0.0]),
            robot_theta=np.zeros(21),
            robot_v=np.zeros(21),
            visible=vis2,
            n_min_steps=10,
        )
    )  # timeout 5: the 6-sample open loss fails
    assert res2["spl"].detail["per_loss"] == pytest.approx([0.0, 0.0])  # 7 > 5 fails too
    res3 = compute_metrics(
        make_log(
            robot,
            robot + np.array([1.5, 0.0]),
            robot_theta=np.zeros(21),
            robot_v=np.zeros(21),
            visible=vis2,
            n_min_steps=14,
        ),
        FB,
    )  # timeout 7
    assert res3["spl"].detail["per_loss"] == pytest.approx([5.0 / 7.0])  # open 6-sample loss is censored
    assert res3["losses"].value == 2


def test_spl_not_available_without_loss():
    res = compute_metrics(straight_following_log(10, n_min_steps=10))["spl"]
    assert not res.valid and res.value is None and "no loss" in res.reason


# --------------------------------------------------------------------------- collisions


def test_asr_is_zero_after_a_collision_and_counts_what_was_hit():
    kind = np.zeros(31, np.int8)
    kind[20:23] = 2  # one contact with a human lasting 3 samples
    log = straight_following_log(30, n_min_steps=30, collision_kind=kind)
    res = compute_metrics(log)
    assert res["asr"].value == 0.0 and res["sr"].value == 0.0 and res["ssr"].value == 100.0
    assert res["collisions"].value == 1 and res["collisions_human"].value == 1
    assert res["collisions"].detail["hits"] == [{"sample": 20, "kind": "human", "index": 0}]
    assert res["asr"].detail["first_collision_sample"] == 20


def test_target_collisions_are_separate_in_paper_and_obstacles_in_v1():
    kind = np.zeros(31, np.int8)
    kind[10] = 3
    kind[25] = 1
    log = straight_following_log(30, n_min_steps=30, collision_kind=kind)
    paper, v1 = compute_metrics(log), compute_metrics(log, V1)
    assert (paper["collisions_target"].value, paper["collisions_obstacle"].value) == (1, 1)
    assert paper["collisions"].value == 2
    assert v1["collisions_obstacle"].value == 2 and not v1["collisions_target"].valid
    assert paper["asr"].value == v1["asr"].value == 0.0


def test_no_collision_record_means_asr_not_available():
    log = straight_following_log(10, n_min_steps=10, record_collisions=False)
    res = compute_metrics(log)
    assert not res["asr"].valid and not res["sr"].valid and not res["collisions"].valid


# --------------------------------------------------------------------------- angle deviation


@pytest.mark.parametrize(
    ("offset_deg", "mode", "side", "expect"),
    [
        (180.0, "back", "left", 0.0),
        (135.0, "back", "left", 45.0),
        (90.0, "side", "left", 0.0),
        (90.0, "side", "right", 180.0),
        (-90.0, "side", "adaptive", 0.0),
        (10.0, "front", "left", 10.0),
    ],
)
def test_angle_deviation(offset_deg, mode, side, expect):
    n = 20
    base = straight_following_log(n)
    a = math.radians(offset_deg)
    robot = base.target_pos + 1.5 * np.array([math.cos(a), math.sin(a)])
    log = make_log(
        robot,
        base.target_pos,
        robot_theta=np.zeros(n + 1),
        visible=np.ones(n + 1, bool),
        follow={"mode": mode, "distance_m": 1.5, "side": side},
        n_min_steps=n,
    )
    assert values(log)["angle_deviation"] == pytest.approx(expect, abs=1e-6)
    assert not compute_metrics(log, V1)["angle_deviation"].valid


def test_angle_deviation_holds_heading_when_target_stops_and_uses_visible_steps():
    n = 20
    tx = np.concatenate((np.linspace(0, 1, 11), np.ones(10)))  # walks +x, then stands still
    target = np.column_stack((tx, np.zeros(n + 1)))
    robot = target + np.array([-1.5, 0.0])
    robot[15:] = target[15:] + np.array([0.0, -1.5])  # 90 deg off while invisible
    vis = np.ones(n + 1, bool)
    vis[15:] = False
    log = make_log(robot, target, robot_theta=np.zeros(n + 1), visible=vis, n_min_steps=n)
    res = compute_metrics(log)["angle_deviation"]
    assert res.value == pytest.approx(0.0, abs=1e-9) and res.detail["n_samples"] == 14


# --------------------------------------------------------------------------- planning time, results


def test_planning_time_stats():
    pt = np.array([0.01] * 19 + [0.1])
    v = values(straight_following_log(20, n_min_steps=20, plan_time_s=pt))
    assert v["plan_time_mean_ms"] == pytest.approx(14.5)
    assert v["plan_time_p95_ms"] == pytest.approx(14.5)  # numpy linear percentile
    assert v["plan_time_max_ms"] == pytest.approx(100.0)


def test_results_dict_records_profile_constants_and_is_json():
    log = loss_log(5, 4)
    out = results_dict(log, V1, details=True, labels=True)
    assert out["profile"] == V1 and out["constants"]["ratio_denominator"] == "n_max"
    assert out["protocol"] == {
        "n_min_steps": 20,
        "max_steps": 20,
        "search_timeout_steps": 10,
        "n_steps": 20,
        "dt_s": 0.1,
    }
    assert out["units"]["tvr"] == "%" and out["metrics"]["termination"] == "completed"
    # the released "SPL" is the search path length: its unit is m under followbench-v1, unitless under paper
    assert out["units"]["spl"] == "m" and out["metrics"]["spl"] == out["metrics"]["search_path_length"]
    assert results_dict(log)["units"]["spl"] == "-"
    assert out["not_available"]["angle_deviation"].startswith("angle deviation is not defined")
    assert len(out["labels"]) == 21
    json.dumps(out)


def test_header_max_steps_and_explicit_nmin():
    log = straight_following_log(10, n_min_steps=10, max_steps=40)
    assert make_context(log).max_steps == 40
    assert make_context(log, n_min_steps=8).max_steps == 8  # explicit N_min: the protocol rule


def test_bad_profile_and_constant():
    log = straight_following_log(5)
    with pytest.raises(UnknownNameError, match="unknown metric profile 'nope'"):
        compute_metrics(log, "nope")
    with pytest.raises(ParamError, match="unknown constant 'zone'"):
        compute_metrics(log, constants={"zone": 1})
    with pytest.raises(ParamError, match="'robot_radius' must be one of circumradius, footprint"):
        compute_metrics(log, constants={"robot_radius": "disk"})
    with pytest.raises(UnknownNameError, match="unknown metric 'nope'"):
        compute_metrics(log, metrics=["nope"])


def test_missing_visibility_makes_dependent_metrics_not_available():
    base = straight_following_log(10, n_min_steps=10)
    log = make_log(base.robot_pose[:, :2], base.target_pos, robot_theta=np.zeros(11), n_min_steps=10)
    res = compute_metrics(log)
    for name in ("tvr", "ssr", "sr", "spl", "search_path_length", "losses", "reacquire_time_mean_s"):
        assert not res[name].valid and res[name].value is None, name
    assert res["tin_tperson"].valid and res["angle_deviation"].valid
    assert set(step_labels(log, make_context(log))) == {"unknown"}
