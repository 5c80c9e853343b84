"""Robot-centric occupancy costmap of the RL-based planner, from the scan and the visible people.

As the release (MedlarTea/follow-bench, ``socialRPF/follow_ahead_reaction/runtime/
fair_adapter.py``, ``build_perception_costmap_from_env``): a square window of half side
``max(6, range_max + 0.5)`` m around the robot at 0.1 m cells; every scan point (the
target's and the visible humans' own points removed) is drawn as a disc of 0.15 m, every
visible human as a disc of its radius + 0.15 m, both in cells (``ceil(radius / res)``,
``dx^2 + dy^2 <= n^2``); the result is inflated by a disc of ``ceil(0.55 / res)`` cells.
The release also marked the cells outside the world's bounds, which it read from the
simulator; a planner here sees no map, so the scan alone draws the walls.

The two discs are applied at once: the cells of a point's disc dilated by the inflation
disc are a fixed set of lattice offsets (their Minkowski sum, cached per radius), so
drawing is one fancy-indexed assignment, no per-point loop.

:meth:`Costmap.blocked` is the release's ``any_obs`` probe of a tree move (``mcts/
nodes.py``): the segment from the node's position along 7 times the move, sampled at 5
evenly spaced points (1/5 .. 1), is blocked when a sample falls on an occupied cell (cells
outside the window are free). With ``escape`` (ours) a move that starts on an occupied cell
is blocked only if the probe never leaves the occupied cells or re-enters them after it
did: the robot can drive out of the inflated margin instead of finding every move blocked.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from followbench.types import BoolArray, FloatArray, IntArray

__all__ = ["Costmap", "CostmapConfig", "disc_offsets"]


@dataclass(frozen=True, slots=True, kw_only=True)
class CostmapConfig:
    """Costmap geometry (m); defaults are the release's (``fair_adapter.py``)."""

    resolution_m: float = 0.1
    inflation_m: float = 0.55
    point_radius_m: float = 0.15
    human_padding_m: float = 0.15
    min_half_extent_m: float = 6.0


def _cells(radius_m: float, res: float) -> int:
    return max(1, math.ceil(radius_m / res))


@functools.lru_cache(maxsize=64)
def disc_offsets(radius_cells: int, inflation_cells: int) -> IntArray:
    """Lattice offsets (P, 2) of a disc of ``radius_cells`` dilated by a disc of
    ``inflation_cells`` (both ``dx^2 + dy^2 <= n^2``), as (dy, dx)."""

    def disc(n: int) -> IntArray:
        r = np.arange(-n, n + 1)
        dy, dx = np.meshgrid(r, r, indexing="ij")
        keep = dx * dx + dy * dy <= n * n
        return np.column_stack((dy[keep], dx[keep]))

    a, b = disc(radius_cells), disc(inflation_cells) if inflation_cells > 0 else np.zeros((1, 2), np.int64)
    s = (a[:, None, :] + b[None, :, :]).reshape(-1, 2)
    out = np.unique(s, axis=0).astype(np.int64)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=16)
def _ratios(samples: int, lookahead: float) -> FloatArray:
    """The probe's sample positions ``(samples, 1)`` as multiples of the move."""
    out = (np.arange(1, samples + 1, dtype=float) * (lookahead / samples))[:, None]
    out.setflags(write=False)
    return out


