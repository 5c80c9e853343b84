"""Stable import path of :mod:`followbench_planners.common.tracking` (its home since the family layout).

``followbench_planners.tracking`` *is* that module (the same object in ``sys.modules``), so
imports, attributes and monkeypatching behave exactly as before the move.
"""

import sys

from followbench_planners.common import tracking as _module

sys.modules[__name__] = _module
