"""followbench: a benchmark framework for robot person-following motion planners.

``import followbench`` is cheap and discovers no plugins; the registry loads entry
points only when the CLI or the runner asks (:func:`followbench.plugins.get_registry`).
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
