"""The MPC family's compiled kernels (followbench_planners.mpc._kernels) compute the numbers of
their numpy definitions bit for bit: each kernel against its reference on random inputs (the
awkward cases included: points, padding, overlaps, large turn rates), and whole warm-started
solves of the compiled solver against the numpy one (``RDASolver.compiled = False``) in every
variant."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from followbench.types import RobotSpec
from followbench_planners.mpc import _kernels
from followbench_planners.mpc.geometry import (
    _box_polygon_distance_numpy,
    _point_polygon_distance_numpy,
    box_polygon_distance,
    point_polygon_distance,
)
from followbench_planners.mpc.rda import (
    RDAConfig,
    RDAObstacles,
    RDAResult,
    RDASolver,
    _rollout,
    _rollout_numpy,
)

ROBOT = RobotSpec(v_min_mps=-2.0, v_max_mps=2.0)
HX, HY = 0.35, 0.275


def _polygons(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random convex polygons (n, 4, 2) in the box's frame: rotated rectangles (some axis-aligned),
    triangles (padded), points and degenerate segments, near, touching, overlapping and far."""
    out = np.empty((n, 4, 2))
    for i in range(n):
        kind = rng.integers(0, 5)
        c = rng.uniform(-1.5, 1.5, 2)
        if kind == 0 or kind == 1:  # rectangle, rotated or axis-aligned
            ax, ay = rng.uniform(0.01, 0.8, 2)
            ang = rng.uniform(0, 2 * math.pi) if kind == 0 else rng.integers(0, 4) * math.pi / 2
            base = np.array([[-ax, -ay], [ax, -ay], [ax, ay], [-ax, ay]])
            cs, sn = math.cos(ang), math.sin(ang)
            out[i] = c + base @ np.array([[cs, sn], [-sn, cs]])
        elif kind == 2:  # triangle, the last vertex repeated
            a = np.sort(rng.uniform(0, 2 * math.pi, 3))
            r = rng.uniform(0.05, 0.7)
            tri = c + r * np.stack([np.cos(a), np.sin(a)], axis=1)
            out[i, :3] = tri
            out[i, 3] = tri[-1]
        elif kind == 3:  # a point (a disk's centre)
            out[i] = c
        else:  # a segment (two vertices, each repeated)
            d = rng.uniform(-0.5, 0.5, 2)
            out[i, :2] = c
            out[i, 2:] = c + d
    # touching exactly: a square on the box's front face, a point on its corner, a point at its centre
    out[0] = np.array([[HX, -0.1], [HX + 0.2, -0.1], [HX + 0.2, 0.1], [HX, 0.1]])
    out[1] = np.array([HX, HY])
    out[2] = 0.0
    return out


def test_box_polygon_distance_is_its_numpy_definition() -> None:
    rng = np.random.default_rng(5)
    v = _polygons(rng, 4000)
    got = box_polygon_distance(v, HX, HY)
    want = _box_polygon_distance_numpy(v, HX, HY)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
    # the separated, the touching and the overlapping cases all occur
    assert (want[0] > 0).any() and (want[0] < 0).any()
    # an empty set and another box size
    assert all(a.shape[0] == 0 for a in box_polygon_distance(np.zeros((0, 4, 2)), HX, HY))
    for g, w in zip(
        box_polygon_distance(v[:300], 0.5, 0.1), _box_polygon_distance_numpy(v[:300], 0.5, 0.1), strict=True
    ):
        np.testing.assert_array_equal(g, w)


def test_point_polygon_distance_is_its_numpy_definition() -> None:
    rng = np.random.default_rng(6)
    v = _polygons(rng, 600)
    # points: random, on vertices, on edge midpoints, at the centre of a polygon
    points = [rng.uniform(-2, 2, 2) for _ in range(40)] + [v[0, 0], 0.5 * (v[0, 0] + v[0, 1]), np.zeros(2)]
    for p in points:
        np.testing.assert_array_equal(point_polygon_distance(p, v), _point_polygon_distance_numpy(p, v))
    # polygons with more (padded) edges, and none
    w = np.concatenate([v[:50], np.repeat(v[:50, -1:], 4, axis=1)], axis=1)
    np.testing.assert_array_equal(point_polygon_distance(points[0], w), _point_polygon_distance_numpy(points[0], w))
    assert point_polygon_distance(points[0], np.zeros((0, 4, 2))).shape == (0,)
    # inside (0), outside and on the boundary all occur
    d = point_polygon_distance(np.zeros(2), v)
    assert (d == 0).any() and (d > 0).any()


