"""The plugin system: a pluggy project named ``followbench`` whose plugins are found
through the ``followbench`` entry-point group.

Nothing here imports a plugin at ``import followbench`` time; :func:`get_registry`
discovers them on first use.
"""

from __future__ import annotations

import pluggy

from followbench.plugins.hookspecs import PROJECT

hookimpl = pluggy.HookimplMarker(PROJECT)

__all__ = ["get_registry", "hookimpl", "reset_registry"]


def get_registry():  # type: ignore[no-untyped-def]
    """The process-wide registry, discovering plugins on first call."""
    from followbench.plugins.registry import get_registry as _get

    return _get()


def reset_registry() -> None:
    """Forget the discovered plugins (tests; after installing a package at runtime)."""
    from followbench.plugins.registry import reset_registry as _reset

    _reset()
