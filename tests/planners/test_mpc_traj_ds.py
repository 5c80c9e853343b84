"""MPC w/ Traj. (mpc-traj) and MPC w/ DS (mpc-ds): hand-worked cases and the contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from followbench.params import compat_values
from followbench.sim.robot import integrate
from followbench.sim.visibility import visible_fractions
from followbench.sim.world import compile_world
from followbench.testing import PlannerContractTests
from followbench.types import AgentSpec, People, Person, RobotSpec, RobotState, VisibilitySpec, WorldSpec, readonly
from followbench_planners.mpc.dubins import dubins_length, dubins_path
from followbench_planners.mpc.mpc import MPCPlanner
from followbench_planners.mpc.mpc_ds import MPCDSPlanner
from followbench_planners.mpc.mpc_traj import (
    MPCTrajPlanner,
    held_prediction_headings,
    prediction_headings,
    resample_path,
)
from followbench_planners.mpc.search_field import (
    fluid,
    half_disk_lattice,
    overtake,
    triangle_overlap,
    viewing_triangles,
)

from .helpers import context, observation, people


class TestMPCTrajContract(PlannerContractTests):
    def make_planner(self) -> MPCTrajPlanner:
        return MPCTrajPlanner()


class TestMPCDSContract(PlannerContractTests):
    def make_planner(self) -> MPCDSPlanner:
        return MPCDSPlanner()


def test_registered_with_their_released_options() -> None:
    from followbench.plugins import get_registry

    reg = get_registry()
    assert reg.load("planner", "mpc-traj") is MPCTrajPlanner
    assert reg.load("planner", "mpc-ds") is MPCDSPlanner
    for cls in (MPCTrajPlanner, MPCDSPlanner):
        assert all(spec.help for spec in cls.params)
    traj = {s.name: s for s in MPCTrajPlanner.params}
    assert traj["horizon"].default == 20 and traj["wu"].default == 2.0 and traj["nis_threshold"].default == 4.0
    assert "ref_speed_mps" not in traj  # derived from the target's speed
    assert traj["wo"].default == 0.0  # the released wo is accepted and unused
    ds = compat_values(MPCDSPlanner.params, "released")
    assert ds["released_clusters"] is True and ds["occupancy_clearance_m"] == 0.1
    assert "dbscan_eps_m" not in ds  # the released MPC w/ DS clusters at eps 0.5 / 3, as ours


# ----------------------------------------------------------------------------- mpc-traj


def _walker(k: int, turn_at: int | None = None) -> Person:
    """A target walking +x at 1 m/s, turning sharply to +y at step ``turn_at``."""
    if turn_at is None or k < turn_at:
        return Person(id=0, x=2.0 + 0.1 * k, y=0.0, vx=1.0, vy=0.0)
    j = k - turn_at
    return Person(id=0, x=2.0 + 0.1 * turn_at, y=0.1 * j, vx=0.0, vy=1.0)


def _run(planner: object, targets: list[Person]) -> list:  # type: ignore[type-arg]
    planner.reset(context(), np.random.default_rng(0))  # type: ignore[attr-defined]
    out = []
    for k, t in enumerate(targets):
        robot = RobotState(x=t.x - 1.8, y=t.y, theta=0.0, v=1.0)
        out.append(planner.plan(observation(robot, t, step=k)))  # type: ignore[attr-defined]
    return out


def test_nis_brake_fires_on_a_sharp_turn_and_not_on_a_straight_walker() -> None:
    straight = _run(MPCTrajPlanner(), [_walker(k) for k in range(30)])
    assert all(c.debug.mode == "follow" for c in straight)
    assert all(c.debug.info["nis"] < 4.0 for c in straight)
    assert all(c.v > 0.0 for c in straight[1:])
    turned = _run(MPCTrajPlanner(), [_walker(k, turn_at=20) for k in range(25)])
    modes = [c.debug.mode for c in turned]
    assert modes[:20] == ["follow"] * 20
    assert "brake" in modes[20:]  # the velocity jumped by 1.4 m/s: NIS > 4
    for c in turned:
        if c.debug.mode == "brake":
            assert c.v == 0.0 and c.w == 0.0 and c.debug.info["nis"] > 4.0


def test_reference_is_the_predicted_trajectory_resampled_at_the_target_speed() -> None:
    """Straight walker at 1 m/s: the reference starts at the following pose 1.8 m behind the
    first predicted position and advances (1 - 0.3) m/s x 0.1 s per step."""
    c = _run(MPCTrajPlanner(), [_walker(k) for k in range(5)])[-1]
    info = c.debug.info
    xs = np.array([info[f"ref_x_{k}"] for k in range(21)])
    ys = np.array([info[f"ref_y_{k}"] for k in range(21)])
    t = _walker(4)
    assert xs[0] == pytest.approx(t.x + 0.1 - 1.8, abs=0.02)  # first predicted position (one step ahead)
    assert np.allclose(np.diff(xs), 0.07, atol=0.005) and np.allclose(ys, 0.0, atol=1e-6)


def _stopper(k: int, stop: int = 20) -> Person:
    """A target walking +x at 1 m/s that stops at step ``stop`` and stands."""
    if k < stop:
        return Person(id=0, x=2.0 + 0.1 * k, y=0.0, vx=1.0, vy=0.0)
    return Person(id=0, x=2.0 + 0.1 * stop, y=0.0, vx=0.0, vy=0.0)


@pytest.mark.parametrize("variant", ["held", "differences"])
def test_a_stopped_target_keeps_the_reference_behind_it(variant: str) -> None:
    """The target stops at x = 4 m. Its CVKF velocity decays through zero and reverses in
    sub-millimetre steps; atan2 of those steps (released) turns the predicted target round, and the
    back-following reference 1.8 m behind it jumps to x = 5.8 m, the far side. Ours holds the
    heading below the heading hold's 0.01 m/s and the reference stays behind the target."""
    out = _run(MPCTrajPlanner(prediction_heading=variant), [_stopper(k) for k in range(120)])
    ends = np.array([c.debug.info["ref_x_20"] for c in out])
    assert ends[:20].max() < 4.0  # walking: behind the target either way
    far = np.flatnonzero(ends > 4.0)
    if variant == "held":
        assert far.size == 0 and np.allclose(ends[60:], 4.0 - 1.8, atol=0.05)
    else:
        assert far.size > 20 and ends[far].min() > 5.5  # the released flip, on the far side for good


