"""ReferenceSimulator: step order, determinism, observations, with_robot=False."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.errors import WorldSpecError
from followbench.sim.simulator import (
    CONTACT_CREEP,
    ContactFreezeSimulator,
    ReferenceSimulator,
    ReleasedSimulator,
    StaleSensingSimulator,
)
from followbench.types import AgentSpec, CircleObstacle, CrowdSpec, PolygonObstacle, RobotState, WorldSpec


def world(model: str = "cv", **kw: object) -> WorldSpec:
    base: dict[str, object] = dict(
        bounds=(0.0, 0.0, 20.0, 10.0),
        obstacles=(
            PolygonObstacle(vertices=((9.0, 7.0), (11.0, 7.0), (11.0, 9.0), (9.0, 9.0)), name="box"),
            CircleObstacle(center=(15.0, 2.0), radius=0.4, name="pillar"),
        ),
        robot_start=RobotState(x=2.0, y=5.0, theta=0.0),
        target=AgentSpec(id=0, start=(3.5, 5.0), waypoints=((18.0, 5.0),), plan_path=False, yields_to_robot=False),
        humans=(
            AgentSpec(id=7, start=(12.0, 5.3), waypoints=((2.0, 5.3),), plan_path=False),
            AgentSpec(id=8, start=(6.0, 2.0), waypoints=((6.0, 9.0),), plan_path=False, after_last="reverse"),
        ),
        crowd=CrowdSpec(model=model),
    )
    base.update(kw)
    return WorldSpec(**base)  # type: ignore[arg-type]


def run(w: WorldSpec, seed: int, n: int = 40):  # type: ignore[no-untyped-def]
    sim = ReferenceSimulator()
    out = [sim.reset(w, seed)]
    for k in range(n):
        out.append(sim.step(1.0, 0.2 * math.sin(0.1 * k)))
    return sim, out


def test_reset_observation() -> None:
    sim = ReferenceSimulator()
    r = sim.reset(world(), 0)
    s, o = r.state, r.observation
    assert s.step == 0 and o.step == 0 and s.t_s == 0.0
    assert (s.target.x, s.target.y) == (3.5, 5.0) and s.target_visible and o.target is not None
    assert s.humans.ids.tolist() == [7, 8] and o.scan.ranges.shape == (200,)
    assert sim.context.dt_s == 0.1 and len(sim.routes_xy) == 3
    assert not s.humans.positions.flags.writeable and not o.scan.ranges.flags.writeable


@pytest.mark.parametrize("model", ["cv", "orca"])
def test_determinism_bit_identical(model: str) -> None:
    _, a = run(world(model), 5)
    _, b = run(world(model), 5)
    for ra, rb in zip(a, b, strict=True):
        assert ra.state.robot == rb.state.robot
        np.testing.assert_array_equal(ra.state.humans.positions, rb.state.humans.positions)
        np.testing.assert_array_equal(ra.observation.scan.ranges, rb.observation.scan.ranges)
        assert ra.state.target == rb.state.target and ra.state.collisions == rb.state.collisions


def test_robot_motion_and_clipping() -> None:
    sim = ReferenceSimulator()
    sim.reset(world(), 0)
    r = sim.step(1.5, 0.0)
    assert r.clipped and r.executed_v == pytest.approx(0.2)
    assert r.state.robot.x == pytest.approx(2.02) and r.state.t_s == pytest.approx(0.1)


def test_sensing_after_motion() -> None:
    # the target walks at 1.5 m/s straight ahead of a standing robot: beam 100 (+x) sees its new position
    sim = ReferenceSimulator()
    sim.reset(world(humans=()), 0)
    r = sim.step(0.0, 0.0)
    tx = r.state.target.x
    assert tx > 3.5
    assert r.observation.scan.ranges[100] == pytest.approx(tx - 0.3 - 2.0)
    assert r.observation.target is not None and r.observation.target.x == tx


def test_released_sensing_order_sees_the_people_one_step_late() -> None:
    """``released-sensing``: the robot moves and senses, then the people move. Beam 100 (+x) of a
    standing robot sees the walking target where it stood before this step (3.5 m at step 1, hand
    worked: 3.5 - 0.3 - 2.0), the observation's people are the previous state's, and the truth
    (positions, collisions) is the reference simulator's, step for step."""
    w = world("orca")
    ref, stale = ReferenceSimulator(), StaleSensingSimulator()
    prev = ref.reset(w, 3).state
    stale.reset(w, 3)
    r = stale.step(0.0, 0.0)
    assert r.observation.scan.ranges[100] == pytest.approx(3.5 - 0.3 - 2.0)
    assert r.observation.target is not None and r.observation.target.x == 3.5 < r.state.target.x
    prev = ref.step(0.0, 0.0).state
    for k in range(30):
        a, b = ref.step(1.0, 0.2 * math.sin(0.1 * k)), stale.step(1.0, 0.2 * math.sin(0.1 * k))
        assert a.state.robot == b.state.robot == b.observation.robot
        np.testing.assert_array_equal(a.state.humans.positions, b.state.humans.positions)
        assert a.state.collisions == b.state.collisions and b.observation.step == a.observation.step
        seen = b.observation.humans
        rows = [prev.humans.ids.tolist().index(i) for i in seen.ids.tolist()]
        np.testing.assert_array_equal(seen.positions, prev.humans.positions[rows])
        if b.observation.target is not None:
            assert (b.observation.target.x, b.observation.target.y) == (prev.target.x, prev.target.y)
        assert b.state.target_visible == (b.observation.target is not None)  # the visibility as sensed
        prev = a.state
    assert stale.name == "released-sensing"


