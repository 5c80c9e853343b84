"""BSO-HFC: the local occupancy grid, Hybrid A*, the B-spline optimiser, the adaptive timing,
the OSQP tracker, and the planner (modes, contract, released switches)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from followbench.errors import FollowbenchError, ParamError
from followbench.params import compat_values
from followbench.testing import PlannerContractTests
from followbench.types import FollowConfig, LidarScan, LidarSpec, Person, RobotState, readonly
from followbench_planners.bso_hfc.bspline import SplineOptimizer, SplineParams, resample_polyline
from followbench_planners.bso_hfc.hybrid_astar import HybridAStarParams, fallback_path, hybrid_astar
from followbench_planners.bso_hfc.planner import MODES, BSOHFCPlanner
from followbench_planners.bso_hfc.timing import AdaptiveTiming, IncrementalPID, TimingParams
from followbench_planners.bso_hfc.tracker import MPCTracker, TrackerParams, reference_from_samples
from followbench_planners.common.occupancy import OccupancyGrid, OccupancyMapper, OccupancyParams

from .helpers import context, observation, people, scan_of_segments

R_ROBOT = 0.445  # circumradius of the default 0.7 x 0.55 m robot


def segment_points(p: tuple[float, float], q: tuple[float, float], step: float = 0.05) -> np.ndarray:
    n = max(2, math.ceil(math.hypot(q[0] - p[0], q[1] - p[1]) / step) + 1)
    a = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(p, float) + a * (np.asarray(q, float) - np.asarray(p, float))


def grid_of(*segments: tuple[tuple[float, float], tuple[float, float]], pose=(0.0, 0.0, 0.0)) -> OccupancyGrid:  # type: ignore[no-untyped-def]
    pts = np.vstack([segment_points(p, q) for p, q in segments]) if segments else np.zeros((0, 2))
    return OccupancyMapper(OccupancyParams(), range_max_m=5.0).build(pose, pts)


# ----------------------------------------------------------------------------- occupancy grid


def test_grid_window_is_the_inscribed_square_of_the_range() -> None:
    g = grid_of()
    assert g.half_cells == 35 and g.size == 71 and g.half_size_m == pytest.approx(3.5)
    assert not g.occupied.any()
    assert np.all(g.distance_m == OccupancyParams().no_obstacle_distance_m)


def test_grid_cells_distances_and_frames() -> None:
    # robot at (1, 1) facing +y: the world point (1, 2) is 1 m straight ahead (local x)
    mapper = OccupancyMapper(OccupancyParams(), range_max_m=5.0)
    g = mapper.build((1.0, 1.0, math.pi / 2), np.array([[1.0, 2.0]]))
    h = g.half_cells
    assert g.occupied.sum() == 1 and g.occupied[h, h + 10]
    np.testing.assert_allclose(g.to_local([[1.0, 2.0]]), [[1.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(g.to_world(g.to_local([[0.3, -2.0]])), [[0.3, -2.0]], atol=1e-12)
    # the distance transform is the distance between cell centres
    assert g.distance_m[h, h] == pytest.approx(1.0)
    assert g.distance_m[h + 3, h + 6] == pytest.approx(5.0 * 0.1)
    assert g.clearance([[0.0, 0.0]])[0] == pytest.approx(1.0)
    assert g.clearance([[9.0, 0.0]])[0] == 0.0  # outside the window
    assert g.is_occupied([[1.0, 0.02], [0.5, 0.0]]).tolist() == [True, False]
    assert g.is_occupied([[9.0, 0.0]], outside=True).tolist() == [True]


def test_grid_clear_and_occupy_discs() -> None:
    mapper = OccupancyMapper(OccupancyParams(), range_max_m=5.0)
    ring = 1.5 + 0.3 * np.column_stack((np.cos(np.linspace(0, 6.28, 40)), np.sin(np.linspace(0, 6.28, 40))))
    g = mapper.build((0.0, 0.0, 0.0), ring, clear=(np.array([[1.5, 1.5]]), np.array([0.4])))
    assert not g.occupied.any()
    g = mapper.build((0.0, 0.0, 0.0), np.zeros((0, 2)), occupy=(np.array([[1.0, -1.0]]), np.array([0.3])))
    occ = g.occupied_points()
    assert np.all(np.hypot(occ[:, 0] - 1.0, occ[:, 1] + 1.0) <= 0.3 + 1e-9)
    assert len(occ) == 29  # cell centres within 0.3 m of a cell centre: 1 + 4 + 4 + 4 + 8 + 4 + 4
    assert g.clearance([[1.0, -1.0]])[0] == 0.0


def test_grid_threshold_and_unknown_cells() -> None:
    # a weaker sensor model: one return (p = 0.5) stays below the 0.65 threshold, two (0.75) do not
    mapper = OccupancyMapper(OccupancyParams(hit_probability=0.5), range_max_m=5.0)
    g = mapper.build((0.0, 0.0, 0.0), np.array([[1.0, 0.0], [1.01, 0.0], [0.0, 2.0]]))
    h = g.half_cells
    assert g.occupied[h, h + 10] and not g.occupied[h + 20, h]
    assert g.probability[h + 20, h] == pytest.approx(0.5) and g.probability[h, h + 10] == pytest.approx(0.75)
    # unknown_is_occupied: cells no beam crossed are obstacles, those crossed are free
    spec = LidarSpec()
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    scan = scan_of_segments(robot, [((2.0, -5.0), (2.0, 5.0))], spec)
    g = OccupancyMapper(OccupancyParams(unknown_is_occupied=True), 5.0).build_from_scan(scan, robot)
    assert not g.is_occupied([[1.0, 0.0], [0.5, 1.0]]).any()
    assert g.is_occupied([[2.0, 0.0], [3.0, 0.0], [3.0, 2.0]]).all()
    g = OccupancyMapper(OccupancyParams(), 5.0).build_from_scan(scan, robot)
    assert g.is_occupied([[2.0, 0.0]]).all() and not g.is_occupied([[3.0, 0.0]]).any()


def test_grid_bad_parameters() -> None:
    with pytest.raises(FollowbenchError, match="resolution_m"):
        OccupancyMapper(OccupancyParams(resolution_m=0.0))
    with pytest.raises(FollowbenchError, match="threshold"):
        OccupancyMapper(OccupancyParams(threshold=1.5))


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-3.2, 3.2),
    y=st.floats(-3.2, 3.2),
    fx=st.floats(0.1, 0.9),
    fy=st.floats(0.1, 0.9),
)
def test_clearance_gradient_matches_finite_differences(x: float, y: float, fx: float, fy: float) -> None:
    g = grid_of(((-1.0, 2.0), (2.5, 1.0)), ((0.5, -3.0), (1.0, -0.5)))
    # a point strictly inside a cell (the bilinear interpolant is smooth there)
    p = np.array([(math.floor(x / 0.1) + fx) * 0.1, (math.floor(y / 0.1) + fy) * 0.1])
    _, grad = g.clearance_gradient(p[None, :])
    assert grad is not None
    eps = 1e-6
    num = [
        (g.clearance((p + e)[None, :])[0] - g.clearance((p - e)[None, :])[0]) / (2 * eps)
        for e in (np.array([eps, 0.0]), np.array([0.0, eps]))
    ]
    np.testing.assert_allclose(grad[0], num, atol=1e-6)


# ----------------------------------------------------------------------------- Hybrid A*


def test_astar_goes_straight_when_free() -> None:
    res = hybrid_astar(grid_of(), (0.0, 0.0, 0.0), (2.0, 1.0), HybridAStarParams())
    assert res.status == "direct" and res.expansions == 0
    np.testing.assert_allclose(res.path[:, :2], [[0.0, 0.0], [2.0, 1.0]])


def test_astar_finds_a_path_round_a_wall() -> None:
    g = grid_of(((1.5, -1.2), (1.5, 1.2)))
    params = HybridAStarParams(clearance_m=R_ROBOT)
    res = hybrid_astar(g, (0.0, 0.0, 0.0), (3.0, 0.0), params)
    assert res.status == "found" and 0 < res.expansions <= 900
    path = res.path
    assert path is not None
    np.testing.assert_allclose(path[0], [0.0, 0.0, 0.0])
    assert math.hypot(path[-1, 0] - 3.0, path[-1, 1]) <= params.goal_tolerance_m + 1e-9
    # every state and every motion is clear of the wall by the robot radius
    dense = resample_polyline(path[:, :2], np.linspace(0.0, 1.0, 400))
    assert g.clearance(dense).min() >= R_ROBOT - 1e-9
    # it goes round an end of the wall: past |y| >= 1.2 + radius at the wall
    at_wall = dense[np.abs(dense[:, 0] - 1.5) < 0.05]
    assert np.abs(at_wall[:, 1]).min() >= 1.2 + R_ROBOT - 0.01
    # released: with the straight-line heuristic 900 expansions are not enough for this wall
    rel = hybrid_astar(g, (0.0, 0.0, 0.0), (3.0, 0.0), HybridAStarParams(clearance_m=R_ROBOT, heuristic="euclidean"))
    assert rel.status == "budget" and rel.expansions == 900
    # primitives: consecutive states 0.2 m apart, heading changes in the steering set
    steps = np.hypot(*np.diff(path[:-1, :2], axis=0).T)
    np.testing.assert_allclose(steps, 0.2, atol=1e-9)
    dth = (np.diff(path[:-1, 2]) + math.pi) % (2 * math.pi) - math.pi
    assert all(min(abs(d - s) for s in params.steering_rad) < 1e-9 for d in dth)


def test_astar_reports_no_path_when_boxed_in() -> None:
    box = (
        ((-1.0, -1.0), (1.0, -1.0)),
        ((1.0, -1.0), (1.0, 1.0)),
        ((1.0, 1.0), (-1.0, 1.0)),
        ((-1.0, 1.0), (-1.0, -1.0)),
    )
    g = grid_of(*box)
    res = hybrid_astar(g, (0.0, 0.0, 0.0), (2.5, 0.0), HybridAStarParams(clearance_m=0.3))
    assert res.path is None and not res.found
    assert res.status == "exhausted" and 0 < res.expansions < 900
    # the released fallback: a straight prefix that stops short of the wall
    fb = fallback_path(g, (2.5, 0.0), HybridAStarParams(clearance_m=0.3))
    assert fb[0, :2].tolist() == [0.0, 0.0] and fb[-1, 0] < 1.0 - 0.3 + 1e-9
    assert g.clearance(fb[:, :2]).min() >= 0.3
    # with a small budget the search stops on the budget
    wall = grid_of(((1.5, -1.2), (1.5, 1.2)))
    res = hybrid_astar(wall, (0.0, 0.0, 0.0), (3.0, 0.0), HybridAStarParams(clearance_m=R_ROBOT, max_expansions=5))
    assert res.status == "budget" and res.expansions == 5 and res.path is None


def test_astar_blocked_start_and_goal() -> None:
    """0.2 m from a wall (radius 0.445): released, no path and a one-point fallback; ours backs
    out (it may move while it comes no closer) but never through the wall."""
    g = grid_of(((0.2, -1.0), (0.2, 1.0)))
    released = HybridAStarParams(escape=False)
    assert hybrid_astar(g, (0.0, 0.0, 0.0), (-2.0, 0.0), released).status == "start_blocked"
    assert len(fallback_path(g, (-2.0, 0.0), released)) == 1
    res = hybrid_astar(g, (0.0, 0.0, math.pi), (-2.0, 0.0), HybridAStarParams())
    assert res.status == "direct" and res.path is not None
    res = hybrid_astar(g, (0.0, 0.0, 0.0), (-2.0, 1.5), HybridAStarParams())
    assert res.found and res.path is not None
    dense = resample_polyline(res.path[:, :2], np.linspace(0.0, 1.0, 300))
    assert g.clearance(dense).min() >= g.clearance([[0.0, 0.0]])[0] - 1e-9
    res = hybrid_astar(g, (0.0, 0.0, 0.0), (2.0, 0.0), HybridAStarParams())
    assert res.path is None or g.clearance(resample_polyline(res.path[:, :2], np.linspace(0, 1, 300))).min() > 0.15
    assert len(fallback_path(g, (-2.0, 0.0), HybridAStarParams())) > 10
    assert hybrid_astar(g, (-1.0, 0.0, 0.0), (0.25, 0.5), HybridAStarParams()).status == "goal_blocked"


# ----------------------------------------------------------------------------- B-spline


def test_spline_basis_is_clamped_and_a_partition_of_unity() -> None:
    sp = SplineOptimizer(SplineParams(time_reallocation=False))
    np.testing.assert_allclose(sp.basis.sum(axis=1), 1.0, atol=1e-12)
    ctrl = np.random.default_rng(0).normal(size=(10, 2))
    r = sp.evaluate(ctrl, 0.2)
    np.testing.assert_allclose(r.samples[0], ctrl[0], atol=1e-12)
    np.testing.assert_allclose(r.samples[-1], ctrl[-1], atol=1e-12)
    assert len(r.samples) == 40 and r.times_s[-1] == pytest.approx(7 * 0.2)


def test_greville_seed_runs_a_straight_path_at_constant_speed() -> None:
    """timing=clamped: d_j / dt everywhere; the released seed runs its end spans 3x faster."""
    path = np.array([[0.0, 0.0], [2.1, 0.0]])
    ours = SplineOptimizer(SplineParams(time_reallocation=False))
    seed = ours.seed(path)
    dj = ours.spacing(seed)
    assert dj == pytest.approx(2.1 / 7)
    r = ours.evaluate(seed, dj / 1.2)
    np.testing.assert_allclose(r.speed_mps, 1.2, rtol=1e-9)
    rel = SplineOptimizer(SplineParams(timing="released", time_reallocation=False))
    seed = rel.seed(path)
    dj = rel.spacing(seed)
    assert dj == pytest.approx(2.1 / 9)
    r = rel.evaluate(seed, dj / 1.2)
    assert r.speed_mps[0] == pytest.approx(3 * 1.2) and r.speed_mps[len(r.speed_mps) // 2] == pytest.approx(1.2)


@pytest.mark.parametrize("timing", ["clamped", "released"])
@pytest.mark.parametrize("smoothness", ["polygon", "timed"])
def test_spline_analytic_gradient_matches_finite_differences(timing: str, smoothness: str) -> None:
    g = grid_of(((0.5, 1.0), (3.0, 1.2)), ((1.0, -1.5), (2.5, -0.8)))
    rng = np.random.default_rng(4)
    # a small d_thr so that some control points pay and others do not; fast enough to pay the limits
    sp = SplineOptimizer(SplineParams(d_thr_m=1.0, timing=timing, smoothness=smoothness, v_max_mps=1.0, a_max_mps2=0.5))
    ctrl = sp.seed(np.array([[0.0, 0.0], [1.5, 0.6], [3.2, 0.0]]))
    guide = sp.guidance(np.array([[0.0, 0.0], [3.2, 0.3]]))
    for _ in range(5):
        x = ctrl[sp.free].ravel() + rng.normal(0.0, 0.25, 8)
        # keep every point strictly inside its cell (the distance is bilinear per cell)
        cells = np.floor(x / 0.1)
        x = (cells + np.clip(x / 0.1 - cells, 0.15, 0.85)) * 0.1
        for dt in (0.15, 0.6):
            f, grad = sp.cost(x, ctrl, guide, g, dt)
            fp, gp = sp.problem(ctrl, guide, g, dt)(x)
            assert fp == pytest.approx(f, rel=1e-12)
            np.testing.assert_allclose(gp, grad, rtol=1e-10, atol=1e-9)
            num = np.empty_like(x)
            for i in range(x.size):
                e = np.zeros_like(x)
                e[i] = 1e-7
                num[i] = (
                    sp.cost(x + e, ctrl, guide, g, dt, False)[0] - sp.cost(x - e, ctrl, guide, g, dt, False)[0]
                ) / 2e-7
            assert grad is not None
            np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-4 * max(1.0, np.abs(num).max()))


def test_optimised_spline_keeps_clearance_where_a_feasible_one_exists() -> None:
    """Corridor walls at y = +-1 (0.2 m either side of the centre line keep 0.8 m); the seed's
    middle bulges to y = 0.55 (0.45 m from the wall), its fixed ends lie on the centre line.
    With the paper's weights the optimised spline keeps >= 0.8 m everywhere: its control
    points are in the band, so by the convex-hull property is the curve."""
    g = grid_of(((-3.5, 1.0), (3.5, 1.0)), ((-3.5, -1.0), (3.5, -1.0)))
    thr = 0.8
    sp = SplineOptimizer(SplineParams(d_thr_m=thr))
    seed = sp.seed(np.array([[0.0, 0.0], [0.9, 0.0], [1.3, 0.55], [1.9, 0.55], [2.3, 0.0], [3.2, 0.0]]))
    guide = sp.guidance(np.array([[0.0, 0.0], [3.2, 0.0]]))
    assert g.clearance(seed).min() < 0.5 and g.clearance(seed[~np.isin(np.arange(10), sp.free)]).min() >= thr
    for dt in (0.3, 0.6, 1.5):
        r = sp.optimize(seed, guide, g, dt)
        assert g.clearance(r.control_points).min() >= thr - 1e-6, dt
        assert g.clearance(r.samples).min() >= thr - 1e-6, dt
        assert r.cost < r.cost_seed


def test_optimiser_clears_an_obstacle_corner() -> None:
    """A wall end on the A* path: the seed's inner points are 0.47 m from it, and 0.55 m is
    feasible. With the collision term dominant (w_c 4000 against the polygon's jerk) the inner
    control points (which the term is evaluated on, as released) keep 0.55 m. (With the paper's
    balance smoothness wins this trade: the clearance term is a soft one.)"""
    g = grid_of(((-3.5, 1.5), (3.5, 1.5)), ((-3.5, -1.5), (3.5, -1.5)), ((1.5, -0.2), (1.5, 1.5)))
    a = hybrid_astar(g, (0.0, 0.0, 0.0), (3.0, 0.0), HybridAStarParams(clearance_m=R_ROBOT))
    assert a.path is not None
    thr = 0.55
    strong = SplineOptimizer(SplineParams(d_thr_m=thr, w_c=4000.0, smoothness="polygon"))
    seed = strong.seed(a.path[:, :2])
    guide = strong.guidance(a.path[:, :2])
    assert g.clearance(seed[strong.free]).min() < 0.5
    for dt in (0.3, 1.0):
        r = strong.optimize(seed, guide, g, dt)
        assert g.clearance(r.control_points[strong.free]).min() >= thr - 0.01
        assert r.cost < r.cost_seed


def test_time_reallocation_respects_v_max_and_a_max() -> None:
    g = grid_of()
    path = np.array([[0.0, 0.0], [1.0, 0.8], [1.5, 2.0], [0.5, 2.8]])
    ours = SplineOptimizer(SplineParams())
    seed = ours.seed(path)
    dt = 0.05  # far too fast: 1.3 m spans in 0.05 s
    r = ours.optimize(seed, ours.guidance(path), g, dt)
    assert r.reallocation > 1.0 and r.dt_s == pytest.approx(dt * r.reallocation)
    assert r.speed_mps.max() <= 2.0 * 1.05
    assert r.accel_mps2.max() <= 1.0 * 1.05
    # a dense check between the 40 samples: within 5 %
    u = np.linspace(0.0, 7.0, 2000)
    from scipy.interpolate import BSpline

    spl = BSpline(ours.knots, r.control_points, 3)
    v = np.hypot(*spl.derivative(1)(u).T) / r.dt_s
    acc = np.hypot(*spl.derivative(2)(u).T) / r.dt_s**2
    assert v.max() <= 2.0 * 1.05 and acc.max() <= 1.0 * 1.05
    # released: the soft w_d terms alone leave it far beyond the limits
    rel = SplineOptimizer(SplineParams(time_reallocation=False))
    r = rel.optimize(seed, rel.guidance(path), g, dt)
    assert r.reallocation == 1.0 and r.speed_mps.max() > 10.0


def test_optimiser_keeps_its_point_when_the_iterations_run_out() -> None:
    g = grid_of(((0.5, 1.0), (3.0, 1.2)))
    path = np.array([[0.0, 0.0], [1.5, 0.8], [3.0, 0.2]])
    for accept, changed in (("best", True), ("success", False)):
        sp = SplineOptimizer(SplineParams(max_iter=2, accept=accept))
        seed = sp.seed(path)
        r = sp.optimize(seed, sp.guidance(path), g, 0.3)
        assert r.iterations == 2
        assert (not np.allclose(r.control_points, seed)) == changed


# ----------------------------------------------------------------------------- timing PID


def test_incremental_pid_is_the_positional_pid() -> None:
    pid = IncrementalPID(16.0, 8.0, 2.0)
    e = [0.0, 0.3, 0.5, 0.2, -0.1, -0.4]
    out = [pid.update(x, 0.1) for x in e]
    prev = [0.0, *e[:-1]]
    want = [16.0 * x + 8.0 * sum(e[: i + 1]) * 0.1 + 2.0 * (x - p) / 0.1 for i, (x, p) in enumerate(zip(e, prev))]
    np.testing.assert_allclose(out, want, atol=1e-12)


def test_pid_raises_the_speed_when_the_target_pulls_away_and_lowers_it_when_close() -> None:
    timing = AdaptiveTiming(TimingParams())
    away = [timing.update(d, 1.5, 0.1) for d in (1.5, 1.52, 1.55, 1.6)]
    assert away[0] == pytest.approx(1.2)
    assert away[1] > 1.2 and all(b >= a for a, b in itertools.pairwise(away)) and away[-1] <= 1.8
    timing.reset()
    close = [timing.update(d, 1.5, 0.1) for d in (1.5, 1.48, 1.45, 1.4)]
    assert close[1] < 1.2 and all(b <= a for a, b in itertools.pairwise(close)) and close[-1] >= 0.0
    # the knot spacing follows: dt = max(d_j, 0.15) / v_ref
    assert timing.knot_spacing(0.3, 1.2) == pytest.approx(0.25)
    assert timing.knot_spacing(0.05, 1.0) == pytest.approx(0.15)


def test_pid_anti_windup() -> None:
    """2 s at 1 m behind, then 5 cm inside the distance: with anti-windup the reference speed is
    below nominal at once; the released unbounded integral (16 (m/s) after 2 s) holds it at
    the 1.8 m/s maximum for many seconds."""
    out = {}
    for aw in (True, False):
        t = AdaptiveTiming(TimingParams(anti_windup=aw))
        for _ in range(20):
            t.update(2.5, 1.5, 0.1)
        out[aw] = [t.update(1.45, 1.5, 0.1) for _ in range(50)]
    assert max(out[True][1:]) < 1.2 and out[True][-1] == 0.0
    assert all(v == 1.8 for v in out[False][1:])


# ----------------------------------------------------------------------------- MPC tracker


def _closed_loop(ref, start, steps: int = 80, params: TrackerParams | None = None) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Drive a unicycle with the tracker along a world reference p(t); position errors."""
    trk = MPCTracker(params or TrackerParams())
    x, y, th = start
    v = w = 0.0
    dt = 0.1
    tau = np.linspace(0.0, 2.5, 26)
    err = []
    for k in range(steps):
        t = k * dt
        pw = ref(t + tau)
        d = ref(t + tau + 1e-4) - pw
        c, s = math.cos(th), math.sin(th)
        rel = pw - (x, y)
        loc = np.column_stack((c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]))
        out = trk.track(loc, np.arctan2(d[:, 1], d[:, 0]) - th, tau, v, w)
        assert out.solved
        v, w = out.v, out.w
        x += v * dt * math.cos(th)
        y += v * dt * math.sin(th)
        th += w * dt
        p = ref(np.array([t + dt]))[0]
        err.append(math.hypot(x - p[0], y - p[1]))
    return np.array(err)