@pytest.mark.parametrize("variant", ["via", "none"])
def test_a_target_between_the_robot_and_its_pose_is_gone_round(variant: str) -> None:
    """The target walks +x at 1 m/s towards the robot, which stands 1.6 m ahead of it, facing it;
    the back-following poses are behind the target. The trajectory reference (none, the behaviour
    before target_detour) lies behind the target on its line, so the straight way there runs
    through it; via tracks MPC's reference instead: one pose clear of the target's line (here the
    shared give-way's escape point: the target walks at the robot)."""
    planner = MPCTrajPlanner(target_detour=variant)
    planner.reset(context(), np.random.default_rng(0))
    for k in range(8):
        t = Person(id=0, x=2.0 + 0.1 * k, y=0.0, vx=1.0, vy=0.0)
        robot = RobotState(x=t.x + 1.6, y=0.0, theta=math.pi, v=0.0)
        c = planner.plan(observation(robot, t, step=k))
    info = c.debug.info
    xs = np.array([info[k] for k in sorted((k for k in info if k.startswith("ref_x_")), key=lambda s: int(s[6:]))])
    ys = np.array([info[k] for k in sorted((k for k in info if k.startswith("ref_y_")), key=lambda s: int(s[6:]))])
    if variant == "none":
        assert xs.size == 21 and np.allclose(ys, 0.0, atol=1e-6) and xs.max() < t.x  # behind it, through it
    else:
        rho = RobotSpec().circumradius_m + t.radius + 0.2  # target_margin_m
        assert xs.size == 1 and abs(ys[0]) >= rho


