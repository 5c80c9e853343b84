"""Compiled kernels of the shared perception (numba, :func:`followbench_planners._jit.jit`:
cached on disk, exact IEEE arithmetic).

* :func:`dbscan_dense` <- ``perception._dbscan_dense_numpy``: the same labels (integers, by
  definition: sklearn's DBSCAN), from the same squared distances (``dx * dx + dy * dy`` with
  ``dx = x_i - x_j``, compared with ``eps * eps``), so the same neighbourhoods to the last bit.
* :func:`beam_intrusion` <- ``perception._beam_intrusion_numpy``: the same operations per point
  (two-term dot products summed left to right, as numpy's einsum sums them), bit for bit.

Each kernel is tested against its numpy definition (tests/planners/test_perf_equivalence.py), which
stays in the code. :func:`warm_up` compiles them (or loads them from the cache) once per process;
the obstacle extractor calls it when it is built (in a planner's ``reset``), so that no ``plan()``
pays for a compilation.
"""

from __future__ import annotations

import math

import numpy as np

from followbench.types import FloatArray, IntArray
from followbench_planners._jit import jit

__all__ = ["beam_intrusion", "dbscan_dense", "warm_up"]


@jit
def dbscan_dense(
    x: FloatArray, y: FloatArray, eps2: float, min_samples: int, labels: IntArray
) -> None:  # pragma: no cover - compiled
    """DBSCAN labels of the points (x, y) (n,) into ``labels`` (n,), ``-1`` noise: sklearn's rule
    and numbering. Core points: at least ``min_samples`` points (itself included) with
    ``d2 <= eps2``. Clusters are grown in index order from the first unlabelled core point, breadth
    first over core points; a border point keeps the first cluster that reaches it."""
    n = x.shape[0]
    adj = np.empty((n, n), np.bool_)
    deg = np.zeros(n, np.int64)
    for i in range(n):
        for j in range(n):
            dx = x[i] - x[j]
            dy = y[i] - y[j]
            a = dx * dx + dy * dy <= eps2
            adj[i, j] = a
            if a:
                deg[i] += 1
    stack = np.empty(n, np.int64)
    for i in range(n):
        labels[i] = -1
    c = 0
    for i in range(n):
        if labels[i] >= 0 or deg[i] < min_samples:
            continue
        labels[i] = c
        top = 0
        stack[top] = i
        top += 1
        while top > 0:
            top -= 1
            q = stack[top]
            for r in range(n):
                if adj[q, r] and labels[r] < 0:
                    labels[r] = c
                    if deg[r] >= min_samples:
                        stack[top] = r
                        top += 1
        c += 1


@jit
def beam_intrusion(
    rects: FloatArray,
    ox: float,
    oy: float,
    points: FloatArray,
    labels: IntArray,
    erode: float,
    depth: FloatArray,
    contains: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """``perception._beam_intrusion_numpy`` into ``depth`` (K,) and ``contains`` (K,)."""
    K = rects.shape[0]
    axes = np.empty((K, 2, 2))
    lens = np.empty((K, 2))
    ao = np.empty((K, 2))
    thin = np.empty(K, np.bool_)
    for k in range(K):
        x0 = rects[k, 0, 0]
        y0 = rects[k, 0, 1]
        rx = ox - x0
        ry = oy - y0
        inside = True
        for i in range(2):
            v = 1 if i == 0 else 3
            ax = rects[k, v, 0] - x0
            ay = rects[k, v, 1] - y0
            ln = math.sqrt(ax * ax + ay * ay)
            lens[k, i] = ln
            m = ln if ln > 1e-12 else 1e-12
            ax /= m
            ay /= m
            axes[k, i, 0] = ax
            axes[k, i, 1] = ay
            c = ax * rx + ay * ry
            ao[k, i] = c
            if not (c >= 0.0 and c <= ln):
                inside = False
        contains[k] = inside
        thin[k] = lens[k, 0] < 2.0 * erode or lens[k, 1] < 2.0 * erode
        depth[k] = 0.0
    for n in range(points.shape[0]):
        k = labels[n]
        if k < 0:
            continue
        px = points[n, 0]
        py = points[n, 1]
        qx = px - rects[k, 0, 0]
        qy = py - rects[k, 0, 1]
        lam_in = -math.inf
        lam_out = math.inf
        for i in range(2):
            c0 = ao[k, i]
            d = (axes[k, i, 0] * qx + axes[k, i, 1] * qy) - c0
            if abs(d) < 1e-12:
                d = 1e-12
            l0 = (erode - c0) / d
            l1 = (lens[k, i] - erode - c0) / d
            lo = l0 if l0 < l1 else l1
            hi = l0 if l0 > l1 else l1
            if lo > lam_in:
                lam_in = lo
            if hi < lam_out:
                lam_out = hi
        if lam_in < 0.0:
            lam_in = 0.0
        if lam_out > 1.0:
            lam_out = 1.0
        gap = lam_out - lam_in
        if gap < 0.0:
            gap = 0.0
        val = 0.0 if thin[k] else gap * math.hypot(px - ox, py - oy)
        if val > depth[k]:
            depth[k] = val


_WARM = False


def warm_up() -> None:
    """Compile (or load from the cache) every kernel with the argument types used; once per process."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    z = np.zeros(3)
    dbscan_dense(z, z, 0.25, 2, np.empty(3, np.int64))
    rect = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]])
    beam_intrusion(
        rect, 2.0, 0.5, np.array([[1.0, 0.5]]), np.zeros(1, np.int64), 0.035, np.empty(1), np.empty(1, np.bool_)
    )
