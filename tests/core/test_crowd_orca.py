"""ORCA crowd model: agreement with RVO2 (pyrvo), limits, the robot, and a no-overlap property.

Reference: the C++ RVO2 library through pyrvo, stepped on its own (its own float32 state and
integration). Our engines are driven by a plain Euler loop with the same preferred
velocities and ``a_max = inf`` (RVO2 has no acceleration limit). Tolerance: every agent's
position within ``TOL_M`` = 1 mm of RVO2's at every step of 100 (measured: ~3 um; the rest
is float32 round-off).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from followbench.errors import ParamError, UnknownNameError
from followbench.sim.crowd import CROWD_MODELS, make_crowd_model
from followbench.sim.crowd.orca import OrcaCrowd
from followbench.types import AgentSpec

pyrvo = pytest.importorskip("pyrvo")

TOL_M = 1e-3
DT = 0.1
SAFE = 0.5
NO_CIRCLES = np.zeros((0, 3))
NO_SEGS = np.zeros((0, 2, 2))
SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def _segments(poly: np.ndarray) -> np.ndarray:
    return np.stack([poly, np.roll(poly, -1, axis=0)], axis=1)


def _pref(p: np.ndarray, goal: np.ndarray, v: float = 1.5) -> np.ndarray:
    d = goal - p
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(n > 1.0, d / np.maximum(n, 1e-12) * v, d * v)


def _agents(start: np.ndarray, goal: np.ndarray, a_max: float = math.inf) -> list[AgentSpec]:
    return [
        AgentSpec(id=i, start=tuple(s), waypoints=(tuple(g),), a_max_mps2=a_max)
        for i, (s, g) in enumerate(zip(start.tolist(), goal.tolist(), strict=True))
    ]


def _run_ours(start, goal, engine, segs=NO_SEGS, steps=100, robot=None, reacts=None, a_max=math.inf):
    m = OrcaCrowd()
    m.reset(
        _agents(start, goal, a_max),
        segs,
        NO_CIRCLES,
        {"engine": engine, "safe_dist": SAFE},
        DT,
        np.random.default_rng(0),
    )
    p = start.astype(float).copy()
    v = np.zeros_like(p)
    traj = [p.copy()]
    rob = np.zeros(5) if robot is None else np.asarray(robot, float)
    mask = np.zeros(len(p), bool) if reacts is None else reacts
    for _ in range(steps):
        v = m.step(p, v, _pref(p, goal), rob, mask)
        p = p + v * DT
        traj.append(p.copy())
    return np.array(traj)


def _run_rvo2(start, goal, loops=(), steps=100):
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(DT)
    for s in start.tolist():
        sim.add_agent(tuple(s), 10.0, 10, 5.0, 2.0, (0.3 + 0.1 + SAFE) / 2, 1.5, (0.0, 0.0))
    for loop in loops:
        sim.add_obstacle([tuple(x) for x in loop.tolist()])
    sim.process_obstacles()
    n = len(start)
    traj = [start.astype(float).copy()]
    for _ in range(steps):
        p = np.array([sim.get_agent_position(i).to_tuple() for i in range(n)])
        pref = _pref(p, goal)
        for i in range(n):
            sim.set_agent_pref_velocity(i, tuple(pref[i]))
        sim.do_step()
        traj.append(np.array([sim.get_agent_position(i).to_tuple() for i in range(n)]))
    return np.array(traj)


def _circle(n: int = 20, radius: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    a = 2 * np.pi * np.arange(n) / n
    start = np.column_stack((radius * np.cos(a), radius * np.sin(a)))
    return start, -start


CASES = {
    "circle20": (*_circle(), NO_SEGS, ()),
    "head_on": (np.array([[-5.0, 0.0], [5.0, 0.05]]), np.array([[5.0, 0.0], [-5.0, 0.05]]), NO_SEGS, ()),
    "polygon": (
        np.array([[-5.0, 0.1], [-5.0, 1.5], [-6.0, -1.0], [5.0, 0.0]]),
        np.array([[5.0, 0.0], [5.0, 1.0], [5.0, -1.5], [-5.0, 0.2]]),
        _segments(SQUARE),
        (SQUARE,),
    ),
    # clockwise input polygon: reconstructed as counter-clockwise
    "polygon_cw": (
        np.array([[-5.0, 0.3], [5.0, -0.2]]),
        np.array([[5.0, 0.3], [-5.0, -0.2]]),
        _segments(SQUARE[::-1].copy()),
        (SQUARE,),
    ),
}


@pytest.mark.parametrize("engine", ["numpy", "rvo2"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_matches_rvo2(case: str, engine: str) -> None:
    start, goal, segs, loops = CASES[case]
    ours = _run_ours(start, goal, engine, segs)
    ref = _run_rvo2(start, goal, loops)
    err = np.linalg.norm(ours - ref, axis=2).max()
    assert err < TOL_M, f"{case}/{engine}: max deviation {err:.2e} m"
    # and the scenario is not trivial: agents actually deviate from the straight line
    straight = start[None] + np.cumsum(
        np.concatenate([np.zeros((1, *start.shape)), np.repeat(_pref(start, goal)[None], 100, 0) * DT]), 0
    )
    assert np.linalg.norm(ref - straight, axis=2).max() > 0.05


def test_polygon_not_penetrated() -> None:
    start, goal, segs, _ = CASES["polygon"]
    traj = _run_ours(start, goal, "numpy", segs, steps=150)
    # distance from every centre to the square (outside: positive)
    q = np.abs(traj) - 1.0
    outside = np.hypot(np.maximum(q[..., 0], 0), np.maximum(q[..., 1], 0)) + np.minimum(q.max(axis=2), 0)
    assert outside.min() >= 0.3 - 0.01


def test_limits_respected() -> None:
    rng = np.random.default_rng(3)
    start = rng.uniform(0, 6, (12, 2))
    goal = rng.uniform(0, 6, (12, 2))
    agents = _agents(start, goal, a_max=1.0)
    for engine in ("numpy", "rvo2"):
        m = OrcaCrowd()
        m.reset(agents, NO_SEGS, NO_CIRCLES, {"engine": engine}, DT, rng)
        p, v = start.copy(), rng.normal(size=start.shape) * 0.3
        for _ in range(30):
            nv = m.step(p, v, _pref(p, goal) * 3.0, np.zeros(5), np.zeros(12, bool))
            assert np.all(np.linalg.norm(nv, axis=1) <= 1.5 + 1e-9)
            assert np.all(np.linalg.norm(nv - v, axis=1) <= 1.0 * DT + 1e-9)
            v = nv
            p = p + v * DT


def test_robot_avoided_by_humans_not_by_target() -> None:
    """A robot driving head-on into two agents: the one that reacts moves aside, the one
    that does not (the target) walks straight; both engines agree."""
    start = np.array([[0.0, 0.0], [0.0, 3.0]])
    goal = np.array([[10.0, 0.0], [10.0, 3.0]])
    reacts = np.array([True, False])
    out = {}
    for engine in ("numpy", "rvo2"):
        m = OrcaCrowd()
        m.reset(_agents(start, goal), NO_SEGS, NO_CIRCLES, {"engine": engine}, DT, np.random.default_rng(0))
        p, v = start.copy(), np.zeros((2, 2))
        traj = []
        for k in range(60):
            rob = np.array([8.0 - 1.0 * k * DT, 0.1, -1.0, 0.0, 0.445])
            v = m.step(p, v, _pref(p, goal), rob, reacts)
            p = p + v * DT
            traj.append(p.copy())
            # the reacting agent keeps clear of the robot's disk
            assert np.hypot(*(p[0] - rob[:2])) > 0.3 + 0.445 - 0.01
        out[engine] = np.array(traj)
    for traj in out.values():
        assert np.abs(traj[:, 1, 1] - 3.0).max() < 1e-9  # the target ignores the robot
        assert np.abs(traj[:, 0, 1]).max() > 0.3  # the human stepped aside
    assert np.abs(out["numpy"] - out["rvo2"]).max() < 1e-3


@pytest.mark.parametrize("engine", ["numpy", "rvo2"])
def test_released_robot_rule_keeps_the_forks_distance_from_a_standing_robot(engine: str) -> None:
    """A person walking past a standing robot 0.2 m off its centre line keeps, at the closest,
    the combined radius of the robot line: ours orca_radius + safe_dist/2 + R = 0.45 + 0.25 +
    0.445 = 1.145 m; the fork's (``robot_rule=released``) r + 0.1 + safe_dist = 0.9 m, the robot's
    radius ignored (and half the responsibility, which against a robot that stands still ends at
    the same distance)."""
    closest = {}
    for rule in ("full", "released"):
        m = OrcaCrowd()
        params = {"safe_dist": SAFE, "robot_rule": rule, "engine": engine}
        m.reset(
            _agents(np.array([[0.0, 0.2]]), np.array([[6.0, 0.2]])),
            NO_SEGS,
            NO_CIRCLES,
            params,
            DT,
            np.random.default_rng(0),
        )
        p, v, robot = np.array([[0.0, 0.2]]), np.zeros((1, 2)), np.array([3.0, 0.0, 0.0, 0.0, 0.445])
        d = []
        for _ in range(80):
            v = m.step(p, v, np.array([[1.5, 0.0]]), robot, np.array([True]))
            p = p + v * DT
            d.append(float(np.hypot(*(p[0] - robot[:2]))))
        closest[rule] = min(d)
        assert p[0, 0] > 6.0  # walked past
    assert closest["full"] == pytest.approx(0.45 + 0.25 + 0.445, abs=0.01)
    assert closest["released"] == pytest.approx(0.3 + 0.1 + SAFE, abs=0.01)


def test_released_robot_rule_halves_the_avoidance_of_a_robot_driving_at_a_person() -> None:
    """Head-on: a robot driving at 1 m/s at a person standing still. With the full rule the person
    alone removes the whole predicted violation of its larger disk; with the fork's (half the
    responsibility, 0.9 m) it steps aside more slowly."""
    side = {}
    for rule in ("full", "released"):
        m = OrcaCrowd()
        m.reset(
            _agents(np.array([[0.0, 0.0]]), np.array([[0.0, 0.0]])),
            NO_SEGS,
            NO_CIRCLES,
            {"robot_rule": rule, "engine": "numpy"},
            DT,
            np.random.default_rng(0),
        )
        robot = np.array([3.0, 0.05, -1.0, 0.0, 0.445])
        v = m.step(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), robot, np.array([True]))
        side[rule] = float(np.hypot(*v[0]))
    assert side["full"] > 0.0
    assert side["released"] < side["full"]


def test_no_robot_when_radius_zero() -> None:
    start = np.array([[0.0, 0.0]])
    goal = np.array([[5.0, 0.0]])
    a = _run_ours(start, goal, "numpy", robot=[2.0, 0.0, 0.0, 0.0, 0.0], reacts=np.array([True]), steps=20)
    b = _run_ours(start, goal, "numpy", steps=20)
    assert np.array_equal(a, b)


def test_registry_and_errors() -> None:
    assert set(CROWD_MODELS) == {"orca", "sfm", "cv"}
    for name in CROWD_MODELS:
        assert make_crowd_model(name).name == name
    with pytest.raises(UnknownNameError, match="known: cv, orca, sfm"):
        make_crowd_model("rvo")
    m = OrcaCrowd()
    with pytest.raises(ParamError, match="safe_dst"):
        m.reset(
            [AgentSpec(id=0, start=(0, 0), waypoints=())],
            NO_SEGS,
            NO_CIRCLES,
            {"safe_dst": 0.4},
            DT,
            np.random.default_rng(0),
        )
    with pytest.raises(ParamError, match="engine"):
        m.reset(
            [AgentSpec(id=0, start=(0, 0), waypoints=(), overrides=(("engine", "numpy"),))],
            NO_SEGS,
            NO_CIRCLES,
            {},
            DT,
            np.random.default_rng(0),
        )


def test_per_agent_safe_dist_override() -> None:
    """Two agents passing head-on keep a larger gap when one asks for a larger safe_dist."""
    start = np.array([[-5.0, 0.0], [5.0, 0.01]])
    goal = -start

    def min_gap(override: float) -> float:
        ags = [
            AgentSpec(id=0, start=(-5, 0), waypoints=((5, 0),), overrides=(("safe_dist", override),)),
            AgentSpec(id=1, start=(5, 0.01), waypoints=((-5, 0.01),)),
        ]
        m = OrcaCrowd()
        m.reset(ags, NO_SEGS, NO_CIRCLES, {"engine": "numpy"}, DT, np.random.default_rng(0))
        p, v, gaps = start.copy(), np.zeros((2, 2)), []
        for _ in range(100):
            v = m.step(p, v, _pref(p, goal), np.zeros(5), np.zeros(2, bool))
            p = p + v * DT
            gaps.append(np.hypot(*(p[0] - p[1])))
        return min(gaps)

    assert min_gap(1.5) > min_gap(0.5) + 0.3


def _overlap_run(seed: int, n: int, steps: int, engine: str) -> float:
    rng = np.random.default_rng(seed)
    # non-overlapping random starts in a 8 x 8 m square (rejection sampling)
    pts: list[np.ndarray] = []
    while len(pts) < n:
        c = rng.uniform(0, 8, 2)
        if all(np.hypot(*(c - q)) > 0.65 for q in pts):
            pts.append(c)
    start = np.array(pts)
    goal = rng.uniform(0, 8, (n, 2))
    m = OrcaCrowd()
    m.reset(
        _agents(start, goal, a_max=1.0),
        _segments(SQUARE * 0.5 + 4.0) if seed % 2 else NO_SEGS,
        NO_CIRCLES,
        {"engine": engine},
        DT,
        rng,
    )
    p, v = start.copy(), np.zeros_like(start)
    worst = math.inf
    iu = np.triu_indices(n, 1)
    for k in range(steps):
        if k % 200 == 199:  # new goals keep the crowd moving
            goal = rng.uniform(0, 8, (n, 2))
        v = m.step(p, v, _pref(p, goal), np.zeros(5), np.zeros(n, bool))
        p = p + v * DT
        d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))[iu]
        worst = min(worst, float((d - 0.6).min()))
    return worst


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 10))
def test_no_overlap_property(seed: int, n: int) -> None:
    assert _overlap_run(seed, n, 250, "numpy") > -0.01


@pytest.mark.slow
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 20))
def test_no_overlap_property_long(seed: int, n: int) -> None:
    assert _overlap_run(seed, n, 1000, "numpy") > -0.01
    assert _overlap_run(seed, n, 1000, "rvo2") > -0.01


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 12), n_obst=st.integers(0, 3))
def test_scalar_and_vector_lp_agree(seed: int, k: int, n_obst: int) -> None:
    """The scalar LP (rvo2 engine's robot fix-up) and the lockstep LP give the same
    velocity, feasible (LP2) and infeasible (LP3) cases alike."""
    from followbench.sim.crowd.orca import solve_orca_lp, solve_orca_lp_scalar

    rng = np.random.default_rng(seed)
    n_obst = min(n_obst, k)
    pts = rng.uniform(-1.5, 1.5, (k, 2))
    ang = rng.uniform(0, 2 * np.pi, k)
    dirs = np.column_stack((np.cos(ang), np.sin(ang)))
    pref = rng.uniform(-2, 2, 2)
    lines = [(*pts[i], *dirs[i]) for i in range(k)]
    sx, sy = solve_orca_lp_scalar(lines, n_obst, 1.5, (float(pref[0]), float(pref[1])))
    v = solve_orca_lp(
        pts[None, :, 0],
        pts[None, :, 1],
        dirs[None, :, 0],
        dirs[None, :, 1],
        np.ones((1, k), bool),
        n_obst,
        np.array([1.5]),
        pref[None],
    )
    np.testing.assert_allclose(v[0], [sx, sy], atol=1e-9)


def test_rvo2_engine_sets_only_changed_velocities() -> None:
    """The rvo2 engine sets again only the velocities that differ (bit for bit) from what
    RVO2 kept after its last step; the results equal an engine that sets every velocity at
    every step (limits and the robot line make the two differ on many agents)."""
    from followbench.sim.crowd.orca import _Rvo2Engine

    rng = np.random.default_rng(3)
    n = 24
    agents = [
        AgentSpec(id=i, start=(float(x), float(y)), waypoints=()) for i, (x, y) in enumerate(rng.uniform(-6, 6, (n, 2)))
    ]
    a, b = OrcaCrowd(), OrcaCrowd()
    segs = _segments(SQUARE * 0.5)
    for m in (a, b):
        m.reset(agents, segs, NO_CIRCLES, {}, DT, np.random.default_rng(0))
    eng_b = b._engine
    assert isinstance(eng_b, _Rvo2Engine)
    pos = np.array([ag.start for ag in agents])
    vel = np.zeros((n, 2))
    goal = -pos
    reacts = np.ones(n, dtype=bool)
    for k in range(80):
        pref = _pref(pos, goal)
        robot = np.array([0.2 * k - 8.0, 0.3, 2.0, 0.0, 0.45])
        eng_b._last_bits = None  # b: set every velocity
        va = a.step(pos, vel, pref, robot, reacts)
        vb = b.step(pos, vel, pref, robot, reacts)
        assert va.tobytes() == vb.tobytes()
        vel = va
        pos = pos + vel * DT