def test_tracker_follows_a_straight_reference() -> None:
    """From rest, 0.3 m beside a 1 m/s line: within 2 cm after 3 s, 1 mm at 8 s."""
    err = _closed_loop(lambda t: np.column_stack((t, 0.0 * t)), (0.0, 0.3, 0.0))
    assert err[30:].max() < 0.02 and err[-1] < 1e-3


def test_tracker_follows_a_curved_reference() -> None:
    """A 2 m radius circle at 1 m/s (0.5 rad/s): within 2 cm of the reference after 3 s."""
    circle = lambda t: np.column_stack((2.0 * np.sin(0.5 * t), 2.0 - 2.0 * np.cos(0.5 * t)))  # noqa: E731
    err = _closed_loop(circle, (0.0, 0.2, 0.0))
    assert err[30:].max() < 0.02


def test_tracker_keeps_within_the_limits_and_never_reverses() -> None:
    # a reference behind the robot: no reverse, so it stops (v >= 0) and turns
    trk = MPCTracker(TrackerParams())
    tau = np.linspace(0.0, 2.0, 21)
    behind = np.column_stack((-tau, 0.0 * tau))
    out = trk.track(behind, np.full(21, math.pi), tau, 0.5, 0.0)
    assert 0.0 <= out.v < 0.5 and abs(out.w) <= math.pi
    # released: linearised about the reference, driving forward looks like approaching it
    rel = MPCTracker(TrackerParams(linearisation="reference")).track(behind, np.full(21, math.pi), tau, 0.5, 0.0)
    assert rel.v > 0.5
    # the predicted speeds stay within [0, v_max] (velocity constraints in the QP)
    fast = np.column_stack((4.0 * tau, 0.0 * tau))
    out = trk.track(fast, np.zeros(21), tau, 1.9, 0.0)
    assert out.solved and out.v <= 2.0 + 1e-9
    step = np.hypot(*np.diff(out.predicted, axis=0).T) / 0.1
    assert step.max() <= 2.0 + 1e-6


