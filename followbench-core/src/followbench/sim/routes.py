"""People's routes: an inflated occupancy grid, 8-connected A*, and sub-goal following.

* :func:`build_grid` rasterises the world's polygons and circles at
  ``world.grid_resolution_m`` over ``world.bounds`` (a cell is occupied when the obstacle
  overlaps the cell's interior) and inflates them by ``world.route_inflation_m`` with a
  disk (Euclidean distance transform): a cell is inflated when its centre lies within
  that distance of an occupied cell's centre.
* :func:`astar` finds a shortest 8-connected route; a diagonal step needs both orthogonal
  cells free (no corner cutting). A textbook A* (octile heuristic, consistent, so optimal)
  in pure Python settles most queries; one that needs more than a small expansion budget
  (a detour around a long wall) is finished by scipy's compiled Dijkstra on the same
  moves (:func:`_route_search`). Results are cached per (grid content, start, goal).
* :class:`Routes` turns each agent's waypoints into ~1 m sub-goals along its A* route and
  gives the preferred velocities each step, vectorised over agents.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from followbench.errors import WorldSpecError
from followbench.sim.world import count_nonzero
from followbench.types import AgentSpec, BoolArray, CircleObstacle, FloatArray, IntArray, PolygonObstacle, WorldSpec

_SQRT2 = math.sqrt(2.0)
#: Distance to the final goal (m) inside which a stopping agent slows down linearly.
SLOW_RADIUS_M = 1.0


# --------------------------------------------------------------------------- grid


@dataclass(frozen=True, slots=True)
class Grid:
    """An occupancy grid. Cell ``(row, col)`` covers ``x in origin_x + [col, col+1) * res``,
    ``y in origin_y + [row, row+1) * res``; ``occupied`` and ``inflated`` are (ny, nx)."""

    origin: tuple[float, float]
    resolution: float
    shape: tuple[int, int]
    occupied: BoolArray
    inflated: BoolArray
    _labels: IntArray = field(repr=False, compare=False, default_factory=lambda: np.zeros((0, 0), np.int64))
    _moves: list[tuple[bytes, int, float]] | None = field(repr=False, compare=False, default=None)
    _table: tuple[bytes, list[tuple[tuple[int, float], ...]]] | None = field(repr=False, compare=False, default=None)
    _key: bytes | None = field(repr=False, compare=False, default=None)
    _graph: object | None = field(repr=False, compare=False, default=None)

    def world_to_cell(self, xy: FloatArray) -> IntArray:
        """Cells ``(row, col)`` containing world points ``xy`` (2,) or (K, 2); may lie outside."""
        p = np.asarray(xy, dtype=float)
        col = np.floor((p[..., 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((p[..., 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return np.stack((row, col), axis=-1)

    def cell_to_world(self, rc: IntArray) -> FloatArray:
        """Centres (x, y) of cells ``(row, col)``, (2,) or (K, 2)."""
        c = np.asarray(rc)
        x = self.origin[0] + (c[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (c[..., 0] + 0.5) * self.resolution
        return np.stack((x, y), axis=-1)

    def in_bounds(self, rc: IntArray) -> BoolArray:
        c = np.asarray(rc)
        return (c[..., 0] >= 0) & (c[..., 0] < self.shape[0]) & (c[..., 1] >= 0) & (c[..., 1] < self.shape[1])

    def is_free(self, xy: FloatArray) -> BoolArray | bool:
        """Whether world points lie in free (not inflated) cells; outside the grid is not free."""
        rc = self.world_to_cell(xy)
        inside = self.in_bounds(rc)
        r = np.clip(rc[..., 0], 0, self.shape[0] - 1)
        c = np.clip(rc[..., 1], 0, self.shape[1] - 1)
        out = inside & ~self.inflated[r, c]
        return bool(out) if np.ndim(out) == 0 else out

    def nearest_free_cell(self, rc: tuple[int, int]) -> tuple[int, int] | None:
        """The free cell nearest (Euclidean, in cells) to ``rc`` (clipped into the grid)."""
        r = min(max(int(rc[0]), 0), self.shape[0] - 1)
        c = min(max(int(rc[1]), 0), self.shape[1] - 1)
        if not self.inflated[r, c]:
            return r, c
        free = np.argwhere(~self.inflated)
        if free.size == 0:
            return None
        d = (free[:, 0] - r) ** 2 + (free[:, 1] - c) ** 2
        k = int(np.argmin(d))
        return int(free[k, 0]), int(free[k, 1])

    def move_masks(self) -> list[tuple[bytes, int, float]]:
        """For each of the 8 A* moves: a flat byte mask of the cells it may start from
        (target free and inside, no corner cutting), the flat index offset and the cost in
        cells. Computed once per grid."""
        if self._moves is None:
            masks = _allowed_moves(~self.inflated)
            nx = self.shape[1]
            object.__setattr__(
                self, "_moves", [(m, dr * nx + dc, c) for m, (dr, dc, c) in zip(masks, _MOVES, strict=True)]
            )
        assert self._moves is not None
        return self._moves

    def move_table(self) -> tuple[bytes, list[tuple[tuple[int, float], ...]]]:
        """The A* moves as one byte per cell (bit k: move k of ``_MOVES`` allowed from it)
        and, for each of the 256 byte values, the allowed (flat offset, cost) pairs in move
        order. Computed once per grid."""
        if self._table is None:
            nx = self.shape[1]
            code = np.zeros(self.shape[0] * nx, dtype=np.uint8)
            for k, m in enumerate(_allowed_moves(~self.inflated)):
                code |= np.frombuffer(m, dtype=np.uint8) << k
            steps = [(dr * nx + dc, c) for dr, dc, c in _MOVES]
            table = [tuple(steps[k] for k in range(8) if v >> k & 1) for v in range(256)]
            object.__setattr__(self, "_table", (code.tobytes(), table))
        assert self._table is not None
        return self._table

    def route_graph(self) -> object:
        """The A* moves as a scipy CSR graph over flat cell indices, for
        :func:`scipy.sparse.csgraph.dijkstra`: 8 entries per cell (in ``_GRAPH_ORDER``),
        an allowed move weighted by its cost, a forbidden one ``inf`` (never relaxed).
        Computed once per grid (a few ms for 400 x 400; the index arrays once per shape)."""
        if self._graph is None:
            from scipy.sparse import csr_matrix

            ny, nx = self.shape
            indices, indptr = _graph_structure(ny, nx)
            code = np.frombuffer(self.move_table()[0], dtype=np.uint8)
            data = _GRAPH_COSTS[code].ravel()
            graph = csr_matrix((data, indices, indptr), shape=(ny * nx, ny * nx))
            object.__setattr__(self, "_graph", graph)
        return self._graph

    def content_key(self) -> bytes:
        """A digest of what A* depends on (shape and inflated cells), for the route cache."""
        if self._key is None:
            h = hashlib.blake2b(repr(self.shape).encode(), digest_size=16)
            h.update(np.packbits(self.inflated).tobytes())
            object.__setattr__(self, "_key", h.digest())
        assert self._key is not None
        return self._key

    def component_labels(self) -> IntArray:
        """Labels (ny, nx) of the free cells' connected components under the A* moves
        (4-connectivity: a diagonal move needs both orthogonal cells free); 0 = not free."""
        if self._labels.shape == self.shape:
            return self._labels
        labels, _ = ndimage.label(~self.inflated)
        object.__setattr__(self, "_labels", labels.astype(np.int64))
        return self._labels


def _cell_boxes(x0: float, y0: float, res: float, r0: int, r1: int, c0: int, c1: int) -> tuple[FloatArray, ...]:
    rows, cols = np.mgrid[r0:r1, c0:c1]
    return rows, cols, x0 + cols * res, y0 + rows * res


def build_grid(world: WorldSpec) -> Grid:
    """Rasterise ``world.obstacles`` and inflate them by ``world.route_inflation_m``."""
    import shapely

    xmin, ymin, xmax, ymax = world.bounds
    res = float(world.grid_resolution_m)
    if not (res > 0 and xmax > xmin and ymax > ymin):
        raise WorldSpecError(f"world bounds {world.bounds} and grid resolution {res} do not define a grid")
    nx = math.ceil((xmax - xmin) / res - 1e-9)
    ny = math.ceil((ymax - ymin) / res - 1e-9)
    occ = np.zeros((ny, nx), dtype=bool)
    for k, ob in enumerate(world.obstacles):
        if isinstance(ob, PolygonObstacle):
            v = np.asarray(ob.vertices, dtype=float)
            bx0, by0 = v.min(axis=0)
            bx1, by1 = v.max(axis=0)
        elif isinstance(ob, CircleObstacle):
            cx, cy = ob.center
            bx0, by0, bx1, by1 = cx - ob.radius, cy - ob.radius, cx + ob.radius, cy + ob.radius
        else:  # pragma: no cover - contract
            raise WorldSpecError(f"obstacle {k} ({ob!r}) is neither a polygon nor a circle")
        c0 = max(math.floor((bx0 - xmin) / res) - 1, 0)
        c1 = min(math.floor((bx1 - xmin) / res) + 2, nx)
        r0 = max(math.floor((by0 - ymin) / res) - 1, 0)
        r1 = min(math.floor((by1 - ymin) / res) + 2, ny)
        if c0 >= c1 or r0 >= r1:
            continue
        rows, cols, cx0, cy0 = _cell_boxes(xmin, ymin, res, r0, r1, c0, c1)
        if isinstance(ob, PolygonObstacle):
            poly = shapely.Polygon(v)
            if not poly.is_valid:
                raise WorldSpecError(
                    f"obstacle {k} {ob.name!r}: polygon is not valid ({shapely.is_valid_reason(poly)})"
                )
            shapely.prepare(poly)
            # cells shrunk by 1 nm so that an edge on a cell border (up to round-off) does not count
            e = 1e-9
            boxes = shapely.box(cx0.ravel() + e, cy0.ravel() + e, cx0.ravel() + res - e, cy0.ravel() + res - e)
            hit = shapely.intersects(poly, boxes)
        else:
            # distance from the circle centre to the cell square < radius (interiors overlap)
            dx = np.maximum(np.maximum(cx0 - cx, cx - (cx0 + res)), 0.0)
            dy = np.maximum(np.maximum(cy0 - cy, cy - (cy0 + res)), 0.0)
            hit = (dx * dx + dy * dy < ob.radius * ob.radius).ravel()
        occ[rows.ravel()[hit], cols.ravel()[hit]] = True
    infl = occ.copy()
    if world.route_inflation_m > 0 and occ.any():
        dist = ndimage.distance_transform_edt(~occ) * res
        infl |= dist <= world.route_inflation_m + 1e-9
    occ.setflags(write=False)
    infl.setflags(write=False)
    return Grid(origin=(float(xmin), float(ymin)), resolution=res, shape=(ny, nx), occupied=occ, inflated=infl)


# --------------------------------------------------------------------------- A*

# (drow, dcol, cost in cells)
_MOVES = (
    (0, 1, 1.0),
    (1, 0, 1.0),
    (0, -1, 1.0),
    (-1, 0, 1.0),
    (1, 1, _SQRT2),
    (1, -1, _SQRT2),
    (-1, 1, _SQRT2),
    (-1, -1, _SQRT2),
)


def _allowed_moves(free: BoolArray) -> list[bytes]:
    """For each move, a flat byte mask of the cells from which the move is allowed."""
    ny, nx = free.shape
    pad = np.zeros((ny + 2, nx + 2), dtype=bool)
    pad[1:-1, 1:-1] = free

    def shifted(dr: int, dc: int) -> BoolArray:
        return pad[1 + dr : 1 + dr + ny, 1 + dc : 1 + dc + nx]

    out = []
    for dr, dc, _ in _MOVES:
        ok = free & shifted(dr, dc)
        if dr and dc:
            ok &= shifted(dr, 0) & shifted(0, dc)
        out.append(ok.ravel().tobytes())
    return out


#: A* results of this process, keyed by (grid content, start cell, goal cell): scenario
#: worlds plan the same legs at every episode start. Bounded (oldest entries dropped).
_ROUTE_CACHE: dict[tuple[bytes, int, int], tuple[int, ...] | None] = {}
_ROUTE_CACHE_SIZE = 4096

#: The A* phase of :func:`_route_search` expands at most (free cells) / this many cells
#: before it hands the query to scipy's Dijkstra. Measured on the 400 x 400 wall case
#: (benchmarks/bench_simulator.py, 2-core VM): A* needs 46,600 expansions there (about
#: 1.5 us each, 70 ms in all; the octile heuristic does not see the wall); scipy's Dijkstra
#: settles all 154,000 free cells in 24-28 ms (0.17 us a cell). With 1/64 the A* phase costs
#: at most about a sixth of a Dijkstra (5 ms here), so no query costs more than about 1.2
#: Dijkstras, while the queries A* settles within the budget (nearly all in the scenario
#: worlds: under 1 ms median) never build the graph. Also measured, not kept: 1/32 (3-5 ms
#: slower here, no gain on the scenario queries); Dijkstra alone for every query (about
#: 10x slower on the scenario worlds' queries, 2.8 s vs 0.45 s in all); A* inside scipy
#: (Dijkstra on reduced costs w + h(v) - h(u) with ``limit``): 11 ms with the exact limit,
#: but the reweighting costs 5-12 ms per goal and the limit is not known in advance.
_ASTAR_BUDGET_DIVISOR = 64
#: ... but always allow this many expansions (small grids: A* is cheaper than the graph).
_ASTAR_BUDGET_MIN = 2000


def _astar_cells(grid: Grid, start: tuple[int, int], goal: tuple[int, int]) -> list[int] | None:
    """Shortest route over flat cell indices; returns the cells from start to goal, or None (cached)."""
    nx = grid.shape[1]
    key = (grid.content_key(), start[0] * nx + start[1], goal[0] * nx + goal[1])
    if key in _ROUTE_CACHE:
        got = _ROUTE_CACHE[key]
        return None if got is None else list(got)
    path = _route_search(grid, start, goal)
    if len(_ROUTE_CACHE) >= _ROUTE_CACHE_SIZE:
        del _ROUTE_CACHE[next(iter(_ROUTE_CACHE))]
    _ROUTE_CACHE[key] = None if path is None else tuple(path)
    return path


def _route_search(grid: Grid, start: tuple[int, int], goal: tuple[int, int]) -> list[int] | None:
    """A shortest route (cells from start to goal, flat indices) or None, uncached.

    Both cells must be free. Three stages, all exact (the same optimal cost):

    1. different connected components (:meth:`Grid.component_labels`, the A* moves'
       connectivity) -> None at once, without searching the whole component;
    2. A* in pure Python with an expansion budget (``_ASTAR_BUDGET_*``): settles the easy
       queries (open space, small obstacles) in well under a Dijkstra;
    3. otherwise (a detour around a long wall: the octile heuristic is poor there and A*
       expands a large part of the grid), scipy's compiled Dijkstra on
       :meth:`Grid.route_graph` (built once per grid) from ``start``.

    Deterministic: the budget is counted in expansions and both searches break ties in a
    fixed order; stages 2 and 3 may choose different paths of equal cost.
    """
    labels = grid.component_labels()
    if labels[start] != labels[goal]:
        return None
    budget = max(_ASTAR_BUDGET_MIN, int(np.count_nonzero(labels)) // _ASTAR_BUDGET_DIVISOR)
    path = _astar_search(grid, start, goal, budget)
    if path is _OVER_BUDGET:
        return _dijkstra_search(grid, start, goal)
    return path


#: Returned by :func:`_astar_search` when it ran out of its expansion budget.
_OVER_BUDGET: list[int] = []


def _astar_search(
    grid: Grid, start: tuple[int, int], goal: tuple[int, int], budget: int | None = None
) -> list[int] | None:
    """A* over flat cell indices; returns the cells from start to goal, or None, or
    ``_OVER_BUDGET`` once it has expanded ``budget`` cells (None: no budget)."""
    ny, nx = grid.shape
    s = start[0] * nx + start[1]
    g = goal[0] * nx + goal[1]
    if s == g:
        return [s]
    code, table = grid.move_table()
    # Octile heuristic (in cells) of every cell, times the heap's scale: computed with numpy
    # (rows x columns broadcast) and read through a memoryview (Python floats on access):
    # no O(cells) list to build, which was most of the time of a short query.
    scale = float(1 << 24)
    dr = np.abs(np.arange(ny, dtype=float) - goal[0])[:, None]
    dc = np.abs(np.arange(nx, dtype=float) - goal[1])[None, :]
    hs = memoryview((dr + dc + (_SQRT2 - 2.0) * np.minimum(dr, dc)).ravel() * scale)
    g_score = [math.inf] * (ny * nx)
    parent = [-1] * (ny * nx)
    closed = bytearray(ny * nx)
    g_score[s] = 0.0
    # Heap entries are ints: the quantised key ((f - 1e-7 g) in 2^-24 cells, written
    # g (1 - 1e-7) scale + h scale) above the cell index, so ties on f go to the deeper
    # node (fewer expansions) and comparisons stay cheap.
    shift = max(18, (ny * nx).bit_length())
    low = (1 << shift) - 1
    gk = (1.0 - 1e-7) * scale
    heap: list[int] = [(int(hs[s]) << shift) | s]
    push, pop = heapq.heappush, heapq.heappop
    left = ny * nx if budget is None else budget
    while heap:
        node = pop(heap) & low
        if closed[node]:
            continue
        if node == g:
            path = [node]
            while parent[path[-1]] >= 0:
                path.append(parent[path[-1]])
            return path[::-1]
        if not left:
            return _OVER_BUDGET
        left -= 1
        closed[node] = 1
        gn = g_score[node]
        for off, cost in table[code[node]]:  # the allowed moves, in _MOVES order
            nb = node + off
            ng = gn + cost
            if ng < g_score[nb]:
                g_score[nb] = ng
                parent[nb] = node
                push(heap, (int(ng * gk + hs[nb]) << shift) | nb)
    return None


#: Move order of :meth:`Grid.route_graph`'s rows: ascending flat offset.
_GRAPH_ORDER = sorted(range(8), key=lambda k: (_MOVES[k][0], _MOVES[k][1]))
#: (256, 8): for each move-table byte, the cost of each move in ``_GRAPH_ORDER``, or inf.
_GRAPH_COSTS = np.array(
    [[_MOVES[k][2] if v >> k & 1 else math.inf for k in _GRAPH_ORDER] for v in range(256)], dtype=float
)
_GRAPH_STRUCTURES: dict[tuple[int, int], tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]] = {}


def _graph_structure(ny: int, nx: int) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]:
    """CSR ``indices`` and ``indptr`` (int32) of the 8-neighbour graph of an (ny, nx) grid:
    row ``i`` holds ``i + offset`` for the offsets in ``_GRAPH_ORDER`` (clipped into the
    grid; those entries are forbidden moves with cost inf). Cached per shape."""
    got = _GRAPH_STRUCTURES.get((ny, nx))
    if got is None:
        n = ny * nx
        offs = np.array([_MOVES[k][0] * nx + _MOVES[k][1] for k in _GRAPH_ORDER], dtype=np.int32)
        idx = np.arange(n, dtype=np.int32)[:, None] + offs[None, :]
        # only the first and last row (and one cell more) reach outside [0, n)
        m = min(nx + 1, n)
        np.clip(idx[:m], 0, n - 1, out=idx[:m])
        np.clip(idx[-m:], 0, n - 1, out=idx[-m:])
        indices = idx.ravel()
        indptr = np.arange(0, 8 * n + 1, 8, dtype=np.int32)
        indices.setflags(write=False)  # shared by every grid of this shape
        indptr.setflags(write=False)
        if len(_GRAPH_STRUCTURES) >= 4:
            del _GRAPH_STRUCTURES[next(iter(_GRAPH_STRUCTURES))]
        got = _GRAPH_STRUCTURES[(ny, nx)] = (indices, indptr)
    return got


def _dijkstra_search(grid: Grid, start: tuple[int, int], goal: tuple[int, int]) -> list[int] | None:
    """Shortest route by scipy's Dijkstra (Cython) from ``start`` over :meth:`Grid.route_graph`."""
    from scipy.sparse.csgraph import dijkstra

    nx = grid.shape[1]
    s = start[0] * nx + start[1]
    g = goal[0] * nx + goal[1]
    if s == g:
        return [s]
    # a finite limit: forbidden (inf) moves are never pushed
    dist, pred = dijkstra(grid.route_graph(), indices=s, return_predecessors=True, limit=1e300)
    if not math.isfinite(dist[g]):
        return None
    path = [g]
    while path[-1] != s:
        path.append(int(pred[path[-1]]))
    return path[::-1]


