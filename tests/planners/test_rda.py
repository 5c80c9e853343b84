"""The RDA-style MPC solver (followbench_planners.mpc): geometry, the exact dual sub-problem,
hand-worked closed-loop cases, limits, failures and the OBCA/IPOPT reference."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from followbench.sim.robot import clip_command, integrate
from followbench.types import RobotSpec
from followbench_planners.mpc.dual import lambda_from_direction, solve_dual
from followbench_planners.mpc.geometry import (
    box_polygon_distance,
    halfspaces,
    point_polygon_distance,
    to_body,
)
from followbench_planners.mpc.rda import (
    RDAConfig,
    RDAObstacles,
    RDAResult,
    RDASolver,
    rollout,
    trajectory_distances,
)

#: the scenarios' robot (robot=followbench): the released +-2 m/s, physical braking
ROBOT = RobotSpec(v_min_mps=-2.0, v_max_mps=2.0)
HX, HY = 0.35, 0.275
TOL = 1e-6


def _config(**kw: object) -> RDAConfig:
    return RDAConfig.from_robot(ROBOT, **kw)


def _box(cx: float, cy: float, ax: float, ay: float, ang: float = 0.0) -> np.ndarray:
    c, s = math.cos(ang), math.sin(ang)
    base = np.array([[-ax, -ay], [ax, -ay], [ax, ay], [-ax, ay]])
    return np.array([cx, cy]) + base @ np.array([[c, s], [-s, c]])


def _assert_limits(cfg: RDAConfig, res: RDAResult, v_now: float, w_now: float) -> None:
    u = res.controls
    assert np.all(u[:, 0] <= cfg.v_max_mps + TOL) and np.all(u[:, 0] >= cfg.v_min_mps - TOL)
    assert np.all(np.abs(u[:, 1]) <= cfg.w_max_radps + TOL)
    du = np.abs(np.diff(u, axis=0))
    assert np.all(du[:, 0] <= cfg.a_max_mps2 * cfg.dt_s + 1e-4)
    assert np.all(du[:, 1] <= cfg.alpha_max_radps2 * cfg.dt_s + 1e-4)
    # the first control is reachable from the executed velocity in one step
    v, w = u[0]
    assert v_now - cfg.decel_max_mps2 * cfg.dt_s - TOL <= v <= v_now + cfg.a_max_mps2 * cfg.dt_s + TOL
    assert abs(w - w_now) <= cfg.alpha_max_radps2 * cfg.dt_s + TOL


def _closed_loop(
    solver: RDASolver,
    goal: np.ndarray,
    obstacles_at: object,
    steps: int,
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[np.ndarray, list[RDAResult], list[float]]:
    """Drive the simulator's robot model with the solver's first controls; ``obstacles_at(k)``
    gives (the obstacles the solver sees, the true obstacles after the step)."""
    cfg = solver.config
    s = np.array(start, float)
    v = (0.0, 0.0)
    states = [s.copy()]
    results = []
    clearance = []
    for k in range(steps):
        seen, true_next = obstacles_at(k)  # type: ignore[operator]
        res = solver.solve(s, goal, seen, velocity=v)
        if res.status == "infeasible_start":  # already in contact: a clean failure, the episode is over
            assert not res.ok and np.all(res.controls == 0.0)
            clearance.append(-1.0)
            break
        assert res.ok, res.status
        _assert_limits(cfg, res, *v)
        results.append(res)
        u = res.first_control
        vv, ww, clipped = clip_command(u[0], u[1], v[0], v[1], ROBOT, cfg.dt_s)
        assert not clipped or max(abs(vv - u[0]), abs(ww - u[1])) < 1e-6  # tied first control: executable
        s = np.array(integrate(s[0], s[1], s[2], vv, ww, cfg.dt_s))
        v = (vv, ww)
        states.append(s.copy())
        if len(true_next):
            clearance.append(float(trajectory_distances(cfg, s[None], true_next)[0].min()))
    return np.array(states), results, clearance


# ----------------------------------------------------------------------------- geometry


def test_box_polygon_distance_matches_shapely() -> None:
    rng = np.random.default_rng(0)
    n = 400
    polys = np.array(
        [_box(*rng.uniform(-2, 2, 2), *rng.uniform(0.02, 1.0, 2), rng.uniform(0, math.pi)) for _ in range(n)]
    )
    polys[:60, 3] = polys[:60, 2]  # triangles (padded by repetition)
    polys[60:100] = polys[60:100, :1]  # points
    d, normal, bp = box_polygon_distance(polys, HX, HY)
    box = shapely.box(-HX, -HY, HX, HY)
    geoms = [shapely.Point(p[0]) if 60 <= i < 100 else shapely.Polygon(p) for i, p in enumerate(polys)]
    ref = np.array([shapely.distance(box, g) for g in geoms])
    inter = np.array([shapely.intersects(box, g) for g in geoms])
    assert np.abs(d[~inter] - ref[~inter]).max() < 1e-12
    assert np.all(d[inter] <= 0.0)
    assert np.allclose(np.hypot(normal[:, 0], normal[:, 1]), 1.0)
    for i in np.flatnonzero(inter)[:50]:  # moving the box by the depth along the normal separates it
        moved = shapely.affinity.translate(box, *(normal[i] * (-d[i] + 1e-7)))
        assert shapely.intersection(moved, geoms[i]).area < 1e-9
    for i in np.flatnonzero(~inter)[:50]:  # the box point is the closest one, the normal its direction
        assert shapely.distance(shapely.Point(bp[i]), geoms[i]) == pytest.approx(d[i], abs=1e-12)
        moved = shapely.affinity.translate(box, *(-normal[i] * (d[i] - 1e-7)))
        assert shapely.distance(moved, geoms[i]) < 1e-6


def test_point_polygon_distance_and_halfspaces() -> None:
    sq = _box(1.0, 0.0, 0.5, 0.5)[None]
    assert point_polygon_distance(np.array([0.0, 0.0]), sq)[0] == pytest.approx(0.5)
    assert point_polygon_distance(np.array([1.2, 0.1]), sq)[0] == 0.0
    assert point_polygon_distance(np.array([2.0, 1.0]), sq)[0] == pytest.approx(math.hypot(0.5, 0.5))
    A, b, real = halfspaces(sq)
    assert real.sum() == 4
    # A x <= b inside, unit outward normals (CCW): bottom edge first
    assert np.allclose(A[0, 0], [0.0, -1.0]) and b[0, 0] == pytest.approx(0.5)
    assert np.all(A[0] @ np.array([1.0, 0.0]) <= b[0])


def test_lambda_decomposition_is_the_best_representation() -> None:
    """lambda >= 0, A^T lambda = y, lambda^T b = support of the obstacle in direction y."""
    rng = np.random.default_rng(1)
    tri = np.array([[0.0, 0.0], [2.0, 0.0], [0.5, 1.5], [0.5, 1.5]])  # a triangle, padded
    A, b, real = halfspaces(np.repeat(tri[None], 30, axis=0))
    y = rng.normal(size=(30, 2))
    lam = lambda_from_direction(y, A, real, np.zeros(30, bool))
    assert np.all(lam >= 0)
    assert np.allclose(np.einsum("ne,nek->nk", lam, A), y, atol=1e-12)
    support = (y[:, None, :] * tri[None, :3]).sum(-1).max(axis=1)
    assert np.allclose((lam * b).sum(1), support, atol=1e-12)


def test_dual_reformulation_matches_ipopt_on_the_original_problem() -> None:
    """The five-variable reformulation solved by the batched interior point equals the
    sub-problem in (lambda, mu) solved by IPOPT (ADMM dual step, dual_step=admm)."""
    ca = pytest.importorskip("casadi")
    rng = np.random.default_rng(1)
    G = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], float)
    h = np.array([HX, HY, HX, HY])
    for _ in range(12):
        V = _box(*rng.uniform(-2, 2, 2), *rng.uniform(0.1, 1.0, 2), rng.uniform(0, math.pi))
        p, th = rng.uniform(-1, 1, 2), rng.uniform(-math.pi, math.pi)
        kappa, xi = rng.uniform(-1.5, 0.2), rng.normal(0, 0.3, 2)
        rho = float(rng.choice([1.0, 200.0]))
        vb = to_body(V[None], np.array([[p[0], p[1], th]]))
        sol = solve_dual(vb, HX, HY, np.array([kappa]), xi[None], rho, 1.0, penetration=False)
        q, y = sol.q[0], sol.y_body[0]
        ours = rho / 2 * min(sol.value[0] + kappa, 0.0) ** 2 + 0.5 * float(np.sum((q + y + xi) ** 2))
        A, b, _ = halfspaces(V[None])
        R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        lam, mu = ca.SX.sym("l", 4), ca.SX.sym("m", 4)
        bound = ca.dot(lam, ca.DM(A[0] @ p - b[0])) - ca.dot(mu, ca.DM(h))
        H = ca.mtimes(ca.DM(G.T), mu) + ca.mtimes(ca.DM(R.T @ A[0].T), lam) + ca.DM(xi)
        f = rho / 2 * ca.fmin(bound + kappa, 0) ** 2 + 0.5 * ca.sumsqr(H)
        nlp = {"x": ca.vertcat(lam, mu), "f": f, "g": ca.sumsqr(ca.mtimes(ca.DM(A[0].T), lam))}
        solver = ca.nlpsol("s", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": 1e-12})
        ref = float(solver(x0=np.full(8, 0.1), lbx=0, ubx=np.inf, lbg=-np.inf, ubg=1)["f"])
        assert ours == pytest.approx(ref, rel=1e-5, abs=1e-8)


def test_certificate_is_the_signed_distance() -> None:
    rng = np.random.default_rng(2)
    V = np.array([_box(*rng.uniform(-2, 2, 2), *rng.uniform(0.1, 1.0, 2), rng.uniform(0, math.pi)) for _ in range(50)])
    sol = solve_dual(V, HX, HY, np.zeros(50), np.zeros((50, 2)), 200.0, 1.0, certificate=True)
    d = box_polygon_distance(V, HX, HY)[0]
    assert np.allclose(sol.value, d)
    # a valid bound: lambda^T (A p - b) - mu^T h with G^T mu + y = 0 and |y| <= 1 (here = 1)
    assert np.allclose(np.hypot(*sol.y_body.T), 1.0) and np.allclose(sol.alignment, 0.0)
    support = (V * sol.y_body[:, None, :]).sum(-1).max(axis=1)
    bound = -support - (HX * np.abs(sol.q[:, 0]) + HY * np.abs(sol.q[:, 1]))
    assert np.allclose(bound, d)


# ----------------------------------------------------------------------------- hand-worked cases


def test_empty_world_is_plain_tracking() -> None:
    """No obstacle: one iteration, residuals 0, d at its upper bound, and the first control
    accelerates as hard as allowed toward a goal straight ahead."""
    cfg = _config()
    res = RDASolver(cfg).solve(np.zeros(3), np.array([5.0, 0.0, 0.0]))
    assert res.status == "solved" and res.iterations == 1
    assert res.primal_residual == 0.0 and res.dual_residual == 0.0
    assert np.allclose(res.safety_distances, cfg.max_sd_m)
    assert res.first_control == pytest.approx((cfg.a_max_mps2 * cfg.dt_s, 0.0), abs=1e-4)
    # the speed ramps up at a_max: v_t = 0.2 (t + 1)
    assert np.allclose(res.controls[:, 0], 0.2 * np.arange(1, 11), atol=1e-3)
    assert np.allclose(res.states, rollout(np.zeros(3), res.controls, cfg.dt_s))
    assert np.isinf(res.distances).all()


#: the solver run to convergence (the reference check's settings)
CONVERGED = {"max_iterations": 50, "tolerance": 1e-5, "osqp_eps": 1e-6}
#: closed loop at the planner's settings (at most 4 ADMM iterations, early stop at 0.2): the
#: truncated iterations let the next state fall short of min_sd by up to this much (m)
DEFAULT_SLACK = 0.02


@pytest.mark.parametrize("converged", [False, True])
def test_box_straight_ahead_stops_or_goes_round_and_keeps_its_distance(converged: bool) -> None:
    cfg = _config(**CONVERGED) if converged else _config()
    slack = 1e-3 if converged else DEFAULT_SLACK
    solver = RDASolver(cfg)
    box = RDAObstacles.from_polygons([_box(2.3, 0.0, 0.3, 0.5)])
    states, results, clearance = _closed_loop(solver, np.array([5.0, 0.0, 0.0]), lambda k: (box, box), 60)
    assert min(clearance) >= cfg.min_sd_m - slack
    for k, r in enumerate(results):
        # the next state is the plan's first one: the clearance the plan reports is what it gets
        assert clearance[k] == pytest.approx(r.distances[0], abs=1e-9)
        assert clearance[k] >= r.safety_distances[0] - slack  # ... and at least its safety distance
    # the box is centred: the plan stops in front of it (at min_sd) or goes round it
    final = states[-1]
    stopped = abs(results[-1].first_control[0]) < 1e-2 and final[0] + HX < 2.0
    passed = final[0] > 2.6
    assert stopped or passed


def test_box_beside_the_path_is_passed_at_its_distance() -> None:
    """A box 0.075 m clear of the swept path: passed without stopping, at >= min_sd."""
    cfg = _config()
    box = RDAObstacles.from_polygons([_box(2.3, -0.85, 0.3, 0.5)])  # top edge at y = -0.35
    states, _, clearance = _closed_loop(RDASolver(cfg), np.array([6.0, 0.0, 0.0]), lambda k: (box, box), 60)
    assert min(clearance) >= cfg.min_sd_m - DEFAULT_SLACK
    assert states[-1][0] > 5.0
    assert states[:, 1].max() > 0.02  # it made room


def test_corridor_keeps_clear_of_both_walls() -> None:
    cfg = _config()
    walls = RDAObstacles.from_polygons([_box(5.5, 1.35, 6.5, 0.05), _box(5.5, -1.35, 6.5, 0.05)])
    goal = np.array([10.0, 0.9, 0.0])  # close to the left wall: d_t trades distance for tracking
    states, results, clearance = _closed_loop(RDASolver(cfg), goal, lambda k: (walls, walls), 60, start=(0, -0.6, 0))
    assert min(clearance) >= cfg.min_sd_m - DEFAULT_SLACK
    assert np.all(np.abs(states[:, 1]) < 1.3 - HY)
    assert states[-1][0] > 7.0
    # a goal 10 m away pulls hard on the linearised dynamics: the iterations do not always settle
    # within the cap here (the recorded following episodes of benchmarks/bench_mpc.py do), but the
    # returned plan is always the best iterate and most calls stop after one iteration
    assert np.mean([r.status == "solved" for r in results]) >= 0.6


@pytest.mark.parametrize("motion", ["cv", "static"])
def test_person_crossing_is_passed_behind_with_constant_velocity_prediction(motion: str) -> None:
    """A person crosses 2.5 m ahead at 1 m/s, 1.2 m to the right: the robot cannot pass in
    front. Predicted at constant velocity the plan lets them pass (0.1 m clearance kept);
    held static (the released people model) the robot drives into them."""
    cfg = _config()
    p0, pv = np.array([2.5, -1.2]), np.array([0.0, 1.0])

    def obstacles(k: int) -> tuple[RDAObstacles, RDAObstacles]:
        seen = RDAObstacles.from_disks((p0 + pv * 0.1 * k)[None], 0.3, (pv if motion == "cv" else np.zeros(2))[None])
        return seen, RDAObstacles.from_disks((p0 + pv * 0.1 * (k + 1))[None], 0.3)

    states, _, clearance = _closed_loop(RDASolver(cfg), np.array([6.0, 0.0, 0.0]), obstacles, 45)
    if motion == "cv":
        assert min(clearance) >= cfg.min_sd_m - DEFAULT_SLACK
        k = int(np.argmax(states[1:, 0] + HX >= p0[0] - 0.3))  # the robot's front reaches the person's path
        assert p0[1] + pv[1] * 0.1 * (k + 1) > states[k + 1, 1] + 0.3  # ... after the person crossed it
        assert states[-1][0] > 5.0
    else:
        assert min(clearance) < 0.0


def test_infeasible_start_is_a_clean_failure() -> None:
    cfg = _config()
    solver = RDASolver(cfg)
    inside = RDAObstacles.from_polygons([_box(0.2, 0.0, 0.3, 0.3)])
    res = solver.solve(np.zeros(3), np.array([3.0, 0.0, 0.0]), inside, velocity=(1.0, 0.0))
    assert not res.ok and res.status == "infeasible_start"
    assert np.all(res.controls == 0.0) and res.iterations == 0
    disk = RDAObstacles.from_disks(np.array([[0.5, 0.0]]), 0.3)  # 0.15 m of overlap
    assert RDASolver(cfg).solve(np.zeros(3), np.array([3.0, 0.0, 0.0]), disk).status == "infeasible_start"


def test_nearest_obstacles_fill_the_slots() -> None:
    cfg = _config(max_obstacles=3)
    disks = RDAObstacles.from_disks(np.array([[4.0, 0.0], [1.5, 1.0], [3.0, -2.0], [1.2, -0.9], [6.0, 3.0]]), 0.3)
    res = RDASolver(cfg).solve(np.zeros(3), np.array([3.0, 0.0, 0.0]), disks)
    assert sorted(res.obstacle_index.tolist()) == [1, 2, 3]
    rep = RDASolver(dataclasses.replace(cfg, slot_padding="repeat", max_obstacles=5)).solve(
        np.zeros(3), np.array([3.0, 0.0, 0.0]), RDAObstacles.from_disks(np.array([[2.0, 1.0]]), 0.3)
    )
    assert rep.slots == 5 and rep.obstacle_index.tolist() == [0] * 5


@pytest.mark.parametrize("released", [False, True])
@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    v0=st.floats(-2.0, 2.0),
    w0=st.floats(-math.pi, math.pi),
)
def test_every_plan_respects_the_speed_and_acceleration_limits(released: bool, seed: int, v0: float, w0: float) -> None:
    rng = np.random.default_rng(seed)
    kw = (
        dict(
            dual_step="admm",
            dual_penalty="one",
            exact_penalty=0.0,
            warm_start="released",
            slot_padding="repeat",
            dynamics="euler",
            tie_first_control=True,
        )
        if released
        else {}
    )
    cfg = _config(**kw)
    boxes = [_box(*rng.uniform(1.0, 4.0, 1), *rng.uniform(-2, 2, 1), *rng.uniform(0.1, 0.6, 2), rng.uniform(0, 3))]
    disks = RDAObstacles.from_disks(rng.uniform([0.8, -3.0], [4.0, 3.0], (3, 2)), 0.3, rng.normal(0, 0.5, (3, 2)))
    obs = RDAObstacles.concat(RDAObstacles.from_polygons(boxes), disks)
    solver = RDASolver(cfg)
    for _ in range(2):
        res = solver.solve(np.zeros(3), np.array([*rng.uniform(-4, 5, 2), rng.uniform(-3, 3)]), obs, velocity=(v0, w0))
        if res.status == "infeasible_start":
            return
        assert res.ok
        _assert_limits(cfg, res, v0, w0)
        assert np.all(np.isfinite(res.states))


def test_released_first_control_is_not_tied() -> None:
    cfg = _config(tie_first_control=False)
    res = RDASolver(cfg).solve(np.zeros(3), np.array([-3.0, 0.0, math.pi]), velocity=(2.0, 0.0))
    assert res.first_control[0] < 2.0 - cfg.decel_max_mps2 * cfg.dt_s - 0.05  # brakes harder than physics allows


# ----------------------------------------------------------------------------- the reference


def test_matches_the_obca_ipopt_reference_on_hand_built_problems() -> None:
    """Solved to convergence (50 iterations, tolerance 1e-5), the cost is within 2 % of IPOPT's
    OBCA solution (or lower) with no constraint violated by more than 1 mm."""
    pytest.importorskip("casadi")
    from followbench_planners.mpc.reference import ReferenceSolver, best_of, evaluate_plan

    cfg = _config(**CONVERGED)
    problems = [
        (np.array([0.0, 0.0, 0.0]), (0.0, 0.0), np.array([5.0, 0.0, 0.0]), [_box(2.3, -0.45, 0.3, 0.5)], []),
        (np.array([0.0, -0.6, 0.3]), (1.0, 0.2), np.array([6.0, 0.9, 0.0]), [_box(3.0, 1.35, 6.0, 0.05)], []),
        (np.array([0.0, 0.0, 0.0]), (1.5, 0.0), np.array([6.0, 0.0, 0.0]), [], [(2.5, -1.2, 0.0, 1.0)]),
        (
            np.array([1.0, 1.0, 1.0]),
            (0.5, -0.5),
            np.array([3.0, 4.0, 1.5]),
            [_box(2.0, 2.5, 0.5, 0.2, 0.6)],
            [(3.0, 3.0, -0.5, -0.5)],
        ),
    ]
    for state, vel, goal, polys, people in problems:
        parts = [RDAObstacles.from_polygons(polys)] if polys else []
        if people:
            arr = np.array(people, float)
            parts.append(RDAObstacles.from_disks(arr[:, :2], 0.3, arr[:, 2:]))
        obs = RDAObstacles.concat(*parts)
        res = RDASolver(cfg).solve(state, goal, obs, velocity=vel)
        assert res.ok
        ref_solver = ReferenceSolver(cfg, res.slots)
        sub = obs.subset(res.obstacle_index)
        best = best_of(
            [
                ref_solver.solve(state, vel, res.reference, cfg.ref_speed_mps, obs, res.obstacle_index, res.controls),
                ref_solver.solve(state, vel, res.reference, cfg.ref_speed_mps, obs, res.obstacle_index, None),
            ]
        )
        ours = evaluate_plan(cfg, state, vel, res.reference, cfg.ref_speed_mps, sub, res.controls, res.safety_distances)
        theirs = evaluate_plan(
            cfg, state, vel, res.reference, cfg.ref_speed_mps, sub, best.controls, best.safety_distances
        )
        assert best.success and theirs.violation < 1e-6
        assert ours.violation <= 1e-3
        assert ours.cost <= theirs.cost + 0.02 * abs(theirs.cost) + 1e-6
