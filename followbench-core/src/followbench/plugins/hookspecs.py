"""Hook specifications of the ``followbench`` pluggy project.

A plugin is a module (named by an entry point in the ``followbench`` group) that
implements some of these hooks with :data:`followbench.plugins.hookimpl`. Each hook
receives a registry and calls ``registry.register(name, target, summary=...)`` where
``target`` is a lazy ``"module:attr"`` reference: nothing is imported until it is used.

Example (the whole plugin module of a planner package)::

    from followbench.plugins import hookimpl

    @hookimpl
    def followbench_register_planners(registry):
        registry.register("myplanner", "followbench_myplanner.planner:MyPlanner",
                          summary="Pursuit of the following point with obstacle braking")
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:  # pragma: no cover
    from followbench.plugins.registry import KindRegistrar

PROJECT = "followbench"
hookspec = pluggy.HookspecMarker(PROJECT)


@hookspec
def followbench_register_planners(registry: KindRegistrar) -> None:
    """Register planner classes (or factories) by name."""


@hookspec
def followbench_register_scenarios(registry: KindRegistrar) -> None:
    """Register scenario classes by versioned name (``corridor-v1``)."""


@hookspec
def followbench_register_metrics(registry: KindRegistrar) -> None:
    """Register metric classes by name."""


@hookspec
def followbench_register_crowd_models(registry: KindRegistrar) -> None:
    """Register crowd models (``orca``, ``sfm``, ``cv``) by name."""


@hookspec
def followbench_register_simulators(registry: KindRegistrar) -> None:
    """Register simulators by name (core provides ``reference``)."""