def test_prediction_headings_hand_worked() -> None:
    back = np.array([[0.0, 0.0], [-0.0005, 0.0], [-0.001, 0.0]])  # a reversed sub-mm CV rollout
    assert np.allclose(prediction_headings(back, 0.0), math.pi)
    assert np.allclose(held_prediction_headings(back, 0.25, 0.001), 0.25)  # all held: the shared heading
    turn = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.1, 0.1], [0.1, 0.1005]])
    # a zero step is atan2(0, 0) = 0 in the release; ours keeps the +y of the step before
    assert np.allclose(prediction_headings(turn, 1.0), [0.0, math.pi / 2, 0.0, math.pi / 2, math.pi / 2])
    assert np.allclose(held_prediction_headings(turn, 1.0, 0.001), [0.0] + [math.pi / 2] * 4)
    one = np.array([[1.0, 2.0]])
    assert np.array_equal(prediction_headings(one, 0.5), [0.5])
    assert np.array_equal(held_prediction_headings(one, 0.5, 0.001), [0.5])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.002, 0.3), st.floats(-math.pi, math.pi)), min_size=1, max_size=25),
    st.floats(-math.pi, math.pi),
)
def test_held_headings_equal_the_released_ones_while_every_step_moves(steps: list, heading: float) -> None:
    d = np.array([[r * math.cos(a), r * math.sin(a)] for r, a in steps])
    tau = np.vstack([[0.0, 0.0], np.cumsum(d, axis=0)])
    assert np.allclose(held_prediction_headings(tau, heading, 0.001), prediction_headings(tau, heading))


def test_resample_path_by_arc_length() -> None:
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, math.pi / 2]])
    r = resample_path(path, 0.5, 6)
    assert np.allclose(r[:, :2], [[0, 0], [0.5, 0], [1, 0], [1, 0.5], [1, 1], [1, 1]])
    assert r[3, 2] == pytest.approx(math.pi / 4)  # half-way between the headings of (1, 0) and (1, 1)


def test_dubins_curves() -> None:
    assert dubins_length(np.zeros(3), np.array([10.0, 0.0, 0.0]), 5.0) == pytest.approx(10.0)
    # a U-turn 10 m to the left with radius 5: half a circle
    assert dubins_length(np.zeros(3), np.array([0.0, 10.0, math.pi]), 5.0) == pytest.approx(5.0 * math.pi)
    rng = np.random.default_rng(0)
    for _ in range(50):
        s = np.array([*rng.uniform(-8, 8, 2), rng.uniform(-3, 3)])
        g = np.array([*rng.uniform(-8, 8, 2), rng.uniform(-3, 3)])
        p = dubins_path(s, g, 5.0, 0.1)
        assert np.allclose(p[0], s)
        assert np.hypot(*(p[-1, :2] - g[:2])) < 1e-6
        assert abs((p[-1, 2] - g[2] + math.pi) % (2 * math.pi) - math.pi) < 1e-6
        steps = np.hypot(*np.diff(p[:, :2], axis=0).T)
        assert np.all(steps <= 0.1 + 1e-9)
        assert len(p) == pytest.approx(dubins_length(s, g, 5.0) / 0.1, abs=2)


def test_curve_before_the_history_fills() -> None:
    cmds = _run(MPCTrajPlanner(curve_history=3), [_walker(k) for k in range(4)])
    # the first two sightings track the Dubins curve from the robot to the pose 1.8 m behind
    info = cmds[0].debug.info
    assert info["ref_x_0"] == pytest.approx(2.0 - 1.8, abs=1e-9)  # the curve starts at the robot
    assert cmds[-1].debug.info["ref_x_0"] != pytest.approx(info["ref_x_0"])


def test_obstruction_term_keeps_the_plan_off_the_targets_path() -> None:
    """The robot stands 1 m ahead of the target, on its path; the side pose is to the target's
    left. With wo > 0 the plan keeps further from where the target will be than without."""
    from followbench.types import FollowConfig

    follow = FollowConfig(mode="side", side="left")

    def closest_approach(wo: float) -> float:
        p = MPCTrajPlanner(wo=wo, sigma_o=0.8)
        p.reset(context(follow), np.random.default_rng(0))
        cmd = None
        for k in range(6):
            t = Person(id=0, x=0.1 * k, y=0.0, vx=1.0, vy=0.0)
            cmd = p.plan(observation(RobotState(x=1.0 + 0.1 * k, y=0.0, theta=0.0, v=1.0), t, step=k, follow=follow))
        assert cmd is not None and cmd.debug.path is not None
        tau = np.column_stack((0.5 + 0.1 * np.arange(1, 21), np.zeros(20)))  # the target's next 20 positions
        return float(np.hypot(*(cmd.debug.path[1:] - tau).T).min())

    assert closest_approach(50.0) > closest_approach(0.0) + 0.05


