"""followbench: a benchmark framework for robot person-following motion planners.

``import followbench`` is cheap and discovers no plugins; the registry loads entry
points only when the CLI or the runner asks (:func:`followbench.plugins.get_registry`).
It does ask numpy, OpenBLAS and torch for their AVX2 kernels where that makes episodes
reproducible across machines (:mod:`followbench._numerics`; ``FB_NUMERICS=native`` does not).
"""

from __future__ import annotations

from followbench import _numerics

_numerics.pin()  # before anything imports numpy

__version__ = "0.1.0"

__all__ = ["__version__"]
