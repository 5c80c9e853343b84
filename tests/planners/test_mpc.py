"""The MPC planner (mpc): contract, obstacles handed to the solver, failures, debug output."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.params import compat_values
from followbench.testing import PlannerContractTests
from followbench.types import FollowConfig, Person, RobotState
from followbench_planners.mpc.mpc import MPCPlanner
from followbench_planners.mpc.rda import RDAResult

from .helpers import context, observation, people, scan_of_segments


def _plan(planner: MPCPlanner, obs_list: list) -> object:  # type: ignore[type-arg]
    planner.reset(context(), np.random.default_rng(0))
    cmd = None
    for o in obs_list:
        cmd = planner.plan(o)
    return cmd


class TestMPCContract(PlannerContractTests):
    def make_planner(self) -> MPCPlanner:
        return MPCPlanner()


@pytest.mark.slow
class TestMPCReleasedContract(PlannerContractTests):
    """Every released option at once (the contract of the defaults is checked above)."""

    def make_planner(self) -> MPCPlanner:
        return MPCPlanner(**compat_values(MPCPlanner.params, "released"))


def test_registered_through_the_entry_point() -> None:
    from followbench.plugins import get_registry

    reg = get_registry()
    assert reg.load("planner", "mpc") is MPCPlanner
    assert MPCPlanner.summary and all(spec.help for spec in MPCPlanner.params)
    released = compat_values(MPCPlanner.params, "released")
    # every released behaviour of the family is declared (docs/fidelity.md names each)
    assert {
        "tie_first_control",
        "released_clusters",
        "people_motion",
        "people_shape",
        "dbscan_eps_m",
        "dbscan_min_samples",
        "dual_penalty",
        "exact_penalty",
        "dynamics_model",
        "warm_start",
        "slot_padding",
    } <= set(released)
    assert released["dbscan_eps_m"] == 2.0 and released["dbscan_min_samples"] == 6


def test_follows_with_the_planned_horizon_in_the_debug_output() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    cmd = _plan(MPCPlanner(), [observation(robot, Person(id=0, x=4.0, y=0.0, vx=1.0))])
    assert cmd.v == pytest.approx(0.2, abs=1e-3)  # a_max dt from standstill, toward the goal 2.5 m ahead
    assert cmd.debug is not None and cmd.debug.mode == "follow"
    assert cmd.debug.goal == pytest.approx((2.5, 0.0))
    path = cmd.debug.path
    assert path is not None and path.shape == (11, 2) and path[-1, 0] > path[0, 0]
    info = cmd.debug.info
    for key in ("iterations", "primal_residual", "dual_residual", "min_safety_distance", "solve_ms", "failures"):
        assert key in info
    assert info["failures"] == 0.0 and info["status"] == 1.0


def test_people_are_moving_disks_and_the_target_a_disk() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    hum = people([(1, 2.0, 1.0, 0.0, -1.0)])
    p = MPCPlanner()
    p.reset(context(), np.random.default_rng(0))
    obs = observation(robot, Person(id=0, x=4.0, y=0.0, vx=1.0), humans=hum)
    per = p.perceive(obs)
    o, dropped = p.obstacles(obs, per)
    assert dropped == 0 and len(o) == 2
    disks = o.counts == 1
    assert disks.all() and o.radii == pytest.approx([0.3, 0.5])  # the target inflated by target_margin_m
    assert o.velocities[0] == pytest.approx([0.0, -1.0], abs=1e-9)  # the Kalman track (exact measurement)
    assert o.vertices[1, 0] == pytest.approx([4.0, 0.0])  # the target, walking on at 1 m/s (no turn yet)
    assert np.allclose(o.displacement(np.arange(1, 4), 0.1)[1], [[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]])
    # released: static squares, the target not avoided
    p2 = MPCPlanner(people_motion="static", people_shape="square", avoid_target=False)
    p2.reset(context(), np.random.default_rng(0))
    per2 = p2.perceive(obs)
    o2, _ = p2.obstacles(obs, per2)
    assert len(o2) == 1 and o2.counts[0] == 4 and np.all(o2.velocities == 0.0)
    assert o2.vertices[0].min(axis=0) == pytest.approx([1.7, 0.7]) and o2.vertices[0].max(axis=0) == pytest.approx(
        [2.3, 1.3]
    )


def test_released_clusters_merge_people_and_walls() -> None:
    """eps 2.0 on the raw scan: a human 1 m from a wall becomes part of the wall's box."""
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    wall = [((-1.0, 2.0), (4.0, 2.0))]
    hum = people([(1, 1.5, 1.0, 0.0, 0.0)])
    ours = MPCPlanner()
    rel = MPCPlanner(released_clusters=True, dbscan_eps_m=2.0, dbscan_min_samples=6)
    for p in (ours, rel):
        p.reset(context(), np.random.default_rng(0))
    scan = scan_of_segments(robot, wall)
    # the human's disk as scan points too (the simulator's LiDAR sees people)
    ang = np.linspace(0, 2 * math.pi, 40, endpoint=False)
    pts = np.column_stack((1.5 + 0.3 * np.cos(ang), 1.0 + 0.3 * np.sin(ang)))
    from .helpers import scan_of_points

    s2 = scan_of_points(robot, pts)
    merged = np.minimum(np.asarray(scan.ranges), np.asarray(s2.ranges))
    scan = type(scan)(angles=scan.angles, ranges=merged, range_max_m=scan.range_max_m)
    obs = observation(robot, Person(id=0, x=-3.0, y=0.0, vx=-1.0), humans=hum, scan=scan)
    r_ours = ours.scan_rectangles(obs, ours.perceive(obs))
    r_rel = rel.scan_rectangles(obs, rel.perceive(obs))
    # ours: the wall alone (the human's points removed); released: one box reaching down to the human
    assert r_ours.shape[0] == 1 and r_ours[0][:, 1].min() > 1.9
    assert r_rel.shape[0] == 1 and r_rel[0][:, 1].min() < 1.0


