"""The 16 Follow-Bench scenario types (and the extras): validity, determinism, pairing."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from followbench.scenario import COMMON_PARAMS, build_instance, free_space
from followbench.serialize import content_hash
from followbench_scenarios import ALL_SCENARIOS, PAPER_SCENARIOS
from followbench_scenarios.plugin import SCENARIOS as REGISTERED
from followbench_scenarios.trajectories import LTurn30, LTurn45, LTurn60, figure_eight_points

BY_NAME = {cls.name: cls for cls in ALL_SCENARIOS}

#: Table V values per scenario (every value of every experiment).
CROWDS = ("parallel", "perpendicular", "circular", "random")
TABLE_V: dict[str, list[dict[str, Any]]] = {
    **{n: [{"humans": h} for h in (5, 10, 15, 20, 25, 30)] for n in CROWDS},
    "corridor": [{"humans": h, "width": 5.6} for h in (4, 12, 20, 28)]
    + [{"humans": 20, "width": w} for w in (6.8, 6.2, 5.0)],
    "intersection": [{"humans": h, "width": 4.8} for h in (2, 10, 18, 26)]
    + [{"humans": 18, "width": w} for w in (6.0, 5.4, 4.2)],
    "doorway": [{"humans": h, "gap": 2.8} for h in (2, 6, 10, 14)]
    + [{"humans": 10, "gap": g} for g in (3.4, 3.1, 2.5)],
    "cluttered": [{"humans": h, "obstacles": 30} for h in (10, 20, 30, 40)]
    + [{"humans": 30, "obstacles": o} for o in (10, 20, 40)],
}
FOLLOWS = [{"follow": m, "distance": d} for m in ("back", "side") for d in (1.0, 1.5, 2.0, 2.5)]


def table_v_cases() -> list[tuple[str, dict[str, Any]]]:
    cases = [(cls.name, {}) for cls in ALL_SCENARIOS if cls.name not in TABLE_V]
    cases += [(name, p) for name, ps in TABLE_V.items() for p in ps]
    return cases


def _id(case: tuple[str, dict[str, Any]]) -> str:
    return case[0] + "".join(f"-{k}{v}" for k, v in case[1].items())


def test_sixteen_paper_types_and_registration() -> None:
    assert len(PAPER_SCENARIOS) == 16
    assert {c.family for c in PAPER_SCENARIOS[:8]} == {"trajectory"}
    assert {c.family for c in PAPER_SCENARIOS[8:12]} == {"crowd"}
    assert {c.family for c in PAPER_SCENARIOS[12:]} == {"layout"}
    registered = {name: target for name, target, _ in REGISTERED}
    for cls in ALL_SCENARIOS:
        assert registered[cls.versioned_name()] == f"{cls.__module__}:{cls.__name__}"
        assert cls.summary and cls.__doc__
        names = [p.name for p in cls.params_spec]
        # the common parameters close every list (their names: test_scenario_base.py)
        assert names[-len(COMMON_PARAMS) :] == [p.name for p in COMMON_PARAMS]
        assert len(set(names)) == len(names)


def test_registry_resolves_bare_names() -> None:
    from followbench.plugins import get_registry, reset_registry

    reset_registry()
    reg = get_registry()
    assert set(reg.names("scenario")) >= {n for n, _, _ in REGISTERED}
    assert reg.load("scenario", "corridor") is BY_NAME["corridor"]


@pytest.mark.parametrize("case", table_v_cases(), ids=_id)
def test_table_v_values_build_valid_worlds(case: tuple[str, dict[str, Any]], world_problems: Any) -> None:
    name, params = case
    for seed in (0, 17):
        for f in ({"follow": "back"}, {"follow": "side", "distance": 2.5}):
            w = build_instance(BY_NAME[name], {**params, **f}, seed)
            assert world_problems(w) == [], (name, params, f, seed)
            if "humans" in params:
                assert len(w.humans) == params["humans"]


@pytest.mark.parametrize("cls", ALL_SCENARIOS, ids=lambda c: c.name)
def test_same_seed_same_world_and_back_side_share_the_crowd(cls: type) -> None:
    a = build_instance(cls, {}, 3)
    assert content_hash(a) == content_hash(build_instance(cls, {}, 3))
    for f in [*FOLLOWS, {"follow": "side", "side": "right", "distance": 2.0}]:
        b = build_instance(cls, f, 3)
        assert b.humans == a.humans and b.obstacles == a.obstacles and b.target == a.target, f
        assert b.follow.mode == f["follow"] and b.follow.distance_m == f.get("distance", 1.5)
    if cls.family != "trajectory":
        assert content_hash(build_instance(cls, {}, 4)) != content_hash(a)


@pytest.mark.parametrize("cls", ALL_SCENARIOS, ids=lambda c: c.name)
def test_robot_starts_at_the_preferred_pose(cls: type) -> None:
    for f in FOLLOWS:
        w = build_instance(cls, f, 5)
        t = np.array(w.target.start)
        r = np.array([w.robot_start.x, w.robot_start.y])
        offset = w.meta_dict().get("robot_start_offset_m", f["distance"])
        assert np.linalg.norm(r - t) == pytest.approx(offset, abs=1e-6)
        if "robot_start_offset_m" in w.meta_dict():
            assert offset < f["distance"]


def test_robot_start_offsets_only_where_walls_force_it() -> None:
    # 2.5 m side following does not fit in a 4.8 m intersection arm: the start moves closer
    w = build_instance(BY_NAME["intersection"], {"follow": "side", "distance": 2.5}, 0)
    assert 2.0 <= w.meta_dict()["robot_start_offset_m"] < 2.5
    for name in ("parallel", "two-square", "doorway", "cluttered"):
        w = build_instance(BY_NAME[name], {"follow": "side", "distance": 2.5}, 0)
        assert "robot_start_offset_m" not in w.meta_dict(), name


@pytest.mark.parametrize(("cls", "angle"), [(LTurn30, 30.0), (LTurn45, 45.0), (LTurn60, 60.0)])
def test_l_turn_interior_angles(cls: type, angle: float) -> None:
    w = build_instance(cls, {}, 0)
    a, b, c = np.array(w.target.start), *np.array(w.target.waypoints)
    u, v = a - b, c - b
    measured = math.degrees(math.acos(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))))
    assert measured == pytest.approx(angle, abs=0.5)
    x0, y0, x1, y1 = w.bounds
    assert all(x0 + 1 <= p[0] <= x1 - 1 and y0 + 1 <= p[1] <= y1 - 1 for p in w.target.waypoints)


def test_l_turns_are_distinct() -> None:
    wps = {build_instance(c, {}, 0).target.waypoints for c in (LTurn30, LTurn45, LTurn60)}
    assert len(wps) == 3


def test_figure_eight_is_smooth_and_closed() -> None:
    pts = np.array(figure_eight_points())
    assert tuple(pts[0]) == (5.0, 15.0) and tuple(pts[-1]) == (5.0, 15.0)
    assert 250 <= len(pts) <= 400
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert seg.max() < 0.25 and seg.min() > 0.15
    assert pts[:, 0].min() == pytest.approx(5.0) and pts[:, 0].max() == pytest.approx(25.0, abs=1e-3)
    assert pts[:, 1].min() == pytest.approx(10.0, abs=1e-2) and pts[:, 1].max() == pytest.approx(20.0, abs=1e-2)
    d = np.diff(pts, axis=0)
    turn = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(d[:, 1], d[:, 0])))))
    assert turn.max() < math.radians(10)


def test_trajectory_scenes_have_no_crowd_and_walk_straight() -> None:
    for cls in PAPER_SCENARIOS[:8]:
        w = build_instance(cls, {}, 0)
        assert w.humans == () and w.obstacles == ()
        assert not w.target.plan_path and w.bounds == (0.0, 0.0, 30.0, 30.0)
        assert w.crowd.param_dict() == {"safe_dist": 0.4}


def test_released_geometry() -> None:
    w = build_instance(BY_NAME["corridor"], {"width": 5.6}, 0)
    ys = sorted((min(v[1] for v in o.vertices), max(v[1] for v in o.vertices)) for o in w.obstacles)
    assert ys == [(0.0, 2.2), (7.8, 10.0)] and w.route_inflation_m == 0.7 and w.bounds == (0, 0, 40, 10)
    assert w.target.start == (8.0, 5.0) and w.target.waypoints == ((38.5, 5.0),)
    w = build_instance(BY_NAME["intersection"], {}, 0)
    assert next(o.vertices[0] for o in w.obstacles) == (0.0, 0.0)
    assert max(v[0] for v in w.obstacles[0].vertices) == pytest.approx(17.6)
    assert w.crowd.param_dict()["safe_dist"] == 0.4 and w.route_inflation_m == 0.9
    w = build_instance(BY_NAME["doorway"], {"gap": 2.8}, 0)
    assert max(v[0] for v in w.obstacles[0].vertices) == pytest.approx(18.6)
    assert w.route_inflation_m == 1.1 and w.target.goal_threshold_m == 1.0
    w = build_instance(BY_NAME["cluttered"], {"obstacles": 30}, 0)
    assert len(w.obstacles) == 4 + 30 and w.target.waypoints == ((28.5, 28.5),)
    w = build_instance(BY_NAME["circular"], {"humans": 30}, 0)
    for h in w.humans:
        assert math.dist(h.start, (15, 15)) == pytest.approx(5.0)
        assert h.waypoints[0] == pytest.approx((30 - h.start[0], 30 - h.start[1]))


def test_crowd_models_and_after_last() -> None:
    for model in ("orca", "sfm", "cv"):
        w = build_instance(BY_NAME["random"], {"crowd": model}, 0)
        assert w.crowd.model == model
    assert {h.after_last for h in build_instance(BY_NAME["corridor"], {}, 0).humans} == {"reverse"}
    assert {h.after_last for h in build_instance(BY_NAME["corridor"], {"after_last": "stop"}, 0).humans} == {"stop"}


def test_cluttered_obstacle_mix() -> None:
    w = build_instance(BY_NAME["cluttered"], {"obstacles": 30}, 2)
    boxes = [o for o in w.obstacles if o.name.startswith("box")]
    axis = [o for o in boxes if len({v[0] for v in o.vertices}) == 2]
    assert len(boxes) == 30 and 15 <= len(axis) <= 24


def test_extras_record_their_facts() -> None:
    w = build_instance(BY_NAME["elevator"], {}, 0)
    assert w.meta_dict()["personal_zone_m"] == (0.3, 0.8)
    assert w.crowd.param_dict()["safe_dist"] == 0.2
    w = build_instance(BY_NAME["rotate-then-walk"], {"turn_deg": 180}, 0)
    assert w.target.start_delay_s == 2.0
    assert abs(w.meta_dict()["first_turn_deg"]) == pytest.approx(180.0)
    w = build_instance(BY_NAME["join-leave-crowd"], {"group": 8}, 0)
    assert len(w.meta_dict()["group_ids"]) == 8
    assert {h.v_pref_mps for h in w.humans} == {1.0}


def test_target_routes_reachable_sample() -> None:
    for cls in ALL_SCENARIOS:
        for seed in range(3):
            w = build_instance(cls, {}, seed)
            if w.obstacles:
                fs = free_space(w.bounds, w.obstacles, w.route_inflation_m)
                assert all(fs.reachable(w.target.start, p) for p in w.target.waypoints), (cls.name, seed)


@pytest.mark.slow
@pytest.mark.parametrize("case", table_v_cases(), ids=_id)
def test_exhaustive_100_seeds(case: tuple[str, dict[str, Any]], world_problems: Any) -> None:
    name, params = case
    for seed, f in itertools.product(range(100), ({"follow": "back"}, {"follow": "side"})):
        w = build_instance(BY_NAME[name], {**params, **f}, seed)
        assert world_problems(w) == [], (name, params, f, seed)