def test_tracker_reference_resampling() -> None:
    samples = np.column_stack((np.linspace(0.0, 1.0, 11), np.zeros(11)))
    xr, ur = reference_from_samples(samples, np.zeros(11), np.linspace(0.0, 1.0, 11), 20, 0.1)
    assert xr.shape == (21, 5) and ur.shape == (20, 2)
    np.testing.assert_allclose(xr[:10, 3], 1.0)  # 1 m/s while the path lasts
    np.testing.assert_allclose(xr[11:, :2], [[1.0, 0.0]] * 10)  # then held at its end
    assert xr[11:, 3].max() == 0.0


# ----------------------------------------------------------------------------- the planner


class TestBSOHFCContract(PlannerContractTests):
    def make_planner(self) -> BSOHFCPlanner:
        return BSOHFCPlanner()


class TestBSOHFCReleasedContract(PlannerContractTests):
    """Every released behaviour at once (``compat=released``) keeps the contract too."""

    def make_planner(self) -> BSOHFCPlanner:
        return BSOHFCPlanner(**compat_values(BSOHFCPlanner.params, "released"))

    @pytest.mark.slow
    def test_full_contract(self) -> None:
        super().test_full_contract()


def test_registered_and_documented() -> None:
    from followbench.plugins import get_registry

    assert get_registry().load("planner", "bso-hfc") is BSOHFCPlanner
    assert all(spec.help for spec in BSOHFCPlanner.params)
    released = compat_values(BSOHFCPlanner.params, "released")
    assert set(released) >= {"spline_timing", "astar_heuristic", "pid_anti_windup", "lost_action", "mpc_linearisation"}
    BSOHFCPlanner(**released)


