"""Helpers shared by the crowd models: parameter resolution, limits, obstacle topology.

Not public API: import the models from :mod:`followbench.sim.crowd`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from followbench.errors import ParamError
from followbench.params import ParamSpec, resolve_params
from followbench.sim.world import count_nonzero
from followbench.types import AgentSpec, BoolArray, FloatArray, IntArray

#: Sides of the regular polygon that stands in for a circular obstacle in ORCA (RVO2 has
#: no circles). The polygon circumscribes the circle, so it is never smaller than the disk.
CIRCLE_SIDES = 16


def resolve_agent_params(
    specs: Sequence[ParamSpec],
    params: Mapping[str, Any] | None,
    agents: Sequence[AgentSpec],
    owner: str,
    per_agent: Sequence[str],
) -> tuple[dict[str, Any], dict[str, FloatArray]]:
    """Resolve the world-level ``params`` and the per-agent ``AgentSpec.overrides``.

    Returns the resolved world dict and, for every name in ``per_agent``, an (N,) float
    array with each agent's value (its override, else the world value). An override of
    a parameter that is not per-agent raises :class:`ParamError`.
    """
    world = resolve_params(specs, params, owner)
    out: dict[str, FloatArray] = {k: np.full(len(agents), float(world[k])) for k in per_agent}
    by_name = {s.name: s for s in specs}
    for i, agent in enumerate(agents):
        if not agent.overrides:
            continue
        ov = resolve_params(specs, dict(agent.overrides), f"{owner} (agent {agent.id} overrides)")
        for key, _ in agent.overrides:
            if key not in out:
                raise ParamError(
                    f"{owner}: parameter {key!r} cannot be overridden per agent (per-agent: {', '.join(per_agent)})"
                )
            out[key][i] = float(by_name[key].coerce(ov[key], owner))
    return world, out


def agent_arrays(agents: Sequence[AgentSpec]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Radius (m), maximum speed (m/s) and maximum acceleration (m/s^2) of each agent."""
    radius = np.array([a.radius for a in agents], dtype=float)
    vmax = np.array([a.v_max_mps for a in agents], dtype=float)
    amax = np.array([a.a_max_mps2 for a in agents], dtype=float)
    return radius, vmax, amax


def apply_limits(v_old: FloatArray, v_new: FloatArray, vmax: FloatArray, amax: FloatArray, dt_s: float) -> FloatArray:
    """Clip the velocity change to ``amax * dt_s`` (m/s) and then the speed to ``vmax``.

    ``v_old``, ``v_new`` (N, 2) m/s; ``vmax`` (N,) m/s; ``amax`` (N,) m/s^2 (``inf`` allowed).
    The crowd models use :class:`VelocityLimits` (the same values, fewer numpy calls).
    """
    dv = v_new - v_old
    dx, dy = dv.T
    n = np.sqrt(dx * dx + dy * dy)
    lim = amax * dt_s
    over = n > lim
    # the scales are 1 where nothing is clipped, and x * 1.0 == x: skip the products then
    # (np.count_nonzero: cheaper than ndarray.any on these small arrays)
    if count_nonzero(over):
        v = v_old + dv * np.divide(lim, n, out=np.ones(n.shape), where=over)[:, None]
    else:
        v = v_old + dv
    vx, vy = v.T
    s = np.sqrt(vx * vx + vy * vy)
    over = s > vmax
    if count_nonzero(over):
        return v * np.divide(vmax, s, out=np.ones(s.shape), where=over)[:, None]  # type: ignore[no-any-return]
    return v


class VelocityLimits:
    """:func:`apply_limits` for fixed ``vmax``, ``amax`` and ``dt_s`` (one episode), with
    the per-episode products cached and fewer numpy calls (about 6 us less per call on
    31 agents); the values are bit-identical.

    Where every limit is finite and positive (the validated case), the scale ``lim / n``
    where ``n > lim``, else 1, is ``lim / fmax(n, lim)``: ``n > lim`` gives ``lim / n``;
    otherwise ``lim / lim == 1`` exactly (``fmax`` also maps a NaN ``n`` to ``lim``, so
    scale 1, as ``where`` leaves it). Then ``x * 1.0 == x`` and the two coordinates are
    scaled as 1D views in place (cheaper than a broadcast ``[:, None]`` product). Other
    limits (``inf``, e.g.) go through :func:`apply_limits`."""

    __slots__ = ("_amax", "_dt", "_fast", "_lim", "_vmax")

    def __init__(self, vmax: FloatArray, amax: FloatArray, dt_s: float) -> None:
        self._vmax = np.ascontiguousarray(vmax, dtype=np.float64)
        self._amax = np.ascontiguousarray(amax, dtype=np.float64)
        self._dt = float(dt_s)
        self._lim = self._amax * self._dt
        ok = np.isfinite(self._lim) & (self._lim > 0.0) & np.isfinite(self._vmax) & (self._vmax > 0.0)
        self._fast = bool(ok.all())

    def __call__(self, v_old: FloatArray, v_new: FloatArray) -> FloatArray:
        """``apply_limits(v_old, v_new, vmax, amax, dt_s)``: a new (N, 2) array."""
        if not self._fast:
            return apply_limits(v_old, v_new, self._vmax, self._amax, self._dt)
        dv = v_new - v_old  # a fresh array: scaled and summed in place below
        dx = dv[:, 0]
        dy = dv[:, 1]
        n = np.sqrt(dx * dx + dy * dy)
        lim = self._lim
        if count_nonzero(n > lim):
            sc = np.divide(lim, np.fmax(n, lim))
            dx *= sc
            dy *= sc
        v = np.add(v_old, dv, out=dv)
        vmax = self._vmax
        s = np.sqrt(dx * dx + dy * dy)  # dx, dy: views of v now
        if count_nonzero(s > vmax):
            sc = np.divide(vmax, np.fmax(s, vmax))
            dx *= sc
            dy *= sc
        return v  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True)
