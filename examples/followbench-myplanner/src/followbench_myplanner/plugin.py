"""The plugin module named by the entry point: it only registers, lazily."""

from followbench.plugins import hookimpl


@hookimpl
def followbench_register_planners(registry):  # type: ignore[no-untyped-def]
    registry.register(
        "myplanner",
        "followbench_myplanner.planner:PursuitPlanner",
        summary="Pure pursuit of the following point with obstacle braking (example plugin)",
    )