def test_bad_parameters_are_one_line_errors() -> None:
    with pytest.raises(ParamError, match="astar_steering_rad"):
        BSOHFCPlanner(astar_steering_rad="0.2,left")
    with pytest.raises(ParamError, match="v_ref_min_mps"):
        BSOHFCPlanner(v_ref_min_mps=1.0, v_ref_max_mps=0.5)
    with pytest.raises(ParamError, match="spline_timing"):
        BSOHFCPlanner(spline_timing="uniform")


def _planner(**kw):  # type: ignore[no-untyped-def]
    p = BSOHFCPlanner(**kw)
    p.reset(context(), np.random.default_rng(0))
    return p


def test_plan_debug_path_info_and_approach() -> None:
    """Target 4 m ahead walking away: the robot drives toward it; the path is the optimised
    spline (world frame), starting at the robot and heading for the target."""
    p = _planner()
    robot = RobotState(x=1.0, y=2.0, theta=0.0, v=1.0)
    cmd = p.plan(observation(robot, Person(id=0, x=5.0, y=2.0, vx=1.0)))
    assert cmd.v > 0.5 and abs(cmd.w) < 0.3
    dbg = cmd.debug
    assert dbg is not None and dbg.mode == "follow" and dbg.path is not None
    assert dbg.path.shape == (40, 2)
    np.testing.assert_allclose(dbg.path[0], [1.0, 2.0], atol=1e-9)
    assert dbg.path[-1, 0] > 3.5 and abs(dbg.path[-1, 1] - 2.0) < 0.2
    info = dbg.info
    for key in ("astar_expansions", "spline_iterations", "mpc_iterations", "map_ms", "astar_ms", "spline_ms", "mpc_ms"):
        assert key in info and math.isfinite(info[key])
    assert info["bso_mode"] == MODES["track"] and info["v_ref"] > 1.2


