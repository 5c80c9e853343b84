"""followbench-scenarios: the 16 Follow-Bench scenario types (and three beyond the paper)
as seeded generators, plus the paper's experiment suites (``followbench_scenarios/suites``).

Scenarios register through the ``followbench`` entry point (:mod:`followbench_scenarios.plugin`)
as ``<name>-v<version>``; build one with :func:`followbench.scenario.build_instance`.
"""

from __future__ import annotations

from followbench_scenarios.crowds import CROWD_SCENARIOS
from followbench_scenarios.extras import EXTRA_SCENARIOS
from followbench_scenarios.layouts import LAYOUT_SCENARIOS
from followbench_scenarios.trajectories import TRAJECTORY_SCENARIOS

__version__ = "0.1.0"

#: The 16 scenario types of the paper, in its order (trajectories, crowds, layouts).
PAPER_SCENARIOS = (*TRAJECTORY_SCENARIOS, *CROWD_SCENARIOS, *LAYOUT_SCENARIOS)
#: Every scenario this package provides.
ALL_SCENARIOS = (*PAPER_SCENARIOS, *EXTRA_SCENARIOS)

__all__ = ["ALL_SCENARIOS", "PAPER_SCENARIOS", "__version__"]