@pytest.mark.parametrize("model", ["exact", "euler"])
@pytest.mark.parametrize("w_scale", [1.0, 6.0])  # |w| dt / 2 up to 0.16 (the Taylor series) and beyond 0.2
def test_rollout_is_its_numpy_definition(model: str, w_scale: float) -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        state = rng.uniform([-5, -5, -4], [5, 5, 4])
        u = np.stack([rng.uniform(-2, 2, 10), w_scale * rng.uniform(-math.pi, math.pi, 10)], axis=1)
        s1, a1 = _rollout(state, u, 0.1, model)  # type: ignore[arg-type]
        s2, a2 = _rollout_numpy(state, u, 0.1, model)  # type: ignore[arg-type]
        np.testing.assert_array_equal(s1, s2)
        for f in ("s", "phi", "c", "sn", "ct", "st"):
            np.testing.assert_array_equal(getattr(a1, f), getattr(a2, f))


def test_projection_is_its_numpy_definition() -> None:
    rng = np.random.default_rng(2)
    solver = RDASolver(RDAConfig.from_robot(ROBOT))
    for _ in range(200):
        lo, hi = solver._control_bounds(*rng.uniform([-2, -3], [2, 3]))
        lo2, hi2 = lo.reshape(-1, 2), hi.reshape(-1, 2)
        u = rng.uniform([-3, -4], [3, 4], (10, 2))
        np.testing.assert_array_equal(solver._project(u, lo2, hi2), solver._project_numpy(u, lo2, hi2))


@pytest.mark.parametrize("n", [0, 1, 3, 7, 8, 9, 16, 30, 100, 128, 129, 200, 333])
def test_pairwise_sum_is_numpys_sum(n: int) -> None:
    rng = np.random.default_rng(n)
    for _ in range(20):
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)
        assert _kernels.pairwise_sum(a) == a.sum()


def _scene(rng: np.random.Generator, general: bool) -> RDAObstacles:
    """Rotated and axis-aligned boxes, moving disks, a turning path; ``general``: a pentagon too
    (whose certificate step runs the numpy code)."""
    boxes = []
    for _ in range(3):
        c = rng.uniform([0.8, -2.5], [4.0, 2.5])
        ax, ay = rng.uniform(0.1, 0.6, 2)
        ang = rng.uniform(0, math.pi) if rng.random() < 0.6 else 0.0
        cs, sn = math.cos(ang), math.sin(ang)
        boxes.append(c + np.array([[-ax, -ay], [ax, -ay], [ax, ay], [-ax, ay]]) @ np.array([[cs, sn], [-sn, cs]]))
    E = 5 if general else 4
    parts = [RDAObstacles.from_polygons(boxes, max_edges=E)]
    disks = RDAObstacles.from_disks(
        rng.uniform([0.8, -3.0], [4.0, 3.0], (3, 2)), 0.3, rng.normal(0, 0.5, (3, 2)), max_edges=E
    )
    parts.append(disks)
    if general:
        a = np.linspace(0, 2 * math.pi, 6)[:-1]
        parts.append(
            RDAObstacles.from_polygons([np.array([2.5, -0.5]) + 0.4 * np.stack([np.cos(a), np.sin(a)], 1)], max_edges=5)
        )
    obs = RDAObstacles.concat(*parts)
    steps = np.arange(1, 11)[:, None] * 0.1
    return obs.with_path(len(obs) - 1, np.concatenate([0.4 * steps, 0.2 * steps**2], axis=1))