def test_path_goes_round_a_wall_between_robot_and_target() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    scan = scan_of_segments(robot, [((1.5, -1.0), (1.5, 1.0))])
    p = _planner()
    cmd = p.plan(observation(robot, Person(id=0, x=3.2, y=0.0, vx=0.5), scan=scan))
    info = cmd.debug.info  # type: ignore[union-attr]
    assert info["astar_status"] == 1.0 and info["astar_expansions"] > 0
    path = cmd.debug.path  # type: ignore[union-attr]
    at_wall = path[np.abs(path[:, 0] - 1.5) < 0.1]
    assert len(at_wall) and np.abs(at_wall[:, 1]).min() > 1.0


def test_hold_when_the_target_stands_at_the_distance() -> None:
    p = _planner()
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    cmd = p.plan(observation(robot, Person(id=0, x=1.55, y=0.0)))
    assert (cmd.v, cmd.w) == (0.0, 0.0) and cmd.debug.info["bso_mode"] == MODES["hold"]  # type: ignore[union-attr]


def test_lost_and_search_state_machine() -> None:
    target = Person(id=0, x=3.0, y=0.0, vx=1.0)
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=1.0)
    seen = [observation(robot, Person(id=0, x=3.0 + 0.1 * k, y=0.0, vx=1.0), step=k) for k in range(5)]
    unseen = [observation(robot, None, step=5 + k) for k in range(5)]
    back = [observation(robot, target, step=10 + k) for k in range(3)]

    def modes(p: BSOHFCPlanner) -> list[tuple[float, float, float]]:
        out = []
        for o in seen + unseen + back:
            c = p.plan(o)
            out.append((c.debug.info["bso_mode"], c.v, c.w))  # type: ignore[union-attr]
        return out

    ours = modes(_planner())
    got = [m for m, _, _ in ours]
    T, L, S, A = MODES["track"], MODES["lost"], MODES["search"], MODES["reacquire"]
    assert got == [T] * 5 + [L, L, S, S, S] + [A, T, T]
    assert ours[5][1] > 0.0  # ours: keeps driving toward the predicted target while the loss is confirmed
    rel = modes(_planner(lost_action="stop"))
    assert [m for m, _, _ in rel] == got
    assert rel[5][1:] == (0.0, 0.0) and rel[6][1:] == (0.0, 0.0)  # released: stops


