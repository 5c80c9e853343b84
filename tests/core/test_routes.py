"""Occupancy grid, A* and sub-goal routes on hand-built worlds."""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from followbench.errors import WorldSpecError
from followbench.sim import routes
from followbench.sim.routes import Grid, Routes, astar, build_grid, resample
from followbench.types import AgentSpec, CircleObstacle, PolygonObstacle, RobotState, WorldSpec


def _world(obstacles=(), bounds=(0.0, 0.0, 20.0, 10.0), inflation=0.5, res=0.1) -> WorldSpec:
    return WorldSpec(
        bounds=bounds,
        obstacles=tuple(obstacles),
        robot_start=RobotState(x=1, y=1, theta=0),
        target=AgentSpec(id=0, start=(1, 1), waypoints=((2, 2),)),
        humans=(),
        grid_resolution_m=res,
        route_inflation_m=inflation,
    )


def _box(x0, y0, x1, y1) -> PolygonObstacle:
    return PolygonObstacle(vertices=((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


def _length(path: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


def test_rasterise_box_and_circle() -> None:
    g = build_grid(_world([_box(2.0, 2.0, 3.0, 3.0), CircleObstacle(center=(10.05, 5.05), radius=0.3)], inflation=0.0))
    assert g.shape == (100, 200)
    # a grid-aligned 1 x 1 m box covers exactly 10 x 10 cells (edges touching a cell do not count)
    assert g.occupied[20:30, 20:30].all() and g.occupied[:, :60].sum() == 100
    # a disk of radius 0.3 centred in cell (50, 100): cells whose square overlaps the disk
    rows, cols = np.nonzero(g.occupied[:, 60:])
    xs, ys = 6.0 + cols * 0.1, rows * 0.1
    dx = np.maximum(np.maximum(xs - 10.05, 10.05 - (xs + 0.1)), 0)
    dy = np.maximum(np.maximum(ys - 5.05, 5.05 - (ys + 0.1)), 0)
    assert np.all(dx**2 + dy**2 < 0.09)
    # and every cell that overlaps the disk is occupied (exhaustive over the right half)
    rr, cc = np.mgrid[0:100, 0:140]
    x0, y0 = 6.0 + cc * 0.1, rr * 0.1
    ex = np.maximum(np.maximum(x0 - 10.05, 10.05 - (x0 + 0.1)), 0)
    ey = np.maximum(np.maximum(y0 - 5.05, 5.05 - (y0 + 0.1)), 0)
    assert len(rows) == int(np.sum(ex**2 + ey**2 < 0.09 - 1e-9))
    assert g.is_free((2.5, 3.5)) and not g.is_free((2.5, 2.5)) and not g.is_free((-1.0, 1.0))


def test_inflation_is_a_disk() -> None:
    g = build_grid(_world([_box(10.0, 5.0, 10.1, 5.1)], inflation=1.0))
    c = g.world_to_cell(np.array([10.05, 5.05]))
    rr, cc = np.nonzero(g.inflated)
    d = np.hypot(rr - c[0], cc - c[1]) * 0.1
    assert d.max() <= 1.0 + 1e-9
    assert len(rr) == int(np.sum(np.hypot(*np.mgrid[-12:13, -12:13]) * 0.1 <= 1.0 + 1e-9))


def test_astar_straight_line() -> None:
    g = build_grid(_world())
    path = astar(g, (1.05, 5.05), (15.05, 5.05))
    assert np.allclose(path[:, 1], 5.05)
    assert _length(path) == pytest.approx(14.0)
    diag = astar(g, (1.05, 1.05), (6.05, 6.05))
    assert _length(diag) == pytest.approx(5 * math.sqrt(2.0))


def test_astar_around_wall_no_corner_cutting() -> None:
    g = build_grid(_world([_box(9.0, 0.0, 10.0, 7.0)], inflation=0.5))
    path = astar(g, (2.0, 2.0), (18.0, 2.0))
    assert all(g.is_free(p) for p in path[1:-1])
    # the route passes above the inflated wall (y >= 7.5)
    assert path[:, 1].max() >= 7.5
    # optimal octile length between the snapped cell centres (hand computed: around the corners)
    cells = g.world_to_cell(path[1:-1])
    steps = np.diff(cells, axis=0)
    assert np.all(np.abs(steps).max(axis=1) == 1)
    for (r, c), (dr, dc) in zip(cells[:-1], steps, strict=False):
        if dr and dc:  # a diagonal step never cuts an inflated corner
            assert not g.inflated[r + dr, c] and not g.inflated[r, c + dc]
    straight = 16.0
    assert straight < _length(path) < 2 * 5.5 + 16.0


def test_astar_no_route_names_points() -> None:
    g = build_grid(_world([_box(9.0, -1.0, 10.0, 11.0)], inflation=0.3))
    with pytest.raises(WorldSpecError, match=r"no route from \(2\.00, 2\.00\) to \(18\.00, 2\.00\)"):
        astar(g, (2.0, 2.0), (18.0, 2.0))


def test_astar_snaps_blocked_endpoints() -> None:
    g = build_grid(_world([_box(4.0, 4.0, 6.0, 6.0)], inflation=0.5))
    path = astar(g, (1.0, 1.0), (5.0, 5.0))  # goal inside the obstacle
    assert np.allclose(path[-1], (5.0, 5.0))
    assert g.is_free(path[-2]) and np.hypot(*(path[-2] - (5.0, 5.0))) < 1.7


def test_resample_spacing() -> None:
    line = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.2]])
    pts = resample(line, 1.0)
    gaps = np.linalg.norm(np.diff(np.vstack((line[:1], pts)), axis=0), axis=1)
    assert np.allclose(pts[-1], line[-1])
    assert len(pts) == 7 and np.all((gaps > 0.9) & (gaps < 1.1))


def _walk(routes: Routes, start: np.ndarray, steps: int, dt: float = 0.1) -> list[np.ndarray]:
    p = start.astype(float).copy()
    out = []
    for k in range(steps):
        v = routes.preferred_velocities(p, k * dt)
        p = p + v * dt
        out.append(p.copy())
    return out


def test_subgoals_about_one_metre_and_final_is_waypoint() -> None:
    g = build_grid(_world([_box(9.0, 0.0, 10.0, 7.0)]))
    a = AgentSpec(id=0, start=(2.0, 2.0), waypoints=((18.0, 2.0),))
    r = Routes([a], g, np.random.default_rng(0))
    sub = r._goals[0, : r._len[0]]
    gaps = np.linalg.norm(np.diff(np.vstack(([a.start], sub)), axis=0), axis=1)
    assert np.allclose(sub[-1], (18.0, 2.0))
    assert 0.8 < gaps.mean() <= 1.05 and gaps.max() < 1.5
    assert np.allclose(r.paths[0][0], a.start) and np.allclose(r.paths[0][-1], (18.0, 2.0))


@pytest.mark.parametrize("after", ["stop", "loop", "reverse", "new_goal"])
def test_after_last(after: str) -> None:
    g = build_grid(_world())
    a = AgentSpec(id=0, start=(2.0, 5.0), waypoints=((6.0, 5.0),), after_last=after)
    r = Routes([a], g, np.random.default_rng(1))
    traj = np.array(_walk(r, np.array([a.start]), 150))[:, 0]
    assert r.done[0]
    first = int(np.argmax(np.hypot(*(traj - (6.0, 5.0)).T) <= 0.1))
    later = traj[first + 30 :]
    if after == "stop":
        assert np.allclose(later, traj[first])
        assert np.hypot(*(traj[-1] - (6.0, 5.0))) <= 0.1
    elif after in ("loop", "reverse"):  # back to the start, then out again
        back = int(np.argmax(np.hypot(*(traj - (2.0, 5.0)).T) <= 0.15))
        assert back > first and traj[-1, 0] > 2.5
    else:
        assert np.hypot(*(later - traj[first]).T).max() > 1.0


def test_start_delay_and_slowdown() -> None:
    g = build_grid(_world())
    a = AgentSpec(id=0, start=(2.0, 5.0), waypoints=((10.0, 5.0),), start_delay_s=1.0, v_pref_mps=1.2)
    r = Routes([a], g, np.random.default_rng(0))
    assert np.allclose(r.preferred_velocities(np.array([[2.0, 5.0]]), 0.5), 0.0)
    v = r.preferred_velocities(np.array([[2.0, 5.0]]), 1.0)
    assert np.linalg.norm(v) == pytest.approx(1.2)
    for x in np.arange(2.0, 9.5, 0.1):  # walk up to 0.5 m before the final goal
        v = r.preferred_velocities(np.array([[x, 5.0]]), 2.0)
    v = r.preferred_velocities(np.array([[9.5, 5.0]]), 2.0)
    assert np.linalg.norm(v) == pytest.approx(0.6, abs=1e-6)


def test_straight_walkers_without_planning() -> None:
    g = build_grid(_world([_box(5.0, 4.0, 6.0, 6.0)]))
    a = AgentSpec(id=0, start=(2.0, 5.0), waypoints=((4.0, 8.0), (8.0, 8.0)), plan_path=False)
    r = Routes([a], g, np.random.default_rng(0))
    v = r.preferred_velocities(np.array([[2.0, 5.0]]), 0.0)
    assert np.allclose(v / np.linalg.norm(v), np.array([2.0, 3.0]) / math.hypot(2.0, 3.0))
    traj = _walk(r, np.array([a.start]), 100)
    assert r.done[0] and np.hypot(*(traj[-1][0] - (8.0, 8.0))) <= 0.1


def test_many_agents_vectorised() -> None:
    g = build_grid(_world([_box(9.0, 0.0, 10.0, 7.0)]))
    rng = np.random.default_rng(0)
    agents = [
        AgentSpec(id=i, start=(1.0 + 0.3 * i, 1.0), waypoints=((18.0, 1.0 + 0.2 * i),), after_last="loop")
        for i in range(20)
    ]
    r = Routes(agents, g, rng)
    p = np.array([a.start for a in agents])
    v = r.preferred_velocities(p, 0.0)
    assert v.shape == (20, 2) and np.allclose(np.linalg.norm(v, axis=1), 1.5)


# --------------------------------------------------------------------------- search vs a reference

_STEPS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]


