"""Adap-RPF (``adap-rpf``): the batched MPPI, the candidate following points, the planner contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch")

from followbench.params import compat_values  # noqa: E402
from followbench.testing import PlannerContractTests, synthetic_episode  # noqa: E402
from followbench.types import FollowConfig, Person, RobotState  # noqa: E402
from followbench_planners.adap_rpf.candidates import (  # noqa: E402
    SobolStream,
    free_ranges,
    linked_segments,
    obstacle_ranges,
    released_occlusion,
    score_candidates,
    sobol_unit,
    visible_fraction,
    zone_points,
)
from followbench_planners.adap_rpf.mppi import BatchedMPPI, MPPIConfig, MPPIProblem  # noqa: E402
from followbench_planners.adap_rpf.planner import PHASE_ADAPTIVE, AdapRPFPlanner  # noqa: E402

from .helpers import context, observation, people, scan_of_segments  # noqa: E402

DT = 0.1


def _mppi(seed: int = 0, **kw) -> BatchedMPPI:  # type: ignore[no-untyped-def]
    return BatchedMPPI(MPPIConfig(**kw), torch.Generator().manual_seed(seed))


def _drive(mppi: BatchedMPPI, pose, goal_of, steps: int, points=None, people_of=None):  # type: ignore[no-untyped-def]
    """Close the loop on the MPPI alone: execute each command on a unicycle (within the
    acceleration limits the rollouts assume); returns the poses (steps + 1, 3) and commands."""
    x, y, th = pose
    v = w = 0.0
    poses, cmds = [(x, y, th)], []
    amax = mppi.cfg.accel_max or (math.inf, math.inf)
    for k in range(steps):
        people = None if people_of is None else people_of(k)
        res = mppi.solve(
            MPPIProblem(pose=(x, y, th), velocity=(v, w), goal_path=goal_of(k, x, y), points=points, people=people)
        )
        v = min(max(res.v, v - amax[0] * DT), v + amax[0] * DT)
        w = min(max(res.w, w - amax[1] * DT), w + amax[1] * DT)
        x, y, th = x + v * math.cos(th) * DT, y + v * math.sin(th) * DT, th + w * DT
        poses.append((x, y, th))
        cmds.append((res.v, res.w))
    return np.array(poses), np.array(cmds)


# ----------------------------------------------------------------------------- MPPI


@pytest.mark.parametrize("accel", [True, False], ids=["ours", "released-kinematic"])
def test_mppi_converges_to_the_straight_line_control_in_an_empty_world(accel: bool) -> None:
    """A goal path along +x at 1 m/s from a robot already driving at 1 m/s: the optimal control
    is (1, 0); the warm-started MPPI settles there (the residual is the sampling noise of 500
    rollouts, averaged over the last 20 calls)."""
    cfg = {} if accel else {"accel_max": None}
    m = _mppi(**cfg)
    ts = (np.arange(20) + 1) * DT
    cmds = []
    for k in range(45):
        x0 = k * 0.1  # the robot drives along the line at 1 m/s
        goal = np.column_stack((x0 + ts, np.zeros(20)))
        res = m.solve(MPPIProblem(pose=(x0, 0.0, 0.0), velocity=(1.0, 0.0), goal_path=goal))
        cmds.append((res.v, res.w))
        assert res.path.shape == (21, 2) and res.path[0] == pytest.approx([x0, 0.0])
    late = np.array(cmds[25:])
    assert late[:, 0].mean() == pytest.approx(1.0, abs=0.15)  # MPPI's lambda U.eps term pulls v a little low
    assert abs(late[:, 1].mean()) < 0.05
    assert np.abs(late[:, 1]).max() < 0.25
    # the weighted mean rollout follows the line ahead (slower toward its end: the shift appends u = 0,
    # which the later calls pull up step by step)
    assert np.abs(res.path[:, 1]).max() < 0.05
    assert np.all(np.diff(res.path[:, 0]) > 0) and res.path[-1, 0] - res.path[0, 0] > 1.2


def test_mppi_controls_respect_the_bounds() -> None:
    m = _mppi(u_min=(0.0, -0.5), u_max=(0.7, 0.5))
    goal = np.array([[-5.0, 5.0]])  # far behind and to the left: saturates
    for _ in range(10):
        res = m.solve(MPPIProblem(pose=(0.0, 0.0, 0.0), goal_path=goal))
        assert 0.0 <= res.v <= 0.7 + 1e-6 and -0.5 - 1e-6 <= res.w <= 0.5 + 1e-6
        assert np.all(res.controls[:, 0] >= -1e-6) and np.all(res.controls[:, 0] <= 0.7 + 1e-6)


def _box_points(cx: float, cy: float, half: float, n: int = 12) -> np.ndarray:
    s = np.linspace(-half, half, n)
    e = np.full(n, half)
    return np.concatenate(
        [np.column_stack((cx + s, cy - e)), np.column_stack((cx + s, cy + e)), np.column_stack((cx - e, cy + s)),
         np.column_stack((cx + e, cy + s))]
    )  # fmt: skip


def test_mppi_goes_round_a_box_ahead() -> None:
    """A 0.8 m box centred on the straight way to a goal 5 m ahead: the closed loop passes it
    without touching it (robot circumcircle 0.445 m) and reaches the goal."""
    pts = _box_points(2.5, 0.0, 0.4)
    m = _mppi(3)
    poses, _ = _drive(m, (0.0, 0.0, 0.0), lambda k, x, y: np.array([[5.0, 0.0]]), 50, points=pts)
    d = np.hypot(poses[:, None, 0] - pts[None, :, 0], poses[:, None, 1] - pts[None, :, 1]).min(axis=1)
    assert d.min() > 0.445, d.min()
    assert np.abs(poses[:, 1]).max() > 0.8  # it went round, not through
    assert math.hypot(poses[-1, 0] - 5.0, poses[-1, 1]) < 0.5
    # the released cost has no static obstacles: the same problem drives straight through the box
    rel = _mppi(3, static_obstacles=False)
    poses_r, _ = _drive(rel, (0.0, 0.0, 0.0), lambda k, x, y: np.array([[5.0, 0.0]]), 30, points=pts)
    d_r = np.hypot(poses_r[:, None, 0] - pts[None, :, 0], poses_r[:, None, 1] - pts[None, :, 1]).min(axis=1)
    assert d_r.min() < 0.445


@pytest.mark.slow
def test_mppi_yields_to_a_person_crossing_ahead() -> None:
    """A person crossing the robot's way at 1 m/s, moving along their prediction: the robot never
    comes within contact distance (0.445 + 0.3 m) of them."""
    ts = (np.arange(20) + 1) * DT

    def person(k: int) -> np.ndarray:  # starts at (2.5, -2.5), walks +y
        t0 = k * DT
        return np.column_stack((np.full(20, 2.5), -2.5 + 1.0 * (t0 + ts)))[None]

    m = _mppi(1)
    poses, _ = _drive(m, (0.0, 0.0, 0.0), lambda k, x, y: np.array([[6.0, 0.0]]), 70, people_of=person)
    hx = np.full(poses.shape[0], 2.5)
    hy = -2.5 + DT * np.arange(poses.shape[0])
    assert np.hypot(poses[:, 0] - hx, poses[:, 1] - hy).min() > 0.745
    assert poses[-1, 0] > 4.5


def test_mppi_is_deterministic_for_a_generator_seed() -> None:
    goal = np.array([[3.0, 1.0]])
    a = [_mppi(5).solve(MPPIProblem(pose=(0.0, 0.0, 0.0), goal_path=goal)).v for _ in range(2)]
    b = _mppi(6).solve(MPPIProblem(pose=(0.0, 0.0, 0.0), goal_path=goal)).v
    assert a[0] == a[1] and a[0] != b


# ----------------------------------------------------------------------------- candidates


def test_unscrambled_sobol_is_the_released_sequence() -> None:
    # sobol_seq.i4_sobol_generate(2, n) (released): the Sobol sequence from its second point
    assert sobol_unit(4, None, scramble=False) == pytest.approx(
        np.array([[0.5, 0.5], [0.75, 0.25], [0.25, 0.75], [0.375, 0.375]])
    )
    rng = np.random.default_rng(0)
    a, b = sobol_unit(50, rng, True), sobol_unit(50, rng, True)
    assert a.shape == (50, 2) and not np.allclose(a, b)  # a fresh scramble per draw
    assert sobol_unit(50, np.random.default_rng(1), True) == pytest.approx(sobol_unit(50, np.random.default_rng(1)))
    # the planner's stream: successive 64-point blocks of one scrambled sequence, each a balanced net
    st_ = SobolStream(50, np.random.default_rng(2))
    x, y = st_.draw(), st_.draw()
    assert x.shape == y.shape == (50, 2) and not np.allclose(x, y)
    fixed = SobolStream(50, None, scramble=False)
    assert np.array_equal(fixed.draw(), sobol_unit(50, None, scramble=False))


def test_zone_points_fill_the_half_annulus_behind() -> None:
    u = sobol_unit(64, np.random.default_rng(0))
    pts = zone_points(u, np.array([1.0, 2.0]), math.pi, 0.8, 3.0)  # heading +x: the back is -x
    r = np.hypot(pts[:, 0] - 1.0, pts[:, 1] - 2.0)
    assert r.min() >= 0.8 - 1e-9 and r.max() <= 3.0 + 1e-9
    assert np.all(pts[:, 0] <= 1.0 + 1e-9)  # all behind
    # uniform in area: about a third of the area lies within 1.5 m ((1.5^2 - 0.8^2) / (3^2 - 0.8^2))
    assert np.mean(r < 1.5) == pytest.approx((1.5**2 - 0.64) / (9.0 - 0.64), abs=0.08)


def test_visibility_drops_for_a_point_behind_an_occluder() -> None:
    target = np.array([0.0, 0.0])
    views = np.array([[3.0, 0.0], [0.0, 3.0], [3.0, 0.45]])
    person = np.array([[1.5, 0.0]])  # 0.3 m disk between the first viewpoint and the target
    vis = visible_fraction(views, np.repeat(target[None], 3, axis=0), 0.3, person, np.array([0.3]), np.zeros((0, 2, 2)))
    assert vis[0] == 0.0  # fully hidden: the occluder's angular half-width 0.2 rad > the target's 0.1
    assert vis[1] == 1.0
    assert 0.0 < vis[2] < 1.0  # partly hidden
    # a wall edge hides the target the same way
    wall = np.array([[[1.5, -1.0], [1.5, 1.0]]])
    vis_w = visible_fraction(views, np.repeat(target[None], 3, axis=0), 0.3, np.zeros((0, 2)), np.zeros(0), wall)
    assert vis_w[0] == 0.0 and vis_w[1] == 1.0
    # a person *behind* the target hides nothing
    behind = visible_fraction(views[:1], target[None], 0.3, np.array([[-1.5, 0.0]]), np.array([0.3]), wall[:0])
    assert behind[0] == 1.0


def _visible_reference(view, target, r_t, discs, radii, segs, rays=9):  # type: ignore[no-untyped-def]
    """Ray by ray, person by person, edge by edge: the unpruned definition of visible_fraction."""
    u = np.asarray(target) - view
    n = np.array([-u[1], u[0]]) / np.hypot(*u)
    seen = 0
    for sj in np.linspace(-1.0, 1.0, rays) * 0.95 * r_t:
        end = target + sj * n
        d = end - view
        blocked = False
        for c, r in zip(discs, radii):
            t = min(max(float((c - view) @ d / (d @ d)), 0.0), 1.0)
            blocked |= bool(np.hypot(*(view + t * d - c)) < r and t < 1.0)
        for a, b in segs:
            f = b - a
            den = d[0] * f[1] - d[1] * f[0]
            if abs(den) > 1e-12:
                w = a - view
                t, s_ = (w[0] * f[1] - w[1] * f[0]) / den, (w[0] * d[1] - w[1] * d[0]) / den
                blocked |= bool(0 <= t <= 1 and 0 <= s_ <= 1)
        seen += not blocked
    return seen / rays


def test_visible_fraction_equals_the_unpruned_reference() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        C, N, S = 12, int(rng.integers(0, 8)), int(rng.integers(0, 12))
        views, targets = rng.uniform(-4, 4, (C, 2)), rng.uniform(-1, 1, (C, 2))
        discs, radii = rng.uniform(-4, 4, (N, 2)), rng.uniform(0.2, 0.5, N)
        a = rng.uniform(-4, 4, (S, 2))
        segs = np.stack([a, a + rng.normal(0, 0.6, (S, 2))], axis=1).reshape(-1, 2, 2)
        got = visible_fraction(views, targets, 0.3, discs, radii, segs)
        want = [_visible_reference(views[i], targets[i], 0.3, discs, radii, segs) for i in range(C)]
        assert got == pytest.approx(want)


def test_scored_visibility_prefers_the_unoccluded_point() -> None:
    target = np.array([0.0, 0.0])
    cands = np.array([[-1.5, 0.0], [0.0, -1.5]])  # both 1.5 m from the target
    person = np.array([[[-0.75, 0.0]]])  # between the first candidate and the target, standing
    sc = score_candidates(
        cands,
        robot=np.array([-1.5, -1.5]),
        target_now=target,
        target_pred=np.zeros((20, 2)),
        humans_pred=np.repeat(person, 20, axis=1),
        human_radii=np.array([0.3]),
        target_radius=0.3,
        points=np.zeros((0, 2)),
        segments=np.zeros((0, 2, 2)),
        current_goal=None,
        follow_distance=1.5,
        dt_s=DT,
    )
    assert sc.visibility[0] < 0.5 and sc.visibility[1] == 1.0
    assert sc.best == 1
    assert sc.occlusion[0] > sc.occlusion[1]


def test_released_occlusion_is_an_iou_that_ignores_depth() -> None:
    view = np.array([[-3.0, 0.0]])
    target = np.array([[0.0, 0.0]])
    same = released_occlusion(view, target, np.array([[0.0, 0.0]]))
    beside = released_occlusion(view, target, np.array([[0.0, 3.0]]))
    behind = released_occlusion(view, target, np.array([[1.5, 0.0]]))
    assert same[0] == pytest.approx(1.0)
    assert beside[0] == 0.0
    assert behind[0] > 0.3  # the person behind the target counts as occluding it (a released defect)
    # averaged over all humans: a far-away second person halves the cost
    two = released_occlusion(view, target, np.array([[0.0, 0.0], [0.0, 20.0]]))
    assert two[0] == pytest.approx(0.5)


boxes = st.tuples(
    st.floats(1.2, 4.0), st.floats(-3.0, 3.0), st.floats(0.2, 1.0), st.floats(0.2, 1.0), st.floats(-1.5, 1.5)
)


@settings(max_examples=40, deadline=None)
@given(box=boxes, seed=st.integers(0, 2**16))
def test_candidates_never_lie_inside_obstacles(box, seed: int) -> None:  # type: ignore[no-untyped-def]
    """A box seen by the exact LiDAR scan: no feasible candidate lies inside it (or within the
    clearance of its seen surface), whichever side of the target it is on."""
    cx, cy, hw, hh, ang = box
    c, s = math.cos(ang), math.sin(ang)
    corners = np.array(
        [[cx + c * x - s * y, cy + s * x + c * y] for x, y in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh))]
    )
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    rpos = np.zeros(2)
    # the robot must be outside the box
    if np.hypot(corners[:, 0], corners[:, 1]).min() < 0.6 or (abs(cx) < hw + 0.6 and abs(cy) < hh + 0.6):
        return
    scan = scan_of_segments(robot, [(tuple(corners[i]), tuple(corners[(i + 1) % 4])) for i in range(4)])
    from followbench_planners.common.perception import scan_points_world

    pts = scan_points_world(scan, robot)
    target = np.array([cx + 1.5, cy + 0.3])
    cands = zone_points(sobol_unit(256, np.random.default_rng(seed)), target, math.pi, 0.8, 3.0)
    sc = score_candidates(
        cands,
        robot=rpos,
        target_now=target,
        target_pred=np.repeat(target[None], 20, axis=0),
        humans_pred=np.zeros((0, 20, 2)),
        human_radii=np.zeros(0),
        target_radius=0.3,
        points=pts,
        segments=linked_segments(pts, 0.5),
        current_goal=None,
        follow_distance=1.5,
        dt_s=DT,
        free_range=free_ranges(
            cands, robot, np.asarray(scan.angles), obstacle_ranges(scan, robot, None, people([]), 0.2)
        ),
    )
    # inside the (convex) box: on the left of every counter-clockwise edge
    e = np.roll(corners, -1, axis=0) - corners
    rel = cands[:, None, :] - corners[None]
    inside = (e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0] >= 0).all(axis=1)
    feasible = sc.feasible.astype(bool)
    assert not (feasible & inside).any()
    if pts.shape[0]:
        assert np.all(sc.clearance[feasible] >= 0.545)
    assert sc.best < 0 or feasible[sc.best]


# ----------------------------------------------------------------------------- planner


class TestAdapRPFContract(PlannerContractTests):
    def make_planner(self) -> AdapRPFPlanner:
        # fewer rollouts keep the contract checks (~1500 plan() calls) fast; the algorithm is the same
        return AdapRPFPlanner(samples=64)


def _follow(planner: AdapRPFPlanner, steps: int = 40, **kw):  # type: ignore[no-untyped-def]
    follow = kw.pop("follow", None)
    planner.reset(context(follow), np.random.default_rng(kw.pop("seed", 0)))
    return [planner.plan(o) for o in synthetic_episode("straight", steps=steps, follow=follow, **kw)]


def test_planner_is_deterministic_for_a_seed_and_differs_across_seeds() -> None:
    a = [(c.v, c.w) for c in _follow(AdapRPFPlanner(), steps=25, seed=4)]
    b = [(c.v, c.w) for c in _follow(AdapRPFPlanner(), steps=25, seed=4)]
    c = [(c.v, c.w) for c in _follow(AdapRPFPlanner(), steps=25, seed=5)]
    assert a == b and a != c


def test_planner_debug_has_the_mean_rollout_and_the_scores() -> None:
    cmds = _follow(AdapRPFPlanner(), steps=30)
    last = cmds[-1].debug
    assert last is not None and last.path is not None and last.path.shape == (21, 2)
    info = last.info
    assert info["phase"] == PHASE_ADAPTIVE
    for key in ("cand_total", "cand_visibility", "cand_social", "mppi_cost_min", "mppi_ess", "mppi_lambda"):
        assert key in info and math.isfinite(info[key])
    assert info["mppi_cost_min"] <= info["mppi_cost_weighted"] <= info["mppi_cost_max"]
    # the goal shown is the chosen following point: in the target's zone (0.8..3 m), near 1.5 m
    target = synthetic_episode("straight", steps=30)[-1].target
    assert last.goal is not None and target is not None
    d = math.dist(last.goal, (target.x, target.y))
    assert 0.8 <= d <= 3.0 and abs(d - 1.5) < 0.5
    assert info["cand_target_distance"] == pytest.approx((d - 1.5) ** 2, abs=0.05)


def test_planner_follows_a_straight_walker_at_the_following_distance() -> None:
    """The straight synthetic walker (1 m/s along +x): after the warm-up the robot drives
    straight, at the target's speed, about 1.5 m behind."""
    planner = AdapRPFPlanner()
    planner.reset(context(), np.random.default_rng(0))
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    v = w = 0.0
    d = []
    for k in range(80):
        t = k * DT
        tgt = Person(id=0, x=1.5 + 1.0 * t, y=0.0, vx=1.0, vy=0.0)
        cmd = planner.plan(observation(robot, tgt, step=k))
        v = min(max(cmd.v, v - 0.2), v + 0.2)
        w = min(max(cmd.w, w - 0.1 * math.pi), w + 0.1 * math.pi)
        robot = RobotState(
            x=robot.x + v * math.cos(robot.theta) * DT,
            y=robot.y + v * math.sin(robot.theta) * DT,
            theta=robot.theta + w * DT,
            v=v,
            w=w,
        )
        d.append(math.hypot(tgt.x - robot.x, tgt.y - robot.y))
    assert 1.2 < float(np.median(d[40:])) < 2.2
    assert abs(robot.y) < 0.6


