"""Stable import path of :mod:`followbench_planners.reactive.dwa_traj` (its home since the family layout).

``followbench_planners.dwa_traj`` *is* that module (the same object in ``sys.modules``), so
imports, attributes and monkeypatching behave exactly as before the move.
"""

import sys

from followbench_planners.reactive import dwa_traj as _module

sys.modules[__name__] = _module