def _equal(a: RDAResult, b: RDAResult) -> None:
    assert a.status == b.status
    for f in ("states", "controls", "safety_distances", "distances", "obstacle_index"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    for f in ("iterations", "primal_residual", "dual_residual", "cost", "qp_iterations", "ipm_problems", "slots"):
        assert getattr(a, f) == getattr(b, f) or (math.isnan(getattr(a, f)) and math.isnan(getattr(b, f))), f


VARIANTS = {
    "default": {},
    "converged": {"max_iterations": 30, "tolerance": 1e-4},
    "no_penetration_certificate": {"penetration_certificate": False},
    "euler": {"dynamics": "euler"},
    "released": {
        "dual_step": "admm",
        "dual_penalty": "one",
        "exact_penalty": 0.0,
        "warm_start": "released",
        "slot_padding": "repeat",
        "dynamics": "euler",
        "tie_first_control": False,
        "penetration_certificate": False,
    },
    "not_accelerated": {"accelerated": False},
    "pentagon": {"max_edges": 5},
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_compiled_solver_is_the_numpy_solver(variant: str) -> None:
    """Warm-started solves along a drive past moving obstacles: the compiled solver's results are
    the numpy solver's, bit for bit (every kernel and every fall-back in the loop)."""
    kw = VARIANTS[variant]
    cfg = dataclasses.replace(RDAConfig.from_robot(ROBOT), **kw)  # type: ignore[arg-type]
    fast, slow = RDASolver(cfg), RDASolver(cfg)
    slow.compiled = False
    trace_f: list[object] = []
    trace_s: list[object] = []
    fast.trace, slow.trace = trace_f, trace_s
    # MPC w/ Traj.'s extra cost: a smooth pull of the planned positions
    pull = np.array([3.0, 1.0])

    def extra(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return 0.5 * (p - pull), np.full(p.shape[0], 0.5)

    if variant == "default":
        fast.extra_cost = slow.extra_cost = extra
    rng = np.random.default_rng(sum(map(ord, variant)))
    solved = 0
    for episode in range(4):
        obs = _scene(rng, general=variant == "pentagon")
        fast.reset()
        slow.reset()
        state = np.array([0.0, 0.0, 0.0 if episode == 0 else rng.uniform(-math.pi, math.pi)])
        vel = (0.0, 0.0)
        goal = np.array([5.0, rng.uniform(-1, 1), 0.0])
        for _ in range(12):
            a = fast.solve(state, goal, obs, velocity=vel)
            b = slow.solve(state, goal, obs, velocity=vel)
            _equal(a, b)
            if not a.ok:
                break
            solved += 1
            state = a.states[1].copy()
            vel = a.first_control
    assert solved >= 12
    assert len(trace_f) == len(trace_s)
    for x, y in zip(trace_f, trace_s, strict=True):
        assert x[0] == y[0] and x[1] == y[1] and x[2] == y[2]  # type: ignore[index]
        assert tuple(float(p) for p in x[5]) == tuple(float(p) for p in y[5])  # type: ignore[index]


def test_two_smallest_is_numpys_argsort_order() -> None:
    """The corner order of the compiled QP values is numpy's argsort order, ties included (which
    are common: a certificate normal along a body axis projects two corners equally)."""
    rng = np.random.default_rng(3)
    table = _kernels.argsort4_table()
    x = rng.integers(0, 3, (5000, 4)).astype(float) * rng.choice([1.0, 0.35, -0.275], (5000, 1))
    x[:1000] = rng.standard_normal((1000, 4))
    order = np.argsort(x, axis=-1)[:, :2]
    got = np.array([_kernels.two_smallest(row, table) for row in x])
    np.testing.assert_array_equal(got, order)
    assert _kernels.two_smallest(np.array([0.0, np.nan, 1.0, 2.0]), table) == (-1, -1)


def test_corner_ties_take_the_compiled_path() -> None:
    """Heading 0 and an axis-aligned box ahead: the two front corners project equally on the
    separating direction; the compiled QP values order them as numpy does and are used (the numpy
    code is not called), the plan the numpy solver's."""
    cfg = RDAConfig.from_robot(ROBOT)
    solver = RDASolver(cfg)
    calls = []
    numpy_values = solver._qp_values_numpy

    def spy(*a: object, **k: object) -> object:
        calls.append(1)
        return numpy_values(*a, **k)  # type: ignore[arg-type]

    solver._qp_values_numpy = spy  # type: ignore[method-assign]
    box = RDAObstacles.from_polygons([np.array([[1.5, -0.5], [2.0, -0.5], [2.0, 0.5], [1.5, 0.5]])])
    res = solver.solve(np.zeros(3), np.array([4.0, 0.0, 0.0]), box)
    slow = RDASolver(cfg)
    slow.compiled = False
    _equal(res, slow.solve(np.zeros(3), np.array([4.0, 0.0, 0.0]), box))
    assert not calls


def test_warm_up_compiles_every_kernel() -> None:
    _kernels.warm_up()
    for f in (
        _kernels.box_polygon_distance,
        _kernels.point_polygon_distance,
        _kernels.rollout,
        _kernels.project,
        _kernels.pairwise_sum,
    ):
        assert f.signatures  # type: ignore[attr-defined]


_NO_COMPILE_IN_SOLVE = r"""
import dataclasses, math, sys
import numpy as np
from followbench.types import RobotSpec
from followbench_planners.mpc import _kernels
from followbench_planners.mpc.rda import RDAConfig, RDAObstacles, RDASolver

def signatures():
    return {n: tuple(getattr(_kernels, n).signatures) for n in dir(_kernels)
            if hasattr(getattr(_kernels, n), "signatures")}

variant = sys.argv[1]
kw = {"released": {"dual_step": "admm", "dual_penalty": "one", "exact_penalty": 0.0, "warm_start": "released",
                   "slot_padding": "repeat", "dynamics": "euler", "tie_first_control": False,
                   "penetration_certificate": False}}.get(variant, {})
cfg = dataclasses.replace(RDAConfig.from_robot(RobotSpec(v_min_mps=-2.0, v_max_mps=2.0)), **kw)
solver = RDASolver(cfg)
other = RDASolver(RDAConfig.from_robot(RobotSpec(v_min_mps=-2.0, v_max_mps=2.0)))  # built after: compiles nothing
before = signatures()
# the kernels the solver calls (the helpers they call are compiled into them)
main = ("box_polygon_distance", "point_polygon_distance", "rollout", "project", "qp_values", "certificate_step")
assert all(before[n] for n in main), {n: before[n] for n in main}
rng = np.random.default_rng(5)
for episode in range(3):
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    boxes = [c + rng.uniform(0.1, 0.5) * square for c in rng.uniform([0.8, -2], [4, 2], (3, 2))]
    disks = RDAObstacles.from_disks(rng.uniform([0.8, -2], [4, 2], (3, 2)), 0.3, rng.normal(0, 0.5, (3, 2)))
    obs = RDAObstacles.concat(RDAObstacles.from_polygons(boxes), disks)
    solver.reset()
    state = np.zeros(3)
    for _ in range(8):
        res = solver.solve(state, np.array([5.0, 0.0, 0.0]), obs, velocity=(0.5, 0.1))
        other.solve(state, np.array([5.0, 0.0, 0.0]), obs, velocity=(0.5, 0.1))
        if not res.ok:
            break
        state = res.states[1]
after = signatures()
assert after == before, {n: (before[n], after[n]) for n in after if after[n] != before[n]}
print("ok")
"""


@pytest.mark.parametrize("variant", ["default", "released"])
def test_building_the_solver_compiles_every_kernel_so_no_solve_compiles(variant: str) -> None:
    """A first compilation takes ~14 s, beyond plan()'s 5 s call limit: the solver's construction
    (the planner's constructor / reset(), which only the episode limit bounds) compiles every kernel
    with the signatures the solves use, so a solve in a fresh process never compiles (a fresh
    interpreter: in this one earlier tests have compiled them already)."""
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-c", _NO_COMPILE_IN_SOLVE, variant], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]
