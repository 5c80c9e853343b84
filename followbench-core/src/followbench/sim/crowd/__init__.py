"""Crowd models: ORCA (RVO2 semantics), social force, constant velocity.

Each implements :class:`followbench.protocols.CrowdModel`. Importing this package is
cheap: :data:`CROWD_MODELS` holds lazy ``"module:attr"`` targets for the plugin registry,
and :func:`make_crowd_model` imports the chosen model on demand.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from followbench.errors import UnknownNameError

if TYPE_CHECKING:  # pragma: no cover
    from followbench.protocols import CrowdModel

#: name -> ("module:attr", one-line summary), registered by ``followbench.plugins.builtin``.
CROWD_MODELS: dict[str, tuple[str, str]] = {
    "orca": (
        "followbench.sim.crowd.orca:OrcaCrowd",
        "ORCA (van den Berg 2011), RVO2 semantics, polygon obstacles; engines rvo2 (pyrvo) or numpy",
    ),
    "sfm": (
        "followbench.sim.crowd.sfm:SocialForceCrowd",
        "Social force model (Helbing & Molnar 1995) with the Follow-Bench appendix gains",
    ),
    "cv": (
        "followbench.sim.crowd.cv:ConstantVelocityCrowd",
        "Constant velocity: agents walk their preferred velocity, no interaction",
    ),
}


def make_crowd_model(name: str) -> CrowdModel:
    """A new, not yet reset, crowd model by name (``orca``, ``sfm`` or ``cv``)."""
    try:
        target, _ = CROWD_MODELS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(CROWD_MODELS))
        raise UnknownNameError(f"unknown crowd model {name!r} (known: {known})") from None
    module, attr = target.split(":")
    cls = getattr(importlib.import_module(module), attr)
    model: CrowdModel = cls()
    return model


__all__ = ["CROWD_MODELS", "make_crowd_model"]
