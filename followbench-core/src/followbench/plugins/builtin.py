"""Core's own contributions, registered through the same hooks as any plugin.

Targets are lazy strings: listing them imports nothing heavy.
"""

from __future__ import annotations

from followbench.plugins import hookimpl
from followbench.plugins.registry import KindRegistrar


@hookimpl
def followbench_register_simulators(registry: KindRegistrar) -> None:
    registry.register(
        "reference",
        "followbench.sim.simulator:ReferenceSimulator",
        summary="Reference 2D simulator: diff-drive robot, exact LiDAR, analytic occlusion, crowds",
    )
    registry.register(
        "released-sensing",
        "followbench.sim.simulator:StaleSensingSimulator",
        summary="The reference simulator with the released sensing order: people sensed one step late",
    )
    registry.register(
        "released-contact",
        "followbench.sim.simulator:ContactFreezeSimulator",
        summary="The reference simulator with the released contact rule: people freeze on contact",
    )
    registry.register(
        "released-sim",
        "followbench.sim.simulator:ReleasedSimulator",
        summary="The reference simulator with the released sensing order and contact rule",
    )


@hookimpl
def followbench_register_crowd_models(registry: KindRegistrar) -> None:
    from followbench.sim.crowd import CROWD_MODELS

    for name, (target, summary) in CROWD_MODELS.items():
        registry.register(name, target, summary=summary)


@hookimpl
def followbench_register_metrics(registry: KindRegistrar) -> None:
    from followbench.metrics import BUILTIN_METRICS

    for name, target, summary in BUILTIN_METRICS:
        registry.register(name, target, summary=summary)
