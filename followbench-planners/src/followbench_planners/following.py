"""Stable import path of :mod:`followbench_planners.common.following` (its home since the family layout).

``followbench_planners.following`` *is* that module (the same object in ``sys.modules``), so
imports, attributes and monkeypatching behave exactly as before the move.
"""

import sys

from followbench_planners.common import following as _module

sys.modules[__name__] = _module
