"""Entry point of the ``fb-misbehaving`` test plugin: one toy scenario and the misbehaving
planner (``mb``, its misbehaviour chosen by the ``how`` parameter)."""

from __future__ import annotations

from followbench.plugins import hookimpl


@hookimpl
def followbench_register_planners(registry):  # type: ignore[no-untyped-def]
    registry.register("mb", "fb_misbehaving.planners:Misbehaving", summary="misbehaves as its 'how' parameter says")
    registry.register("mb-steady", "fb_misbehaving.planners:Steady", summary="a well-behaved chunk-mate")
    registry.register("mb-slow", "fb_misbehaving.planners:Slow", summary="20 ms per call")
    registry.register("mb-printer", "fb_misbehaving.planners:Printer", summary="prints everywhere, to fd 1 too")


@hookimpl
def followbench_register_scenarios(registry):  # type: ignore[no-untyped-def]
    registry.register("mb-walk-v1", "fb_misbehaving.scenario:Walk", summary="the target walks +x; 40 steps")