def astar(grid: Grid, start_xy: Sequence[float] | FloatArray, goal_xy: Sequence[float] | FloatArray) -> FloatArray:
    """Shortest 8-connected route on the inflated grid from ``start_xy`` to ``goal_xy``.

    Returns (K, 2) world points: ``start_xy``, the centres of the cells visited, and
    ``goal_xy`` (consecutive duplicates removed). A start or goal in an inflated (or
    outside) cell is snapped to the nearest free cell, and the route goes through that
    cell's centre. Raises :class:`WorldSpecError` naming both points if no route exists.
    """
    sxy = np.asarray(start_xy, dtype=float).reshape(2)
    gxy = np.asarray(goal_xy, dtype=float).reshape(2)
    s = grid.nearest_free_cell(tuple(grid.world_to_cell(sxy)))
    g = grid.nearest_free_cell(tuple(grid.world_to_cell(gxy)))
    path = None if s is None or g is None else _astar_cells(grid, s, g)
    if path is None:
        raise WorldSpecError(
            f"no route from ({sxy[0]:.2f}, {sxy[1]:.2f}) to ({gxy[0]:.2f}, {gxy[1]:.2f}) on the inflated grid"
        )
    nx = grid.shape[1]
    cells = np.array([(p // nx, p % nx) for p in path], dtype=np.int64)
    pts = np.vstack((sxy, grid.cell_to_world(cells), gxy))
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(pts, axis=0)) > 1e-12, axis=1)
    return pts[keep]


# --------------------------------------------------------------------------- routes


def resample(polyline: FloatArray, spacing_m: float) -> FloatArray:
    """Points along ``polyline`` (K, 2) at equal arc-length steps close to ``spacing_m``;
    the last point is the polyline's end, the start is not included. (M, 2), M >= 1."""
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    total = float(s[-1])
    if total <= 0.0:
        return polyline[-1:].copy()
    m = max(1, round(total / spacing_m))
    q = total * np.arange(1, m + 1) / m
    out = np.column_stack((np.interp(q, s, polyline[:, 0]), np.interp(q, s, polyline[:, 1])))
    out[-1] = polyline[-1]
    return out


class Routes:
    """Sub-goal following for all agents, vectorised.

    Each agent's route is a list of sub-goals: for ``plan_path`` agents, points every
    ~``subgoal_spacing_m`` along the A* route of each leg (start -> waypoint 1 -> ...),
    each leg ending exactly at its waypoint; otherwise the waypoints themselves. An
    intermediate sub-goal counts as reached within ``waypoint_threshold_m`` or once the
    agent has passed it (it is nearer the following sub-goal's side of the perpendicular
    through it); a waypoint within ``waypoint_threshold_m``; the last waypoint within
    ``goal_threshold_m``. After the last waypoint, ``after_last``:

    * ``stop``: stand still (preferred velocity 0) for good;
    * ``loop``: walk back to the start and repeat the route (a closed tour);
    * ``reverse``: walk the route backwards to the start, then forwards again, ...;
    * ``new_goal``: draw a random free cell reachable from the agent (``rng``) and go there,
      again and again.

    The preferred speed is ``v_pref_mps`` towards the current sub-goal; ``stop`` agents
    slow down linearly inside 1 m of the last waypoint. Before ``start_delay_s`` it is 0.
    """

    def __init__(
        self, agents: Sequence[AgentSpec], grid: Grid, rng: np.random.Generator, subgoal_spacing_m: float = 1.0
    ) -> None:
        self._grid = grid
        self._rng = rng
        self._spacing = float(subgoal_spacing_m)
        n = len(agents)
        self._agents = tuple(agents)
        self._n = n
        self._v_pref = np.array([a.v_pref_mps for a in agents], dtype=float)
        self._wp_thr = np.array([a.waypoint_threshold_m for a in agents], dtype=float)
        self._goal_thr = np.array([a.goal_threshold_m for a in agents], dtype=float)
        self._delay = np.array([a.start_delay_s for a in agents], dtype=float)
        self._stop = np.array([a.after_last == "stop" for a in agents], dtype=bool)
        self._done = np.zeros(n, dtype=bool)
        self._halted = np.zeros(n, dtype=bool)
        self._paths: list[FloatArray] = []
        goals: list[FloatArray] = []
        kinds: list[IntArray] = []
        self._final_idx = np.zeros(n, dtype=np.int64)
        for a in agents:
            legs = self._plan_legs(a, [a.start, *a.waypoints])
            self._paths.append(
                np.vstack([legs[0][:1], *[leg[1:] for leg in legs]]) if legs else np.asarray([a.start], dtype=float)
            )
            g, k = self._subgoals(a, legs)
            final = len(g) - 1
            if a.after_last == "loop" and a.waypoints:
                back = self._plan_legs(a, [a.waypoints[-1], a.start])
                g2, k2 = self._subgoals(a, back)
                g, k = np.vstack((g, g2)), np.concatenate((k, k2))
            elif a.after_last == "reverse" and a.waypoints:
                rev = [leg[::-1] for leg in legs[::-1]]
                g2, k2 = self._subgoals(a, rev)
                g, k = np.vstack((g, g2)), np.concatenate((k, k2))
            self._final_idx[len(goals)] = final
            goals.append(g)
            kinds.append(k)
        self._set_goals(goals, kinds)
        self._idx = np.zeros(n, dtype=np.int64)
        self._rows = np.arange(n)
        self._any_stop = bool(self._stop.any())
        self._max_delay = float(self._delay.max()) if n else 0.0
        self._c_stale = True

    # ---- construction helpers

    def _plan_legs(self, a: AgentSpec, points: Sequence[Sequence[float]]) -> list[FloatArray]:
        legs = []
        for p, q in itertools.pairwise(points):
            if a.plan_path:
                try:
                    legs.append(astar(self._grid, p, q))
                except WorldSpecError as err:
                    raise WorldSpecError(f"agent {a.id}: {err}") from None
            else:
                legs.append(np.array([p, q], dtype=float))
        return legs

    def _subgoals(self, a: AgentSpec, legs: Sequence[FloatArray]) -> tuple[FloatArray, IntArray]:
        """Sub-goals (K, 2) and kinds (K,): 0 intermediate, 1 waypoint."""
        if not legs:
            return np.asarray([a.start], dtype=float), np.ones(1, dtype=np.int64)
        gs, ks = [], []
        for leg in legs:
            g = resample(leg, self._spacing) if a.plan_path else leg[-1:].copy()
            k = np.zeros(len(g), dtype=np.int64)
            k[-1] = 1
            gs.append(g)
            ks.append(k)
        return np.vstack(gs), np.concatenate(ks)

    def _set_goals(self, goals: Sequence[FloatArray], kinds: Sequence[IntArray]) -> None:
        n = len(goals)
        k_max = max((len(g) for g in goals), default=1)
        self._goals = np.zeros((n, k_max + 1, 2))
        self._kind = np.ones((n, k_max + 1), dtype=np.int64)
        self._len = np.array([len(g) for g in goals], dtype=np.int64)
        for i, (g, k) in enumerate(zip(goals, kinds, strict=True)):
            self._goals[i, : len(g)] = g
            self._goals[i, len(g) :] = g[-1]
            self._kind[i, : len(k)] = k

    def _replace_route(self, i: int, g: FloatArray, k: IntArray) -> None:
        if len(g) + 1 > self._goals.shape[1]:
            extra = len(g) + 1 - self._goals.shape[1]
            self._goals = np.concatenate((self._goals, np.repeat(self._goals[:, -1:], extra, axis=1)), axis=1)
            self._kind = np.concatenate((self._kind, np.ones((self._n, extra), dtype=np.int64)), axis=1)
        self._goals[i, : len(g)] = g
        self._goals[i, len(g) :] = g[-1]
        self._kind[i, :] = 1
        self._kind[i, : len(k)] = k
        self._len[i] = len(g)
        self._final_idx[i] = len(g) - 1
        self._idx[i] = 0
        self._c_stale = True

    # ---- public

    @property
    def done(self) -> BoolArray:
        """(N,) whether each agent has reached its last waypoint at least once."""
        return self._done.copy()

    def is_done(self, i: int) -> bool:
        """Whether agent ``i`` has reached its last waypoint at least once (no copy of :attr:`done`)."""
        return bool(self._done[i])

    @property
    def paths(self) -> list[FloatArray]:
        """The planned route (start -> waypoints) of each agent, (K, 2) each, for rendering."""
        return [p.copy() for p in self._paths]

    @property
    def current_goals(self) -> FloatArray:
        """(N, 2) the sub-goal each agent walks towards."""
        return self._goals[np.arange(self._n), np.minimum(self._idx, self._len - 1)].copy()

    def _refresh(self) -> None:
        """Per-agent data of the current sub-goal (changes only when an agent advances, halts
        or gets a new route): the goal, the step to the next sub-goal, kinds, thresholds.

        The sub-goal test of :meth:`preferred_velocities` is folded into two arrays (the
        same outcome, fewer numpy calls per step): the step to the next sub-goal is 0 where
        the "passed" test does not apply (not an intermediate sub-goal, or halted: ``d .
        0 = +-0`` (or NaN) is never ``> 0``), and the reach threshold is ``-inf`` for halted
        agents (``dist <= -inf`` is never true)."""
        last = self._len - 1
        idx = np.minimum(self._idx, last)
        # rows of the flattened (N * K, 2) goals: take is cheaper than goals[rows, idx]
        first = self._rows * self._goals.shape[1]
        flat_goals = self._goals.reshape(-1, 2)
        at = first + idx
        goal = flat_goals.take(at, axis=0)
        self._c_goal = goal
        seg = flat_goals.take(first + np.minimum(idx + 1, last), axis=0) - goal
        self._c_final = idx == self._final_idx
        self._c_end = idx == last
        active = ~self._halted
        # "passed" applies to active agents whose sub-goal is intermediate (kind 0)
        seg[~((self._kind.reshape(-1).take(at) == 0) & active)] = 0.0
        self._c_segx, self._c_segy = seg[:, 0].copy(), seg[:, 1].copy()
        self._c_thr = np.where(active, np.where(self._c_final, self._goal_thr, self._wp_thr), -np.inf)
        # stopping agents on their last leg, and their final goals; the slow-down only
        # changes a speed within SLOW_RADIUS_M of the goal, and not that of a halted agent
        # (its speed is set to 0 anyway): threshold -inf for the others
        slow_mask = self._stop & self._c_final
        slow = slow_mask.nonzero()[0]
        self._c_slow = slow
        self._c_slow_goal = self._goals[slow, self._final_idx[slow]]
        self._c_slow_thr = np.where(slow_mask & active, SLOW_RADIUS_M, -np.inf)
        self._c_stale = False

    def preferred_velocities(self, positions: FloatArray, t_s: float) -> FloatArray:
        """Preferred velocities (N, 2) m/s at time ``t_s`` for agents at ``positions`` (N, 2).

        Written for few numpy calls on small arrays (each costs about 0.3-0.7 us; values as
        the plain formulas): the sub-goal test uses the folded arrays of :meth:`_refresh`;
        the slow-down of stopping agents is skipped unless one is within
        ``SLOW_RADIUS_M`` of its final goal (outside, its factor ``min(1, dfin / R)`` is 1,
        and ``x * 1.0 == x``); the unit vector and the scaling are done per coordinate in
        place (the same ``(d / dist) * speed`` as a broadcast product) unless some agent is
        within 1e-9 m of its sub-goal (then the masked division as before)."""
        pos = np.asarray(positions, dtype=float).reshape(-1, 2)
        n = self._n
        if n == 0:
            return np.zeros((0, 2))
        if self._c_stale:
            self._refresh()
        goal = self._c_goal
        d = pos - goal
        dist = np.hypot(d[:, 0], d[:, 1])
        for _ in range(4):  # advance over sub-goals reached this step (at most a few)
            # reached: within the threshold, or passed (d . seg > 0) an intermediate sub-goal;
            # halted agents never (see _refresh). d . seg written out (the value of einsum).
            reached = (dist <= self._c_thr) | (d[:, 0] * self._c_segx + d[:, 1] * self._c_segy > 0.0)
            if not count_nonzero(reached):
                break
            is_final, is_end = self._c_final, self._c_end
            self._done |= reached & is_final
            halt = reached & is_final & self._stop
            self._halted |= halt
            move = reached & ~halt
            wrap = move & is_end
            self._idx = np.where(move & ~is_end, self._idx + 1, self._idx)
            if wrap.any():
                for i in np.flatnonzero(wrap).tolist():
                    self._wrap(i, pos[i])
            self._refresh()
            goal = self._c_goal
            d = pos - goal
            dist = np.hypot(d[:, 0], d[:, 1])
        # towards the current sub-goal (goal - pos = -(pos - goal) exactly; hypot ignores signs)
        d = goal - pos
        speed = self._v_pref
        # stopping agents on their last leg (their sub-goal is the final goal, so their
        # distance to it is ``dist``), only when one that is not halted is inside the
        # slow-down radius (halted agents get speed 0 below, whatever their factor)
        if self._any_stop and count_nonzero(dist < self._c_slow_thr):
            slow = self._c_slow
            dd = self._c_slow_goal - pos[slow]
            dfin = np.hypot(dd[:, 0], dd[:, 1])
            speed = speed.copy()
            speed[slow] = speed[slow] * np.minimum(1.0, dfin / SLOW_RADIUS_M)
        still = self._halted | (t_s < self._delay) if t_s < self._max_delay else self._halted
        if count_nonzero(still):
            speed = np.where(still, 0.0, speed)
        if count_nonzero(dist > 1e-9) == n:
            dx = d[:, 0]
            dy = d[:, 1]
            dx /= dist
            dy /= dist
            dx *= speed
            dy *= speed
            return d
        dcol = dist[:, None]
        unit = np.divide(d, dcol, out=np.zeros(d.shape), where=dcol > 1e-9)
        return unit * speed[:, None]  # type: ignore[no-any-return]

    def _wrap(self, i: int, pos: FloatArray) -> None:
        a = self._agents[i]
        if a.after_last in ("loop", "reverse"):
            self._idx[i] = 0
            return
        if a.after_last == "new_goal":
            grid = self._grid
            labels = grid.component_labels()
            here = grid.nearest_free_cell(tuple(grid.world_to_cell(pos)))
            if here is not None:
                lab = labels[here]
                cells = np.argwhere(labels == lab)
                if len(cells):
                    c = cells[int(self._rng.integers(len(cells)))]
                    goal = grid.cell_to_world(c)
                    leg = astar(grid, pos, goal) if a.plan_path else np.array([pos, goal])
                    g, k = self._subgoals(a, [leg])
                    self._replace_route(i, g, k)
                    self._paths[i] = leg
                    return
        self._halted[i] = True  # nowhere to go