def _grid(inflated: np.ndarray) -> Grid:
    inflated = np.ascontiguousarray(inflated, dtype=bool)
    return Grid(origin=(0.0, 0.0), resolution=0.1, shape=inflated.shape, occupied=inflated, inflated=inflated)


def _ref_dijkstra(blocked: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> float:
    """Textbook Dijkstra on (row, col) cells: 8 moves, a diagonal one only when both
    orthogonal neighbours are free; inf when unreachable."""
    ny, nx = blocked.shape
    free = lambda r, c: 0 <= r < ny and 0 <= c < nx and not blocked[r, c]  # noqa: E731
    dist = {s: 0.0}
    heap = [(0.0, s)]
    done = set()
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if (r, c) in done:
            continue
        if (r, c) == g:
            return d
        done.add((r, c))
        for dr, dc in _STEPS:
            if not free(r + dr, c + dc) or (dr and dc and not (free(r + dr, c) and free(r, c + dc))):
                continue
            nd = d + (math.sqrt(2.0) if dr and dc else 1.0)
            if nd < dist.get((r + dr, c + dc), math.inf):
                dist[(r + dr, c + dc)] = nd
                heapq.heappush(heap, (nd, (r + dr, c + dc)))
    return math.inf


def _check_path(grid: Grid, path: list[int], s: tuple[int, int], g: tuple[int, int]) -> float:
    """Asserts a legal route from s to g (free cells, 8-neighbour steps, no corner cut); its cost."""
    nx = grid.shape[1]
    cells = [divmod(p, nx) for p in path]
    assert cells[0] == tuple(s) and cells[-1] == tuple(g)
    cost = 0.0
    for (r, c), (r2, c2) in itertools.pairwise(cells):
        dr, dc = r2 - r, c2 - c
        assert max(abs(dr), abs(dc)) == 1
        assert not grid.inflated[r2, c2]
        if dr and dc:
            assert not grid.inflated[r + dr, c] and not grid.inflated[r, c + dc], "corner cut"
        cost += math.sqrt(2.0) if dr and dc else 1.0
    assert all(not grid.inflated[r, c] for r, c in cells)
    return cost


def _with_budget(grid: Grid, s: tuple[int, int], g: tuple[int, int], budget: int) -> list[int] | None:
    got = routes._astar_search(grid, s, g, budget)
    return routes._dijkstra_search(grid, s, g) if got is routes._OVER_BUDGET else got


@st.composite
def _grid_and_ends(draw):
    ny = draw(st.integers(2, 24))
    nx = draw(st.integers(2, 24))
    density = draw(st.sampled_from([0.0, 0.1, 0.25, 0.4]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    blocked = rng.random((ny, nx)) < density
    if draw(st.booleans()):  # a wall with a gap somewhere, the case A* is slow on
        r = int(rng.integers(ny))
        blocked[r, :] = True
        blocked[r, int(rng.integers(nx))] = rng.random() < 0.3
    free = np.argwhere(~blocked)
    if len(free) == 0:
        blocked[0, 0] = False
        free = np.argwhere(~blocked)
    i, j = draw(st.integers(0, len(free) - 1)), draw(st.integers(0, len(free) - 1))
    return blocked, tuple(int(v) for v in free[i]), tuple(int(v) for v in free[j])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_grid_and_ends())
def test_search_is_optimal_legal_and_deterministic(case) -> None:
    blocked, s, g = case
    ref = _ref_dijkstra(blocked, s, g)
    grid = _grid(blocked)
    searches = {
        "route": lambda gr: routes._route_search(gr, s, g),
        "astar": lambda gr: routes._astar_search(gr, s, g),
        "dijkstra": lambda gr: routes._dijkstra_search(gr, s, g),
        # a budget of one expansion: the A* phase gives up, scipy's Dijkstra finishes
        "fallback": lambda gr: _with_budget(gr, s, g, 1),
    }
    for name, search in searches.items():
        path = search(grid)
        if math.isinf(ref):
            assert path is None, name
            continue
        assert path is not None, name
        assert _check_path(grid, path, s, g) == pytest.approx(ref, rel=1e-9, abs=1e-12), name
        assert search(_grid(blocked.copy())) == path, f"{name}: not deterministic"


def _wall_grid() -> Grid:
    world = WorldSpec(
        bounds=(0.0, 0.0, 40.0, 40.0),
        obstacles=(PolygonObstacle(vertices=((5.0, 19.8), (35.0, 19.8), (35.0, 20.2), (5.0, 20.2))),),
        robot_start=RobotState(x=1, y=1, theta=0),
        target=AgentSpec(id=0, start=(1, 1), waypoints=((2, 2),)),
        humans=(),
    )
    return build_grid(world)


def test_hard_query_falls_back_to_dijkstra_with_the_same_cost(monkeypatch: pytest.MonkeyPatch) -> None:
    grid = _wall_grid()
    s, g = (100, 200), (300, 200)
    calls = []
    inner = routes._dijkstra_search
    monkeypatch.setattr(routes, "_dijkstra_search", lambda *a: calls.append(a) or inner(*a))
    path = routes._route_search(grid, s, g)
    assert calls, "the wall case should exceed the A* budget"
    astar_only = routes._astar_search(grid, s, g)  # no budget
    assert _check_path(grid, path, s, g) == pytest.approx(_check_path(grid, astar_only, s, g), rel=1e-12)
    assert routes._route_search(_wall_grid(), s, g) == path  # deterministic, also on a new grid


def test_easy_query_stays_in_astar(monkeypatch: pytest.MonkeyPatch) -> None:
    grid = _wall_grid()
    monkeypatch.setattr(routes, "_dijkstra_search", lambda *a: pytest.fail("no fallback expected"))
    path = routes._route_search(grid, (100, 50), (120, 300))
    assert path is not None and grid._graph is None  # no graph built


def test_unreachable_goal_is_none_without_search(monkeypatch: pytest.MonkeyPatch) -> None:
    blocked = np.zeros((30, 30), dtype=bool)
    blocked[:, 15] = True
    grid = _grid(blocked)
    monkeypatch.setattr(routes, "_astar_search", lambda *a: pytest.fail("no search expected"))
    assert routes._route_search(grid, (3, 3), (3, 25)) is None


def test_route_cache_returns_the_same_route() -> None:
    grid = _wall_grid()
    routes._ROUTE_CACHE.clear()
    first = astar(grid, (20.0, 10.0), (20.0, 30.0))
    assert len(routes._ROUTE_CACHE) == 1
    again = astar(grid, (20.0, 10.0), (20.0, 30.0))
    assert np.array_equal(first, again) and len(routes._ROUTE_CACHE) == 1
    routes._ROUTE_CACHE.clear()
    assert np.array_equal(astar(grid, (20.0, 10.0), (20.0, 30.0)), first)


def test_preferred_velocity_formula_stop_slowdown_and_halt() -> None:
    """Bit-level check of the per-step formula: ``(goal - p) / |goal - p| * speed`` with the
    slow-down ``v_pref * min(1, d / 1 m)`` of a stopping agent on its last leg (also when
    another stopping agent is already halted at its goal, and only then), 0 for a halted agent
    and for one within 1e-9 m of its sub-goal."""
    g = build_grid(_world())
    walker = AgentSpec(id=0, start=(2.0, 5.0), waypoints=((10.0, 5.0),), plan_path=False, v_pref_mps=1.2)
    parked = AgentSpec(id=1, start=(2.0, 2.0), waypoints=((3.0, 2.0),), plan_path=False)
    far = AgentSpec(id=2, start=(2.0, 8.0), waypoints=((15.0, 8.0),), plan_path=False, after_last="reverse")
    r = Routes([walker, parked, far], g, np.random.default_rng(0))
    r.preferred_velocities(np.array([[2.0, 5.0], [3.0, 2.0], [2.0, 8.0]]), 0.0)  # parked reaches its goal
    assert r.done[1]
    for p, want_slow in (((9.3, 5.1), True), ((6.0, 5.2), False)):
        pos = np.array([p, [3.0, 2.0], [4.0, 8.3]])
        v = r.preferred_velocities(pos, 1.0)
        assert np.array_equal(v[1], [0.0, 0.0])  # halted
        d = np.array([10.0, 5.0]) - pos[0]
        dist = np.hypot(d[0], d[1])
        speed = 1.2 * min(1.0, dist / 1.0) if want_slow else 1.2
        assert v[0].tobytes() == np.array([d[0] / dist * speed, d[1] / dist * speed]).tobytes()
        d2 = np.array([15.0, 8.0]) - pos[2]
        dist2 = np.hypot(d2[0], d2[1])
        assert v[2].tobytes() == np.array([d2[0] / dist2 * far.v_pref_mps, d2[1] / dist2 * far.v_pref_mps]).tobytes()
    # exactly on an intermediate point of a reverse route is "reached"; a stopping agent
    # standing within 1e-9 m of a goal it has not reached yet gets exactly 0
    lone = AgentSpec(id=0, start=(2.0, 5.0), waypoints=((10.0, 5.0),), plan_path=False, goal_threshold_m=0.0)
    r2 = Routes([lone], g, np.random.default_rng(0))
    v = r2.preferred_velocities(np.array([[10.0 - 1e-12, 5.0]]), 0.0)
    assert np.array_equal(v, np.zeros((1, 2)))
