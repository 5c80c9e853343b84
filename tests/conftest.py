"""Loaded before every test module: ``import followbench`` comes first, so that its portable
numerics (:mod:`followbench._numerics`) apply to numpy in the test process as they do in ``fb``
(a test module importing numpy first would otherwise decide it)."""

from __future__ import annotations

import followbench  # noqa: F401  (imported for its effect: before numpy)
from followbench import _numerics


def pytest_report_header() -> str:
    return f"followbench numerics: {_numerics.status()}"