def test_released_contact_rule_freezes_then_creeps() -> None:
    """``released-contact``: a human 3 cm from the standing robot's front face (x = 2.35 m; inside the
    5 cm dilation) stops for one step, then moves at 1/20 of its crowd velocity until it is clear;
    a human clear of everything moves as in the reference simulator."""
    touching = AgentSpec(id=7, start=(2.35 + 0.3 + 0.03, 5.0), waypoints=((7.68, 5.0),), plan_path=False)
    free = AgentSpec(id=8, start=(10.0, 2.0), waypoints=((10.0, 9.0),), plan_path=False)
    target = AgentSpec(id=0, start=(12.0, 5.0), waypoints=((18.0, 5.0),), plan_path=False, yields_to_robot=False)
    w = world("cv", humans=(touching, free), target=target)
    ref, frozen = ReferenceSimulator(), ContactFreezeSimulator()
    a0, b0 = ref.reset(w, 0).state, frozen.reset(w, 0).state
    a1, b1 = ref.step(0.0, 0.0).state, frozen.step(0.0, 0.0).state
    moved = a1.humans.positions - a0.humans.positions
    assert np.hypot(*moved[0]) > 0.005  # the reference lets it walk away (accelerating from rest)
    np.testing.assert_array_equal(b1.humans.positions[0], b0.humans.positions[0])  # step 1: stopped
    np.testing.assert_array_equal(b1.humans.positions[1], a1.humans.positions[1])  # the free human: as ref
    b2 = frozen.step(0.0, 0.0).state
    creep = b2.humans.positions[0] - b1.humans.positions[0]
    assert np.hypot(*creep) == pytest.approx(CONTACT_CREEP * np.hypot(*moved[0]), rel=1e-9)  # then 1/20
    for _ in range(150):  # it creeps until it is clear of the 5 cm, then walks on
        last = frozen.step(0.0, 0.0).state
    assert last.humans.positions[0, 0] > 4.0
    assert ReleasedSimulator.contact_freeze and ReleasedSimulator.stale_sensing


def test_collision_reported_not_stopping() -> None:
    w = world(robot_start=RobotState(x=8.4, y=8.0, theta=0.0), humans=())
    sim = ReferenceSimulator()
    sim.reset(w, 0)
    hits = []
    for _ in range(10):
        hits += list(sim.step(1.5, 0.0).state.collisions)
    assert hits and hits[0].kind == "obstacle" and hits[0].index == 0


def test_only_visible_humans_in_observation() -> None:
    # human 8 hidden behind the box from the robot's point of view
    w = world(
        robot_start=RobotState(x=10.0, y=5.0, theta=0.0),
        target=AgentSpec(id=0, start=(13.0, 5.0), waypoints=((18.0, 5.0),), plan_path=False),
        humans=(AgentSpec(id=8, start=(10.0, 9.6), waypoints=((10.0, 9.6),), plan_path=False),),
    )
    r = ReferenceSimulator().reset(w, 0)
    assert r.state.humans_visible.tolist() == [False] and len(r.observation.humans) == 0


def test_without_robot_target_finishes() -> None:
    sim = ReferenceSimulator()
    r = sim.reset(world(humans=()), 1, with_robot=False)
    steps = 0
    while not r.state.target_done and steps < 500:
        r = sim.step(0.0, 0.0)
        steps += 1
        assert r.state.collisions == () and not r.state.target_visible
    assert 90 <= steps <= 120  # 14.5 m at <= 1.5 m/s (accelerating from rest)