def test_solver_failure_gives_the_zero_command_and_is_counted() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=1.0)
    p = MPCPlanner()
    p.reset(context(), np.random.default_rng(0))

    def broken(*a: object, **k: object) -> RDAResult:
        raise np.linalg.LinAlgError("singular")

    p.solver.solve = broken  # type: ignore[method-assign]
    cmd = p.plan(observation(robot, Person(id=0, x=3.0, y=0.0, vx=1.0)))
    assert cmd.v == 0.0 and cmd.w == 0.0
    assert cmd.debug is not None and cmd.debug.info["failures"] == 1.0 and cmd.debug.info["status"] == -1.0


def test_a_box_overlapping_the_robot_is_dropped() -> None:
    """A perception box over the robot's footprint (an artefact: a real one would be a
    collision) is dropped and counted; the plan goes on."""
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    p = MPCPlanner()
    p.reset(context(), np.random.default_rng(0))
    obs = observation(robot, Person(id=0, x=3.0, y=0.0, vx=1.0))
    per = p.perceive(obs)
    box = np.array(
        [[[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]], [[2.0, 2.0], [2.5, 2.0], [2.5, 2.5], [2.0, 2.5]]]
    )
    p.scan_rectangles = lambda o, q: box  # type: ignore[method-assign]
    o, dropped = p.obstacles(obs, per)
    assert dropped == 1 and len(o) == 2  # the far box and the target
    cmd = p.control(obs, per)
    assert cmd.info is not None and cmd.info["status"] >= 0.0


def test_deterministic_in_side_following() -> None:
    follow = FollowConfig(mode="side", side="left")
    seq = [
        observation(
            RobotState(x=0.1 * k, y=-1.5, theta=0.0, v=1.0),
            Person(id=0, x=0.1 * k, y=0.0, vx=1.0),
            step=k,
            humans=people([(1, 2.0 + 0.05 * k, 1.0, -0.5, 0.0)]),
            follow=follow,
        )
        for k in range(15)
    ]
    runs = []
    for _ in range(2):
        p = MPCPlanner()
        p.reset(context(follow), np.random.default_rng(3))
        runs.append([(c.v, c.w) for c in (p.plan(o) for o in seq)])
    assert runs[0] == runs[1]
    assert all(math.isfinite(v) and math.isfinite(w) for v, w in runs[0])
