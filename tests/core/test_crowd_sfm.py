"""Social-force and constant-velocity crowd models against closed-form values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.sim.crowd.cv import ConstantVelocityCrowd
from followbench.sim.crowd.sfm import SocialForceCrowd
from followbench.types import AgentSpec

DT = 0.1
K, A_AG, B_AG, A_ST, B_ST, SAFE, CUT = 1.5, 7.0, 0.3, 5.0, 0.25, 0.5, 5.0
NO_SEGS = np.zeros((0, 2, 2))
NO_CIRC = np.zeros((0, 3))
NO_ROBOT = np.zeros(5)


def _model(n: int, segs=NO_SEGS, circ=NO_CIRC, a_max: float = math.inf, params=None) -> SocialForceCrowd:
    m = SocialForceCrowd()
    agents = [AgentSpec(id=i, start=(0.0, 0.0), waypoints=(), a_max_mps2=a_max) for i in range(n)]
    m.reset(agents, segs, circ, params or {}, DT, np.random.default_rng(0))
    return m


def test_goal_force_one_agent() -> None:
    m = _model(1)
    v, pref = np.array([[0.2, -0.1]]), np.array([[1.0, 0.5]])
    f = m.forces(np.zeros((1, 2)), v, pref, NO_ROBOT, np.ones(1, bool))
    np.testing.assert_allclose(f, K * (pref - v), atol=1e-12)
    np.testing.assert_allclose(
        m.step(np.zeros((1, 2)), v, pref, NO_ROBOT, np.ones(1, bool)), v + DT * K * (pref - v), atol=1e-12
    )


def test_two_agents_closed_form() -> None:
    m = _model(2)
    p = np.array([[0.0, 0.0], [1.3, 0.0]])
    z = np.zeros((2, 2))
    f = m.forces(p, z, z, NO_ROBOT, np.zeros(2, bool))
    d = 1.3 - 0.6  # surface distance
    mag = A_AG * math.exp((SAFE - d) / B_AG)
    np.testing.assert_allclose(f, [[-mag, 0.0], [mag, 0.0]], rtol=1e-12)


def test_agent_beyond_cutoff_ignored() -> None:
    m = _model(2)
    p = np.array([[0.0, 0.0], [0.6 + CUT + 0.01, 0.0]])
    z = np.zeros((2, 2))
    np.testing.assert_allclose(m.forces(p, z, z, NO_ROBOT, np.zeros(2, bool)), 0.0)


def test_wall_segment_closed_form() -> None:
    segs = np.array([[[-5.0, 0.0], [5.0, 0.0]]])
    m = _model(1, segs=segs)
    p = np.array([[1.0, 0.8]])
    z = np.zeros((1, 2))
    f = m.forces(p, z, z, NO_ROBOT, np.zeros(1, bool))
    d = 0.8 - 0.3
    np.testing.assert_allclose(f, [[0.0, A_ST * math.exp((0.5 * SAFE - d) / B_ST)]], rtol=1e-12)
    # beyond the segment's end the nearest point is the end point
    p = np.array([[6.0, 1.0]])
    f = m.forces(p, z, z, NO_ROBOT, np.zeros(1, bool))
    dist = math.hypot(1.0, 1.0)
    mag = A_ST * math.exp((0.5 * SAFE - (dist - 0.3)) / B_ST)
    np.testing.assert_allclose(f, [[mag / dist, mag / dist]], rtol=1e-12)


def test_circle_obstacle_closed_form() -> None:
    m = _model(1, circ=np.array([[0.0, 0.0, 1.0]]))
    p = np.array([[0.0, -2.0]])
    z = np.zeros((1, 2))
    f = m.forces(p, z, z, NO_ROBOT, np.zeros(1, bool))
    d = 2.0 - 1.0 - 0.3
    np.testing.assert_allclose(f, [[0.0, -A_ST * math.exp((0.5 * SAFE - d) / B_ST)]], rtol=1e-12)


def test_robot_only_for_reacting_agents() -> None:
    m = _model(2)
    p = np.array([[0.0, 0.0], [0.0, 20.0]])
    robot = np.array([1.0, 0.0, 0.0, 0.0, 0.445])
    z = np.zeros((2, 2))
    f = m.forces(p, z, z, robot, np.array([True, False]))
    mag = A_AG * math.exp((SAFE - (1.0 - 0.3 - 0.445)) / B_AG)
    np.testing.assert_allclose(f[0], [-mag, 0.0], rtol=1e-12)
    f = m.forces(p, z, z, robot, np.array([False, False]))
    np.testing.assert_allclose(f, 0.0)


def test_limits_and_overrides() -> None:
    m = _model(1, a_max=1.0)
    v = m.step(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[10.0, 0.0]]), NO_ROBOT, np.ones(1, bool))
    np.testing.assert_allclose(v, [[0.1, 0.0]])  # |dv| <= a_max * dt
    m = _model(1, params={"gain_k": 3.0})
    f = m.forces(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[1.0, 0.0]]), NO_ROBOT, np.ones(1, bool))
    np.testing.assert_allclose(f, [[3.0, 0.0]])
    m = SocialForceCrowd()
    m.reset(
        [AgentSpec(id=0, start=(0, 0), waypoints=(), overrides=(("gain_k", 2.0),))],
        NO_SEGS,
        NO_CIRC,
        {},
        DT,
        np.random.default_rng(0),
    )
    f = m.forces(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[1.0, 0.0]]), NO_ROBOT, np.ones(1, bool))
    np.testing.assert_allclose(f, [[2.0, 0.0]])


def test_speed_clipped() -> None:
    m = _model(1)
    v = m.step(np.zeros((1, 2)), np.array([[1.4, 0.0]]), np.array([[30.0, 0.0]]), NO_ROBOT, np.ones(1, bool))
    assert np.linalg.norm(v) == pytest.approx(1.5)


def test_constant_velocity() -> None:
    m = ConstantVelocityCrowd()
    agents = [AgentSpec(id=0, start=(0, 0), waypoints=()), AgentSpec(id=1, start=(0, 0), waypoints=())]
    m.reset(agents, NO_SEGS, NO_CIRC, {}, DT, np.random.default_rng(0))
    v0 = np.array([[0.0, 0.0], [1.0, 0.0]])
    pref = np.array([[1.0, 0.0], [1.0, 0.0]])
    v = m.step(np.zeros((2, 2)), v0, pref, NO_ROBOT, np.ones(2, bool))
    np.testing.assert_allclose(v, [[0.1, 0.0], [1.0, 0.0]])  # a_max 1.0 m/s^2 from rest
