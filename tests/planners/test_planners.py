"""SFM, DWA and DWA w/ Traj.: hand-worked control cases and the followbench contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.testing import PlannerContractTests
from followbench.types import Command, Person, RobotState
from followbench_planners.common.base import omni_to_diff
from followbench_planners.reactive.dwa import DWAPlanner
from followbench_planners.reactive.dwa_traj import DWATrajPlanner
from followbench_planners.reactive.sfm import SFMPlanner, social_forces

from .helpers import context, observation, people, scan_of_segments

SFM_GAINS = {
    "v_max": 3.0,
    "eta_trk": 1.3,
    "eta_sa": 10.0,
    "eta_sb": 0.5,
    "eta_ha": 7.0,
    "eta_hb": 0.5,
    "eta_cut": 5.0,
    "eta_safe": 0.3,
    "reach_dist": 0.7,
}


def _plan(planner, obs_list) -> Command:  # type: ignore[no-untyped-def]
    planner.reset(context(), np.random.default_rng(0))
    cmd = None
    for o in obs_list:
        cmd = planner.plan(o)
    assert cmd is not None
    return cmd


# ----------------------------------------------------------------------------- SFM


def test_sfm_goal_ahead_attracts_forward() -> None:
    f_a, _, _ = social_forces(
        np.zeros(2), np.zeros(2), np.array([3.0, 0.0]), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), **SFM_GAINS
    )
    assert f_a == pytest.approx([1.3 * 3.0, 0.0])
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    cmd = _plan(SFMPlanner(), [observation(robot, Person(id=0, x=4.5, y=0.0, vx=1.0))])
    assert cmd.v > 0 and cmd.w == pytest.approx(0.0, abs=1e-9)
    assert cmd.debug is not None and cmd.debug.mode == "follow"
    assert cmd.debug.goal == pytest.approx((3.0, 0.0))


def test_sfm_human_on_the_left_pushes_right() -> None:
    _, f_i, _ = social_forces(
        np.zeros(2),
        np.zeros(2),
        np.array([3.0, 0.0]),
        np.array([[0.5, 0.8]]),
        np.zeros((0, 2)),
        np.zeros(0),
        **SFM_GAINS,
    )
    assert f_i[1] < 0 and f_i[0] < 0
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=1.0)
    cmd = _plan(
        SFMPlanner(), [observation(robot, Person(id=0, x=4.5, y=0.0, vx=1.0), humans=people([(1, 0.8, 0.7, 0.0, 0.0)]))]
    )
    assert cmd.w < 0  # turns right, away from the human


def test_sfm_per_obstacle_normalisation_versus_released() -> None:
    pts = np.array([[0.0, 1.0], [0.0, 2.0], [0.0, 3.0], [0.0, 4.0]])
    d = np.linalg.norm(pts, axis=1)
    args = (np.zeros(2), np.zeros(2), np.array([3.0, 0.0]), np.zeros((0, 2)), pts, d)
    _, _, ours = social_forces(*args, **SFM_GAINS)
    _, _, rel = social_forces(*args, **SFM_GAINS, released_normalisation=True)
    expect = -sum(10.0 * math.exp((0.3 - di) / 0.5) for di in d)
    assert ours == pytest.approx([0.0, expect])
    assert rel[1] == pytest.approx(expect / math.sqrt((d**2).sum()) * 1.0, rel=0.5)
    assert abs(rel[1]) < abs(ours[1])


def test_omni_to_diff_heading_controller() -> None:
    assert omni_to_diff(0.0, 1.0, 0.0, 2.0) == pytest.approx((1.0, 0.0))
    v, w = omni_to_diff(0.0, 0.0, 1.0, 2.0)
    assert v == pytest.approx(0.0, abs=1e-12) and w == pytest.approx(2.0)
    assert omni_to_diff(0.0, 0.01, 0.0, 2.0) == (0.0, 0.0)


# ----------------------------------------------------------------------------- DWA


def test_dwa_drives_forward_toward_a_goal_ahead() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=0.5)
    cmd = _plan(DWAPlanner(), [observation(robot, Person(id=0, x=5.0, y=0.0, vx=1.0))])
    assert cmd.v == pytest.approx(0.7, abs=1e-9)  # top of the window (0.5 + 2.0 * 0.1)
    assert abs(cmd.w) < 0.05


def test_dwa_avoids_an_obstacle_in_front() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=1.0)
    target = Person(id=0, x=5.0, y=0.0, vx=1.0)
    free = _plan(DWAPlanner(), [observation(robot, target)])
    # a wall segment ahead, right of the centre line, 1.1 m away: clearance 1.1 - 1.045 m
    scan = scan_of_segments(robot, [((1.15, -1.0), (1.15, 0.1))])
    cmd = _plan(DWAPlanner(), [observation(robot, target, scan=scan)])
    assert cmd.v < free.v or cmd.w > free.w  # slows down or turns away (left)
    assert cmd.debug is not None and cmd.debug.path is not None
    # every point it plans through keeps the inflated clearance from the wall
    assert np.all(cmd.debug.path[:, 0] < 1.15 - 1.045 + 1e-9)


def test_dwa_rotates_in_place_deterministically_when_boxed_in() -> None:
    # driving at 1 m/s at a wall 1.1 m ahead: every admissible sample enters the 1.045 m margin
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=1.0)
    scan = scan_of_segments(robot, [((1.1, -3.0), (1.1, 3.0))])
    target = Person(id=0, x=0.5, y=2.0, vx=0.0)
    cmds = [_plan(DWAPlanner(), [observation(robot, target, scan=scan)]) for _ in range(2)]
    assert cmds[0].v == cmds[1].v and cmds[0].w == cmds[1].w
    assert cmds[0].v == pytest.approx(0.8)  # as slow as the window allows
    assert cmds[0].w == pytest.approx(math.pi * 0.1)  # turning toward the goal (left), window limit
    assert cmds[0].debug is not None and cmds[0].debug.info["feasible"] == 0.0
    # it escapes (no_feasible=escape): without the inflation it can still stop 0.1 m short of the wall
    assert cmds[0].debug.info["escape"] == 1.0
    rot = _plan(DWAPlanner(no_feasible="rotate"), [observation(robot, target, scan=scan)])
    assert rot.debug is not None and rot.debug.info["escape"] == 0.0 and (rot.v, rot.w) == (0.8, math.pi * 0.1)
    # the released behaviour is kept with its stop-anywhere window: then v = 0 is admissible (and, aiming at
    # the goal point with the distance-only arrival speed, chosen; the pursuit cost projects the arrival speed
    # on the heading and takes a slow admissible one)
    rel = _plan(DWAPlanner(window_includes_zero=True, goal_motion="static"), [observation(robot, target, scan=scan)])
    assert rel.v == pytest.approx(0.0, abs=0.02)
    rel = _plan(DWAPlanner(window_includes_zero=True), [observation(robot, target, scan=scan)])
    assert rel.debug is not None and rel.debug.info["feasible"] > 0.0 and 0.0 <= rel.v < 0.8


def test_dwa_brakes_for_a_wall_it_could_not_stop_before() -> None:
    """2 m/s toward a wall 1.5 m ahead: the one-step test with the 0.6 m inflation admits every sample of
    the window [1.8, 2.0] m/s, but none can stop (2 m/s^2: 0.81-1.0 m) 0.1 m short of the wall from where
    its step ends (1.5 - 0.18..0.2 - 0.445 m): the braking check leaves only the hardest braking."""
    from followbench.types import RobotSpec

    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=2.0)
    scan = scan_of_segments(robot, [((1.5, -3.0), (1.5, 3.0))])
    target = Person(id=0, x=0.5, y=4.0, vx=0.0)
    ctx = context()
    fast = type(ctx)(
        robot=RobotSpec(v_min_mps=-2.0, v_max_mps=2.0),
        lidar=ctx.lidar,
        visibility=ctx.visibility,
        follow=ctx.follow,
        dt_s=0.1,
    )
    for kw, brakes in (({}, True), ({"obstacle_braking_check": False, "velocity_cost": "max"}, False)):
        planner = DWAPlanner(**kw)
        planner.reset(fast, np.random.default_rng(0))
        cmd = planner.plan(observation(robot, target, scan=scan))
        if brakes:
            assert cmd.v == pytest.approx(1.8)
        else:
            assert cmd.v > 1.8


def test_dwa_traj_escapes_a_target_walking_at_it() -> None:
    from followbench_planners.reactive.dwa_traj import longest_clear

    clear = np.array([[0.5, 0.2, -0.1, -0.2], [0.5, 0.4, 0.1, -0.3], [0.4, 0.3, 0.2, -0.1], [-0.1, 0.5, 0.5, 0.5]])
    # rows 1 and 2 stay clear for 3 states, row 0 for 2, row 3 for none
    assert longest_clear(clear, 0.3).tolist() == [False, True, True, False]
    assert not longest_clear(np.full((3, 4), -1.0), 0.3).any()


def test_dwa_traj_tracks_a_curved_predicted_path() -> None:
    # the target walks along a circle (turning left); its filtered velocity points up-left
    robot = RobotState(x=-1.8, y=0.0, theta=0.0, v=1.0)
    obs = []
    for k in range(6):
        a = 0.15 * k
        tgt = Person(id=0, x=3.0 * math.sin(a), y=3.0 * (1 - math.cos(a)), vx=math.cos(a), vy=math.sin(a))
        obs.append(observation(robot, tgt, step=k))
    planner = DWATrajPlanner()
    cmd = _plan(planner, obs)
    assert cmd.v > 0.9 and cmd.w > 0.05  # follows the turn: forward and left
    assert cmd.debug is not None and cmd.debug.path is not None and cmd.debug.path.shape == (21, 2)
    assert cmd.debug.path[-1, 1] > 0.1


def test_search_mode_heads_to_the_prediction() -> None:
    robot = RobotState(x=-1.5, y=0.0, theta=0.0, v=0.5)
    seen = [observation(robot, Person(id=0, x=0.1 * k, y=0.0, vx=1.0), step=k) for k in range(3)]
    lost = [observation(robot, None, step=3 + k) for k in range(3)]
    for cls in (SFMPlanner, DWAPlanner, DWATrajPlanner):
        # released: 0.2 m behind the prediction 2 s after the last sighting (t = 0.2 s, x = 0.2 m, 1 m/s), held
        cmd = _plan(cls(search_goal_motion="fixed"), seen + lost)
        assert cmd.debug is not None and cmd.debug.mode == "search"
        assert cmd.debug.goal == pytest.approx((0.2 + 2.0 - 0.2, 0.0), abs=1e-6)
        assert cmd.v > 0
        # default (moving): held while the robot is 3.5 m away from it ...
        cmd = _plan(cls(), seen + lost)
        assert cmd.debug is not None and cmd.debug.goal == pytest.approx((2.0, 0.0), abs=1e-6)
        # ... and walking on at the predicted 1 m/s once the robot got within 1 m of it (at t = 0.3 s)
        near = RobotState(x=1.8, y=0.0, theta=0.0, v=0.5)
        lost_near = [observation(near, None, step=3 + k) for k in range(3)]
        cmd = _plan(cls(), seen + lost_near)
        assert cmd.debug is not None and cmd.debug.goal == pytest.approx((2.0 + 0.2, 0.0), abs=1e-6)


def test_never_seen_target_stands_still() -> None:
    cmd = _plan(DWAPlanner(), [observation(RobotState(x=0.0, y=0.0, theta=0.0), None)])
    assert (cmd.v, cmd.w) == (0.0, 0.0)


def test_params_override_and_validation() -> None:
    from followbench.errors import ParamError

    assert DWAPlanner(horizon_s="0.5").p["horizon_s"] == 0.5  # CLI strings are coerced
    with pytest.raises(ParamError):
        SFMPlanner(eta_trkk=1.0)


# ----------------------------------------------------------------------------- contract


class TestSFMContract(PlannerContractTests):
    def make_planner(self) -> SFMPlanner:
        return SFMPlanner()


class TestDWAContract(PlannerContractTests):
    def make_planner(self) -> DWAPlanner:
        return DWAPlanner()


class TestDWATrajContract(PlannerContractTests):
    def make_planner(self) -> DWATrajPlanner:
        return DWATrajPlanner()


def test_registered_through_the_entry_point() -> None:
    from followbench.plugins import get_registry

    reg = get_registry()
    for name, cls in (("sfm", SFMPlanner), ("dwa", DWAPlanner), ("dwa-traj", DWATrajPlanner)):
        assert reg.load("planner", name) is cls
        assert cls.name == name and cls.summary and cls.version >= 1
        assert all(spec.help for spec in cls.params)


def test_target_is_avoided_by_default() -> None:
    """avoid_target: the target repels the SFM robot and is a DWA obstacle disk."""
    from followbench_planners.reactive.dwa import obstacle_set

    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    obs = observation(robot, Person(id=0, x=1.0, y=0.0, vx=0.0, vy=0.0))
    for avoid, n in ((True, 1), (False, 0)):
        dwa = DWAPlanner(avoid_target=avoid)
        dwa.reset(context(), np.random.default_rng(0))
        c, r = obstacle_set(dwa.perceive(obs), 0.2 - 0.6)
        assert c.shape[0] == n and (n == 0 or abs(r[0] - (0.3 - 0.4)) < 1e-12)
        sfm = SFMPlanner(avoid_target=avoid)
        sfm.reset(context(), np.random.default_rng(0))
        f_i = sfm.plan(obs).debug.info["f_i"]
        assert (f_i > 1.0) if avoid else (f_i == 0.0)


def test_pre_layout_import_paths_are_the_moved_modules() -> None:
    import importlib

    moved = {
        "tracking": "common",
        "perception": "common",
        "following": "common",
        "search": "common",
        "base": "common",
        "sfm": "reactive",
        "dwa": "reactive",
        "dwa_traj": "reactive",
    }
    for name, family in moved.items():
        old = importlib.import_module(f"followbench_planners.{name}")
        new = importlib.import_module(f"followbench_planners.{family}.{name}")
        assert old is new, name