# ----------------------------------------------------------------------------- search field


def test_lattice_is_deterministic_and_in_the_half_disk() -> None:
    a = half_disk_lattice(np.zeros(2), np.array([2.0, 0.0]), 0.5, 3.0, 20)
    b = half_disk_lattice(np.zeros(2), np.array([2.0, 0.0]), 0.5, 3.0, 20)
    assert np.array_equal(a, b)
    rel = a - np.array([2.0, 0.0])
    r = np.hypot(*rel.T)
    assert np.all(r >= 0.5 - 1e-12) and np.all(r <= 3.0 + 1e-12)
    assert np.all(rel[:, 0] >= -1e-9)  # the side away from the origin
    # k = 1: u = (1/20, 7/20) -> radius sqrt(0.25 + 8.75 / 20), angle pi 7/20 - pi/2
    r1, a1 = math.sqrt(0.25 + 8.75 / 20), math.pi * 7 / 20 - math.pi / 2
    assert a[0] == pytest.approx([2.0 + r1 * math.cos(a1), r1 * math.sin(a1)])


def test_triangle_overlap_matches_shapely() -> None:
    shapely = pytest.importorskip("shapely")
    rng = np.random.default_rng(3)
    a = rng.normal(size=(400, 3, 2))
    b = rng.normal(size=(400, 3, 2)) + 0.7 * rng.normal(size=(400, 1, 2))
    b[:20] = a[:20]  # identical
    b[20:40] = a[20:40, ::-1]  # identical, other orientation
    b[40:60] = 0.5 * a[40:60] + 0.5 * a[40:60].mean(1, keepdims=True)  # nested
    b[60:80] = a[60:80] + 100.0  # disjoint
    inter, union = triangle_overlap(a, b)

    def poly(t: np.ndarray) -> object:
        return shapely.polygons(np.concatenate([t, t[:, :1]], axis=1))

    pa, pb = poly(a), poly(b)
    np.testing.assert_allclose(inter, shapely.area(shapely.intersection(pa, pb)), atol=1e-12)
    np.testing.assert_allclose(union, shapely.area(shapely.union(pa, pb)), atol=1e-12)
    # the viewing triangles: valid ones have the disk's two tangent points at the radius
    tri, ok = viewing_triangles(np.array([[3.0, 0.0], [0.1, 0.0]]), np.zeros(2), 0.3)
    assert ok.tolist() == [True, False]
    np.testing.assert_allclose(np.hypot(*tri[0, 1:].T), 0.3)


def test_overtaking_pose_beside_one_occluder_sees_past_it() -> None:
    """The target was lost behind a person 1.5 m ahead; the chosen pose is beside that person
    and the target (at the fake target) is visible from it (the simulator's visibility)."""
    robot = np.array([0.0, 0.0])
    occluder = np.array([1.5, 0.0])
    fake = np.array([3.5, 0.0])
    future = occluder + np.outer(np.arange(1, 21) * 0.1, [0.3, 0.0])  # walking slowly ahead
    choice = overtake(robot, fake, occluder, future, 0.3, None)
    assert choice.point is not None and choice.cost <= 3.5
    world = compile_world(
        WorldSpec(
            bounds=(-10, -10, 10, 10),
            obstacles=(),
            robot_start=RobotState(x=0.0, y=0.0, theta=0.0),
            target=AgentSpec(id=0, start=(3.5, 0.0), waypoints=((3.5, 0.0),)),
            humans=(),
        )
    )
    spec = VisibilitySpec()
    xy = np.array([fake, occluder])
    rad = np.array([0.3, 0.3])
    seen_from_robot = visible_fractions(robot, 0.0, xy, rad, world, spec)[0]
    seen_from_pose = visible_fractions(choice.point, 0.0, xy, rad, world, spec)[0]
    assert seen_from_robot < spec.min_visible_fraction  # occluded now
    assert seen_from_pose >= 0.99  # fully visible from the chosen pose
    assert abs(choice.point[1]) > 0.3  # beside the occluder, not behind it
    assert choice.yaw == pytest.approx(math.atan2(fake[1] - choice.point[1], fake[0] - choice.point[0]))