def _side_points(**params):  # type: ignore[no-untyped-def]
    """Chosen points while the target walks along +x and the robot keeps 1.5 m to its left."""
    follow = FollowConfig(mode="side", side="left")
    planner = AdapRPFPlanner(**params)
    planner.reset(context(follow), np.random.default_rng(0))
    out = []
    for k in range(30):
        tx = 2.0 + 0.1 * k
        robot = RobotState(x=tx, y=1.5, theta=0.0, v=1.0)
        cmd = planner.plan(observation(robot, Person(id=0, x=tx, y=0.0, vx=1.0), step=k, follow=follow))
        assert cmd.debug is not None and cmd.debug.goal is not None
        out.append((cmd.debug.goal[0] - tx, cmd.debug.goal[1]))
    return np.array(out[10:])  # after the 8-step fallback


def test_planner_picks_side_points_for_side_following() -> None:
    ours = _side_points()
    assert np.all(ours[:, 1] > 0.8)  # on the target's left
    # released: the half annulus always lies behind the target, whatever the following mode
    rel = _side_points(zone_center="back")
    assert np.all(rel[:, 0] <= 1e-9) and rel[:, 0].mean() < -0.2


def test_compat_released_brings_back_every_released_value() -> None:
    vals = compat_values(AdapRPFPlanner.params, "released")
    assert vals["horizon_steps"] == 25 and vals["safe_dist_m"] == 1.2 and vals["w_obstacle"] == 4.0
    assert vals["visibility"] == "iou" and vals["scramble"] is False and vals["static_obstacles"] is False
    assert vals["collision_cost"] == 0.0 and vals["reverse"] == "never" and vals["adaptive_lambda"] is False
    planner = AdapRPFPlanner(**vals)
    cmds = _follow(planner, steps=25)
    assert cmds[-1].debug is not None and cmds[-1].debug.path.shape == (26, 2)  # type: ignore[union-attr]
    assert cmds[-1].debug.info["mppi_lambda"] == 1.0


def test_stops_while_the_target_stands_close() -> None:
    planner = AdapRPFPlanner()
    planner.reset(context(), np.random.default_rng(0))
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    cmd = planner.plan(observation(robot, Person(id=0, x=1.2, y=0.0), humans=people([(1, 3.0, 2.0, 0.0, 0.0)])))
    assert (cmd.v, cmd.w) == (0.0, 0.0)
    cmd = planner.plan(observation(robot, Person(id=0, x=3.0, y=0.0, vx=1.0), step=1))
    assert cmd.v > 0.0


def test_registered_through_the_entry_point() -> None:
    from followbench.plugins import get_registry

    reg = get_registry()
    assert reg.load("planner", "adap-rpf") is AdapRPFPlanner
    assert AdapRPFPlanner.name == "adap-rpf" and AdapRPFPlanner.summary
    assert all(spec.help for spec in AdapRPFPlanner.params)