def test_side_following_plans_to_the_virtual_target() -> None:
    """Side following (left, 1.5 m) of a target walking +x: the planning target is 1.5 m ahead of
    the side pose (released virtual target), the robot heads up-left of the target."""
    follow = FollowConfig(mode="side", distance_m=1.5, side="left")
    p = BSOHFCPlanner()
    p.reset(context(follow), np.random.default_rng(0))
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=0.5)
    cmd = None
    for k in range(6):
        tgt = Person(id=0, x=1.0 + 0.1 * k, y=-1.5, vx=1.0)
        cmd = p.plan(observation(robot, tgt, step=k, follow=follow))
    assert cmd is not None and cmd.debug is not None and cmd.debug.path is not None
    end = cmd.debug.path[-1]
    # virtual target: (1.5 + 1.5, -1.5 + 1.5) = (3.0, 0.0); the spline ends near it
    assert math.hypot(end[0] - 3.0, end[1] - 0.0) < 0.5


def test_visible_humans_are_obstacles() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    humans = people([(1, 1.6, 0.0, 0.0, 0.0)])
    p = _planner()
    cmd = p.plan(observation(robot, Person(id=0, x=3.6, y=0.0, vx=0.8), humans=humans))
    path = cmd.debug.path  # type: ignore[union-attr]
    assert np.hypot(path[:, 0] - 1.6, path[:, 1]).min() >= 0.3 + R_ROBOT - 0.02
    assert cmd.debug.info["astar_expansions"] > 0  # type: ignore[union-attr]
    # released: no check of the optimised curve, which the 1/dt^6 jerk term pulls into the human
    p = _planner(spline_collision_check=False)
    cmd = p.plan(observation(robot, Person(id=0, x=3.6, y=0.0, vx=0.8), humans=humans))
    path = cmd.debug.path  # type: ignore[union-attr]
    assert np.hypot(path[:, 0] - 1.6, path[:, 1]).min() < 0.3 + R_ROBOT - 0.1


def test_solver_failures_give_a_safe_command() -> None:
    """An empty scan beam array and a target on the robot: finite commands, no exception."""
    p = _planner()
    spec = LidarSpec()
    empty = LidarScan(angles=spec.angles(), ranges=readonly(np.full(spec.beams, np.nan)), range_max_m=5.0)
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    for k in range(3):
        cmd = p.plan(observation(robot, Person(id=0, x=0.1, y=0.0), step=k, scan=empty))
        assert math.isfinite(cmd.v) and math.isfinite(cmd.w)
