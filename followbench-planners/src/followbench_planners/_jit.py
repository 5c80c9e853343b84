"""The one way this package compiles a kernel with numba (``followbench_planners.mpc._kernels``,
``followbench_planners.common._kernels``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

from numba import njit

__all__ = ["jit"]

_F = TypeVar("_F", bound=Callable[..., Any])


def jit(f: _F) -> _F:
    """Every kernel: cached on disk, exact IEEE arithmetic (no fast-math), numpy's error model
    (x / 0 is inf, no exception), the GIL released. Where numba finds no writable cache location
    (neither beside the module nor its user-wide cache directory) it compiles in memory instead."""
    try:
        return cast(_F, njit(cache=True, fastmath=False, error_model="numpy", nogil=True)(f))
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return cast(_F, njit(cache=False, fastmath=False, error_model="numpy", nogil=True)(f))
