"""The package's followbench plugin: registers every scenario lazily by versioned name."""

from __future__ import annotations

from typing import Any

from followbench.plugins import hookimpl

#: (versioned name, "module:attr", summary) of every scenario; kept literal so that
#: registering imports nothing but this module.
SCENARIOS: tuple[tuple[str, str, str], ...] = (
    ("two-triangle-v1", "followbench_scenarios.trajectories:TwoTriangle", "Target walks a bow-tie of two triangles"),
    ("two-square-v1", "followbench_scenarios.trajectories:TwoSquare", "Target walks two adjacent 10 m squares"),
    ("u-turn-v1", "followbench_scenarios.trajectories:UTurn", "Target walks 20 m, U-turns (3 m), walks back"),
    ("figure-eight-v1", "followbench_scenarios.trajectories:FigureEight", "Target walks a smooth figure-eight"),
    ("l-turn-30-v1", "followbench_scenarios.trajectories:LTurn30", "Target walks 20 m then turns back at 30 deg"),
    ("l-turn-45-v1", "followbench_scenarios.trajectories:LTurn45", "Target walks 20 m then turns back at 45 deg"),
    ("l-turn-60-v1", "followbench_scenarios.trajectories:LTurn60", "Target walks 20 m then turns at 60 deg"),
    ("back-and-forth-v1", "followbench_scenarios.trajectories:BackAndForth", "Target walks 10 m back and forth twice"),
    ("parallel-v1", "followbench_scenarios.crowds:Parallel", "Parallel crossing: pedestrians along +-x"),
    ("perpendicular-v1", "followbench_scenarios.crowds:Perpendicular", "Perpendicular crossing: pedestrians along +-y"),
    ("circular-v1", "followbench_scenarios.crowds:Circular", "Circular crossing: pedestrians to the antipode"),
    ("random-v1", "followbench_scenarios.crowds:RandomCrowd", "Random crowd in the central 10 x 10 m"),
    ("corridor-v1", "followbench_scenarios.layouts:Corridor", "Corridor with counter-flow (paper III-B)"),
    ("doorway-v1", "followbench_scenarios.layouts:Doorway", "Doorway in a wall with two-way flow (paper III-B)"),
    ("intersection-v1", "followbench_scenarios.layouts:Intersection", "Four-way intersection, crossing and turning"),
    ("cluttered-v1", "followbench_scenarios.layouts:Cluttered", "Cluttered room with random-walking pedestrians"),
    ("rotate-then-walk-v1", "followbench_scenarios.extras:RotateThenWalk", "Target turns in place, then leaves"),
    ("join-leave-crowd-v1", "followbench_scenarios.extras:JoinLeaveCrowd", "Target walks into a group and out"),
    ("elevator-v1", "followbench_scenarios.extras:Elevator", "Into an elevator car through a narrow door"),
)


@hookimpl
def followbench_register_scenarios(registry: Any) -> None:
    for name, target, summary in SCENARIOS:
        registry.register(name, target, summary=summary)
