"""Compiled kernels of the shared perception (numba, :func:`followbench_planners._jit.jit`:
cached on disk, exact IEEE arithmetic).

* :func:`dbscan_dense` <- ``perception._dbscan_dense_numpy``: the same labels (integers, by
  definition: sklearn's DBSCAN), from the same squared distances (``dx * dx + dy * dy`` with
  ``dx = x_i - x_j``, compared with ``eps * eps``), so the same neighbourhoods to the last bit.

Each kernel is tested against its numpy definition (tests/planners/test_perf_equivalence.py), which
stays in the code. :func:`warm_up` compiles them (or loads them from the cache) once per process;
the obstacle extractor calls it when it is built (in a planner's ``reset``), so that no ``plan()``
pays for a compilation.
"""

from __future__ import annotations

import numpy as np

from followbench.types import FloatArray, IntArray
from followbench_planners._jit import jit

__all__ = ["dbscan_dense", "warm_up"]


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


_WARM = False


def warm_up() -> None:
    """Compile (or load from the cache) every kernel with the argument types used; once per process."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    z = np.zeros(3)
    dbscan_dense(z, z, 0.25, 2, np.empty(3, np.int64))
