"""The one way this package compiles a kernel with numba (``followbench_planners.mpc._kernels``,
``followbench_planners.common._kernels``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit

__all__ = ["jit", "kernel_array"]

_F = TypeVar("_F", bound=Callable[..., Any])


def jit(f: _F) -> _F:
    """Every kernel: cached on disk, exact IEEE arithmetic (no fast-math), numpy's error model
    (x / 0 is inf, no exception), the GIL released. Where numba finds no writable cache location
    (neither beside the module nor its user-wide cache directory) it compiles in memory instead."""
    try:
        return cast(_F, njit(cache=True, fastmath=False, error_model="numpy", nogil=True)(f))
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return cast(_F, njit(cache=False, fastmath=False, error_model="numpy", nogil=True)(f))


def kernel_array(a: Any, dtype: Any = float) -> np.ndarray:
    """``a`` as a C-contiguous, writable array of ``dtype``, copied only where it is not one: a compiled
    kernel has one signature per array type, and read-only arrays (the perceived obstacles are frozen)
    are another type, which would be compiled on first use, inside ``plan()``."""
    out: np.ndarray = np.ascontiguousarray(a, dtype=dtype)
    return out if out.flags.writeable else out.copy()