class Costmap:
    """A boolean occupancy grid ``occ[iy, ix]`` with ``origin`` (m) and ``resolution_m``."""

    __slots__ = ("_flat", "_lim", "_nx", "_origin", "occ", "origin", "resolution_m")

    def __init__(self, occ: BoolArray, origin: tuple[float, float], resolution_m: float) -> None:
        self.occ = occ
        self.origin = origin
        self.resolution_m = float(resolution_m)
        # the grid with a free border of one cell, flattened: a clipped index lands on the border
        pad = np.zeros((occ.shape[0] + 2, occ.shape[1] + 2), dtype=bool)
        pad[1:-1, 1:-1] = occ
        self._flat = pad.ravel()
        self._nx = occ.shape[1] + 2
        self._origin = np.array(origin, float)
        self._lim = np.array([occ.shape[1] + 1.0, occ.shape[0] + 1.0])  # (x, y) index of the far border

    @classmethod
    def build(
        cls,
        robot_xy: FloatArray,
        points: FloatArray,
        people_xy: FloatArray,
        people_r: FloatArray,
        *,
        range_max_m: float,
        config: CostmapConfig | None = None,
    ) -> Costmap:
        """The costmap around ``robot_xy`` of scan ``points`` (K, 2) and people discs
        (``people_xy`` (N, 2), radii ``people_r`` (N,)), world frame."""
        cfg = config or CostmapConfig()
        res = cfg.resolution_m
        half = max(cfg.min_half_extent_m, range_max_m + 0.5)
        n = max(1, math.ceil(2.0 * half / res))
        ox, oy = float(robot_xy[0]) - half, float(robot_xy[1]) - half
        occ = np.zeros((n, n), dtype=bool)
        inflate = math.ceil(cfg.inflation_m / res) if cfg.inflation_m > 0 else 0
        groups: list[tuple[FloatArray, int]] = []
        if len(points):
            groups.append((np.asarray(points, float), _cells(cfg.point_radius_m, res)))
        if len(people_xy):
            radii = np.asarray(people_r, float) + cfg.human_padding_m
            cells = np.array([_cells(float(r), res) for r in radii])
            for k in np.unique(cells):
                groups.append((np.asarray(people_xy, float)[cells == k], int(k)))
        for xy, k in groups:
            ij = np.empty((len(xy), 2), np.int64)
            ij[:, 0] = np.rint((xy[:, 1] - oy) / res)
            ij[:, 1] = np.rint((xy[:, 0] - ox) / res)
            ij = np.unique(ij, axis=0)
            off = disc_offsets(k, inflate)
            allc = (ij[:, None, :] + off[None, :, :]).reshape(-1, 2)
            inside = (allc[:, 0] >= 0) & (allc[:, 0] < n) & (allc[:, 1] >= 0) & (allc[:, 1] < n)
            allc = allc[inside]
            occ[allc[:, 0], allc[:, 1]] = True
        return cls(occ, (ox, oy), res)

    def occupied(self, xy: FloatArray) -> BoolArray:
        """Whether the cells of points ``(..., 2)`` are occupied (outside the grid: free)."""
        q = xy - self._origin
        q /= self.resolution_m
        np.rint(q, out=q)
        q += 1.0
        np.maximum(q, 0.0, out=q)
        np.minimum(q, self._lim, out=q)
        qi = q.astype(np.int64)
        flat = qi[..., 1] * self._nx
        flat += qi[..., 0]
        out: BoolArray = self._flat[flat]
        return out

    def blocked(
        self, start: FloatArray, end: FloatArray, *, lookahead: float = 7.0, samples: int = 5, escape: bool = True
    ) -> BoolArray:
        """Whether the moves ``start -> end`` ((M, 2) each) are blocked (see the module
        docstring): samples at ``k / samples`` (k = 1..samples) of ``lookahead * (end -
        start)`` from ``start``."""
        ratios = _ratios(samples, lookahead)
        probe = (end - start)[:, None, :] * ratios
        probe += start[:, None, :]
        occ = self.occupied(probe)  # (M, samples)
        hit: BoolArray = np.logical_or.reduce(occ, axis=1)
        if not escape:
            return hit
        inside = self.occupied(start)
        if not inside.any():
            return hit
        free = ~occ
        has_free = free.any(axis=1)
        first_free = np.argmax(free, axis=1)
        reenter = (occ & (np.arange(samples)[None, :] > first_free[:, None])).any(axis=1)
        out: BoolArray = np.where(inside, ~has_free | reenter, hit)
        return out
