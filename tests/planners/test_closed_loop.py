"""Closed-loop smoke test on the reference simulator: a target walking straight along a
corridor, the robot starting 1.5 m behind it. Every planner must keep it visible, never
collide, and end near the following distance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.types import AgentSpec, PlannerContext, PolygonObstacle, RobotState, WorldSpec
from followbench_planners.reactive.dwa import DWAPlanner
from followbench_planners.reactive.dwa_traj import DWATrajPlanner
from followbench_planners.reactive.sfm import SFMPlanner

sim_mod = pytest.importorskip("followbench.sim.simulator")


def _world() -> WorldSpec:
    walls = (
        PolygonObstacle(vertices=((-3.0, 2.5), (25.0, 2.5), (25.0, 2.8), (-3.0, 2.8)), name="north"),
        PolygonObstacle(vertices=((-3.0, -2.8), (25.0, -2.8), (25.0, -2.5), (-3.0, -2.5)), name="south"),
    )
    return WorldSpec(
        bounds=(-4.0, -4.0, 26.0, 4.0),
        obstacles=walls,
        robot_start=RobotState(x=0.0, y=0.0, theta=0.0),
        target=AgentSpec(
            id=0, start=(1.5, 0.0), waypoints=((15.0, 0.0),), v_pref_mps=1.0, plan_path=False, yields_to_robot=False
        ),
        humans=(),
        time_limit_steps=120,
    )


def _episode(planner) -> tuple[list[float], list[bool], float]:  # type: ignore[no-untyped-def]
    world = _world()
    sim = sim_mod.ReferenceSimulator()
    res = sim.reset(world, 0)
    planner.reset(
        PlannerContext(
            robot=world.robot, lidar=world.lidar, visibility=world.visibility, follow=world.follow, dt_s=world.dt_s
        ),
        np.random.default_rng(0),
    )
    dists, visible = [], []
    for _ in range(120):
        cmd = planner.plan(res.observation)
        res = sim.step(cmd.v, cmd.w)
        st = res.state
        assert not st.collisions, f"{planner.name} collided: {st.collisions}"
        visible.append(st.target_visible)
        dists.append(math.hypot(st.target.x - st.robot.x, st.target.y - st.robot.y))
    return dists, visible, st.target.x


@pytest.mark.parametrize("planner", [SFMPlanner(), DWATrajPlanner(), DWAPlanner()], ids=["sfm", "dwa-traj", "dwa"])
def test_follows_a_straight_walker(planner) -> None:  # type: ignore[no-untyped-def]
    dists, visible, target_x = _episode(planner)
    assert np.mean(visible) > 0.95
    assert target_x > 10.0  # the target really walked
    # steady state: close to the 1.5 m following distance
    assert 1.0 < float(np.median(dists[60:])) < 2.5, (planner.name, np.median(dists[60:]))


def test_released_dwa_overshoots_but_does_not_collide() -> None:
    """The one-step DWA with the released velocity cost (v_max - v) never slows for the
    goal: with a physical 2 m/s^2 brake it overshoots and circles (the released window
    allowed an instant stop). It must still never collide."""
    dists, _, _ = _episode(DWAPlanner())
    assert min(dists) > 0.6
