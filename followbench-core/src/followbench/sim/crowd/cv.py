"""Constant-velocity crowds: each agent walks its preferred velocity, with no interaction.

The velocity change per step is clipped to ``a_max * dt`` and the speed to ``v_max``;
nobody avoids anybody (useful as a baseline and for scripted trajectories).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from followbench.errors import FollowbenchError
from followbench.params import ParamSpec, resolve_params
from followbench.sim.crowd._common import VelocityLimits, agent_arrays
from followbench.types import AgentSpec, FloatArray


class ConstantVelocityCrowd:
    """Agents follow their preferred velocities (acceleration- and speed-limited)."""

    name: ClassVar[str] = "cv"
    params: ClassVar[tuple[ParamSpec, ...]] = ()

    def __init__(self) -> None:
        self._ready = False

    def reset(
        self,
        agents: Sequence[AgentSpec],
        segments: FloatArray,
        circles: FloatArray,
        params: Mapping[str, Any],
        dt_s: float,
        rng: np.random.Generator,
    ) -> None:
        """Set up for an episode; the static world and ``rng`` are unused."""
        resolve_params(self.params, params, "crowd model 'cv'")
        for a in agents:
            if a.overrides:
                resolve_params(self.params, dict(a.overrides), f"crowd model 'cv' (agent {a.id} overrides)")
        _, self._vmax, self._amax = agent_arrays(agents)
        self._dt = float(dt_s)
        self._limits = VelocityLimits(self._vmax, self._amax, self._dt)
        self._ready = True

    def step(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        pref_velocities: FloatArray,
        robot: FloatArray,
        reacts_to_robot: np.ndarray,
    ) -> FloatArray:
        """New velocities (N, 2) m/s: the preferred ones, limited."""
        if not self._ready:
            raise FollowbenchError("crowd model 'cv': step() called before reset()")
        vel = np.asarray(velocities, dtype=float).reshape(-1, 2)
        pref = np.asarray(pref_velocities, dtype=float).reshape(-1, 2)
        return self._limits(vel, pref)