def test_bad_world_fails_at_reset() -> None:
    with pytest.raises(WorldSpecError, match=r"^human 0: starts inside obstacle 0 \(box\)$"):
        ReferenceSimulator().reset(world(humans=(AgentSpec(id=7, start=(10.0, 8.0), waypoints=()),)), 0)


def test_render_png(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from followbench.sim.render import render_png

    sim = ReferenceSimulator()
    r = sim.reset(world(), 0)
    out = render_png(
        tmp_path / "new-folder" / "w.png",  # the folder is created
        world(),
        state=r.state,
        scan=r.observation.scan,
        routes=sim.routes_xy,
        planned_path=[[2.0, 5.0], [3.0, 5.0]],
        title="t",
    )
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize("model", ["cv", "orca"])
def test_shared_sensing_terms_match_standalone_calls(model: str) -> None:
    """The simulator computes the people's disk terms once per step and shares them with the
    collision broad phase, the LiDAR and the visibility: every step's scan, visible fractions
    and collisions equal the standalone calls (which compute their own terms), bit for bit."""
    from followbench.sim.collision import robot_collisions
    from followbench.sim.lidar import Lidar
    from followbench.sim.visibility import visible_fractions

    w = world(model)
    sim, out = run(w, 3, 60)
    sw = sim.static_world
    lidar = Lidar(w.lidar)
    sim2 = ReferenceSimulator()
    res = sim2.reset(w, 3)
    for k in range(60):
        res = sim2.step(1.0, 0.2 * math.sin(0.1 * k))
        st, rb = res.state, res.state.robot
        pos = np.vstack(([st.target.x, st.target.y], st.humans.positions))
        radii = np.concatenate(([st.target.radius], st.humans.radii))
        ids = np.concatenate(([st.target.id], st.humans.ids))
        assert np.array_equal(res.observation.scan.ranges, lidar.scan((rb.x, rb.y, rb.theta), sw, pos, radii).ranges)
        frac = visible_fractions((rb.x, rb.y), rb.theta, pos, radii, sw, w.visibility)
        assert frac[0] == st.target_visible_fraction
        assert np.array_equal(frac[1:] >= w.visibility.min_visible_fraction, st.humans_visible)
        assert robot_collisions(rb.x, rb.y, rb.theta, w.robot, sw, pos, radii, ids) == st.collisions
        assert np.array_equal(res.observation.scan.ranges, out[k + 1].observation.scan.ranges)


def test_record_maker_builds_the_same_frozen_records() -> None:
    """The simulator builds its per-step records with ``world.record_maker`` (slots written
    directly, no frozen ``__setattr__``): equal to the dataclass constructor's, same
    defaults, still frozen; classes it cannot handle get the class itself."""
    import dataclasses

    from followbench.sim.world import record_maker
    from followbench.types import LidarScan, People, Person, RobotState, StepResult

    make = record_maker(RobotState)
    assert make is not RobotState
    a, b = make(x=1.0, y=-2.0, theta=0.5), RobotState(x=1.0, y=-2.0, theta=0.5)
    assert type(a) is RobotState and a == b and hash(a) == hash(b) and (a.v, a.w) == (0.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.x = 3.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        make(1.0, 2.0, 0.0)  # keyword-only, like the class
    with pytest.raises(TypeError):
        make(x=1.0, y=2.0)  # theta is required
    p = record_maker(Person)(id=3, x=1.0, y=2.0)
    assert p == Person(id=3, x=1.0, y=2.0) and p.radius == 0.3
    ids, xy = np.arange(2), np.zeros((2, 2))
    assert record_maker(People)(ids=ids, positions=xy, velocities=xy, radii=np.ones(2)).positions is xy
    scan = record_maker(LidarScan)(angles=np.zeros(3), ranges=np.ones(3), range_max_m=5.0)
    assert scan.range_min_m == 0.0
    assert record_maker(StepResult) is not StepResult

    @dataclasses.dataclass(frozen=True)
    class NoSlots:
        x: float

    @dataclasses.dataclass(frozen=True, slots=True)
    class WithPostInit:
        x: float

        def __post_init__(self) -> None:
            pass

    assert record_maker(NoSlots) is NoSlots
    assert record_maker(WithPostInit) is WithPostInit