class ObstacleVertices:
    """Static obstacles as RVO2 sees them: closed chains of vertices.

    Vertex ``i`` starts the edge ``i -> next[i]``. ``point`` (V, 2) m, ``next``/``prev``
    (V,) indices, ``direction`` (V, 2) unit vectors along the edges, ``convex`` (V,).
    Polygons are counter-clockwise (the free side is to the right of every edge); a
    two-vertex obstacle is a wall segment with an edge in each direction. ``loops``
    holds each obstacle's vertex list (for the rvo2 engine).
    """

    point: FloatArray
    next: IntArray
    prev: IntArray
    direction: FloatArray
    convex: BoolArray
    loops: tuple[FloatArray, ...]

    @property
    def n(self) -> int:
        return int(self.point.shape[0])


def _loops_from_segments(segments: FloatArray, tol: float = 1e-9) -> list[FloatArray]:
    """Chain segments that share end points into closed loops; every segment that is not
    part of a closed loop becomes its own two-vertex obstacle."""
    m = segments.shape[0]
    if m == 0:
        return []
    key = np.round(segments / max(tol, 1e-12)).astype(np.int64)
    starts: dict[tuple[int, int], list[int]] = {}
    for i in range(m):
        starts.setdefault((int(key[i, 0, 0]), int(key[i, 0, 1])), []).append(i)
    used = np.zeros(m, dtype=bool)
    loops: list[FloatArray] = []
    for i in range(m):
        if used[i]:
            continue
        chain = [i]
        cur = i
        closed = False
        seen = {i}
        while True:
            end = (int(key[cur, 1, 0]), int(key[cur, 1, 1]))
            cands = [j for j in starts.get(end, []) if not used[j] and j not in seen]
            if end == (int(key[i, 0, 0]), int(key[i, 0, 1])):
                closed = True
                break
            if not cands:
                break
            cur = cands[0]
            chain.append(cur)
            seen.add(cur)
        if closed and len(chain) >= 3:
            used[chain] = True
            loops.append(segments[chain, 0, :].copy())
        else:
            used[i] = True
            loops.append(segments[i].copy())
    return loops


def circle_polygon(cx: float, cy: float, r: float, sides: int = CIRCLE_SIDES) -> FloatArray:
    """Counter-clockwise regular polygon circumscribing the circle (x, y, r)."""
    a = 2.0 * math.pi * np.arange(sides) / sides
    rr = r / math.cos(math.pi / sides)
    return np.column_stack((cx + rr * np.cos(a), cy + rr * np.sin(a)))


def build_obstacles(segments: FloatArray, circles: FloatArray) -> ObstacleVertices:
    """Reconstruct RVO2-style obstacles from edge segments (M, 2, 2) and circles (C, 3)."""
    segs = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    circ = np.asarray(circles, dtype=float).reshape(-1, 3)
    loops = _loops_from_segments(segs)
    loops += [circle_polygon(*c) for c in circ]
    pts: list[FloatArray] = []
    nxt: list[IntArray] = []
    prv: list[IntArray] = []
    out_loops: list[FloatArray] = []
    base = 0
    for loop in loops:
        k = loop.shape[0]
        if k > 2:
            x, y = loop[:, 0], loop[:, 1]
            area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
            if area < 0:
                loop = loop[::-1].copy()
        out_loops.append(loop)
        pts.append(loop)
        idx = np.arange(k)
        nxt.append(base + (idx + 1) % k)
        prv.append(base + (idx - 1) % k)
        base += k
    if base == 0:
        z2 = np.zeros((0, 2))
        zi = np.zeros(0, dtype=np.int64)
        return ObstacleVertices(z2, zi, zi, z2, np.zeros(0, dtype=bool), ())
    point = np.concatenate(pts)
    next_ = np.concatenate(nxt).astype(np.int64)
    prev_ = np.concatenate(prv).astype(np.int64)
    d = point[next_] - point
    direction = d / np.linalg.norm(d, axis=1, keepdims=True)
    a, b, c = point[prev_], point, point[next_]
    left = (a[:, 0] - c[:, 0]) * (b[:, 1] - c[:, 1]) - (a[:, 1] - c[:, 1]) * (b[:, 0] - c[:, 0])
    sizes = np.concatenate([np.full(len(lp), len(lp)) for lp in out_loops])
    convex = (sizes <= 2) | (left >= 0.0)
    return ObstacleVertices(point, next_, prev_, direction, convex, tuple(out_loops))
