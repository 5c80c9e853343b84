"""followbench plugin of the example pack (named by the ``followbench`` entry point)."""

from __future__ import annotations

from typing import Any

from followbench.plugins import hookimpl


@hookimpl
def followbench_register_scenarios(registry: Any) -> None:
    # lazy "module:attr" target: nothing is imported until the scenario is used
    registry.register(
        "hospital-ward-v1",
        "followbench_hospital.ward:HospitalWard",
        summary="Hospital ward: follow a nurse along a hallway into a patient room",
    )