def test_overtaking_rejects_occupied_candidates() -> None:
    robot, occluder, fake = np.zeros(2), np.array([1.5, 0.0]), np.array([3.5, 0.0])
    future = np.repeat(occluder[None], 20, axis=0)
    free = overtake(robot, fake, occluder, future, 0.3, None)
    assert free.point is not None
    blocked = overtake(robot, fake, occluder, future, 0.3, lambda s: s[:, 1] * free.point[1] > 0)
    assert blocked.point is not None and blocked.point[1] * free.point[1] < 0  # the other side


def test_fluid_field_follows_a_uniform_flow() -> None:
    """People on a lattice all walk +x at 1 m/s; the robot lost the target ahead (+x) and
    walks with them: the chosen point lies ahead, in a gap of the crowd, and closed loop the
    robot moves with the flow."""
    # two files at y = +-1.5, none beside the line of sight robot -> fake target (no occluder)
    gx, gy = np.meshgrid(np.array([-1.0, 2.5, 4.0, 5.5]), np.array([-1.5, 1.5]))
    pos = np.column_stack((gx.ravel(), gy.ravel()))
    vel = np.tile([1.0, 0.0], (pos.shape[0], 1))
    choice = fluid(np.zeros(2), np.array([1.0, 0.0]), np.array([1.0, 0.0]), pos, vel)
    assert choice.point is not None and choice.point[0] > 0.0
    assert abs(choice.point[1]) < 1.0  # between the two files of people (lowest density)
    # against the flow the cost is higher everywhere
    against = fluid(np.zeros(2), np.array([-1.0, 0.0]), np.array([1.0, 0.0]), pos, vel)
    assert against.cost > choice.cost
    # closed loop: mpc-ds in fluid mode moves with the flow (+x), clear of everybody
    p = MPCDSPlanner()
    p.reset(context(), np.random.default_rng(0))
    s = np.array([0.0, 0.0, 0.0])
    v = (1.0, 0.0)
    p.plan(observation(RobotState(x=0.0, y=0.0, theta=0.0, v=1.0), Person(id=0, x=2.0, y=0.0, vx=1.0), step=0))
    modes = []
    for k in range(1, 25):
        cur = pos + vel * 0.1 * k
        hum = people([(i + 1, *cur[i], *vel[i]) for i in range(cur.shape[0])])
        cmd = p.plan(observation(RobotState(x=s[0], y=s[1], theta=s[2], v=v[0], w=v[1]), None, step=k, humans=hum))
        modes.append(cmd.debug.mode)
        x, y, th = integrate(s[0], s[1], s[2], cmd.v, cmd.w, 0.1)
        s, v = np.array([x, y, th]), (cmd.v, cmd.w)
        d = np.hypot(*(cur + vel * 0.1 - s[:2]).T)
        assert d.min() > 0.3 + 0.3  # never on a person
    assert "fluid" in modes
    assert s[0] > 1.0 and abs(s[1]) < 1.2


def test_visible_mpc_ds_is_the_mpc() -> None:
    seq = [_walker(k) for k in range(12)]
    a = [(c.v, c.w) for c in _run(MPCPlanner(), seq)]
    b = [(c.v, c.w) for c in _run(MPCDSPlanner(), seq)]
    assert a == b


def test_lost_target_switches_to_the_search_field_modes() -> None:
    p = MPCDSPlanner()
    p.reset(context(), np.random.default_rng(0))
    p.plan(observation(RobotState(x=0.0, y=0.0, theta=0.0), Person(id=0, x=3.0, y=0.0, vx=1.0), step=0))
    occl = People(
        ids=readonly(np.array([5]), np.int64),
        positions=readonly(np.array([[1.5, 0.0]])),
        velocities=readonly(np.array([[0.2, 0.0]])),
        radii=readonly(np.array([0.3])),
    )
    p.plan(observation(RobotState(x=0.0, y=0.0, theta=0.0), Person(id=0, x=3.1, y=0.0, vx=1.0), step=1, humans=occl))
    cmd = p.plan(observation(RobotState(x=0.0, y=0.0, theta=0.0), None, step=2, humans=occl))
    assert cmd.debug.mode == "overtake"
    assert cmd.debug.goal is not None and abs(cmd.debug.goal[1]) > 0.3
    assert cmd.debug.info["occluder"] == 5.0
    alone = p.plan(observation(RobotState(x=0.0, y=0.0, theta=0.0), None, step=3))
    assert alone.debug.mode == "fluid"
