"""The four public contracts: Planner, Scenario, Simulator, Metric (plus CrowdModel).

These are :class:`typing.Protocol` classes: a plugin need not inherit from anything.
Conformance is checked explicitly (``followbench.testing``), never with ``isinstance``
on a runtime-checkable protocol (that only checks that attribute names exist).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np

from followbench.params import ParamSpec
from followbench.types import (
    AgentSpec,
    Command,
    FloatArray,
    Observation,
    PlannerContext,
    StepResult,
    WorldSpec,
)

if TYPE_CHECKING:  # pragma: no cover
    from followbench.episode import EpisodeLog
    from followbench.metrics.base import MetricContext


class Planner(Protocol):
    """A robot person-following motion planner.

    ``reset`` is called once per episode with what the robot knows about itself and
    its task, and a ``numpy.random.Generator`` (the planner's own stream: use it for any
    randomness, never the global state). ``plan`` is called once per 0.1 s step with what
    the robot senses and returns a velocity command. A planner must not read ground
    truth, the map or the wall clock; given the same rng it must be deterministic.

    Class attributes a planner may declare: ``name``, ``version`` and ``params``
    (a tuple of :class:`~followbench.params.ParamSpec`); the constructor then takes
    those parameters as keyword arguments.
    """

    def reset(self, context: PlannerContext, rng: np.random.Generator) -> None: ...

    def plan(self, obs: Observation) -> Command: ...


class Scenario(Protocol):
    """A scenario generator: declared parameters and a seeded ``build``.

    ``build(params, rng)`` returns an immutable :class:`~followbench.types.WorldSpec`.
    The same (params, seed) must give the same world; ``params`` has been validated
    against ``params_spec`` and completed with defaults before ``build`` is called.
    """

    name: ClassVar[str]
    version: ClassVar[int]
    params_spec: ClassVar[tuple[ParamSpec, ...]]

    def build(self, params: Mapping[str, Any], rng: np.random.Generator) -> WorldSpec: ...


class Simulator(Protocol):
    """Steps a world. Ground truth stays inside; planners get observations only."""

    def reset(self, world: WorldSpec, seed: int) -> StepResult: ...

    def step(self, v: float, w: float) -> StepResult: ...


class CrowdModel(Protocol):
    """Moves people: given their state and preferred velocities, the new velocities.

    ``reset`` receives the agents, the static world (segments of every obstacle edge,
    shape (M, 2, 2), and circles (C, 3) as x, y, r) and the crowd rng.
    ``step`` receives positions (N, 2), velocities (N, 2), preferred velocities (N, 2),
    and the robot as a disk (x, y, vx, vy, r) with a mask of the agents that react to it;
    it returns the new velocities (N, 2) that respect each agent's speed and acceleration
    limits. The simulator integrates positions.
    """

    def reset(
        self,
        agents: Sequence[AgentSpec],
        segments: FloatArray,
        circles: FloatArray,
        params: Mapping[str, float | str],
        dt_s: float,
        rng: np.random.Generator,
    ) -> None: ...

    def step(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        pref_velocities: FloatArray,
        robot: FloatArray,
        reacts_to_robot: np.ndarray,
    ) -> FloatArray: ...


class Metric(Protocol):
    """A per-episode metric computed from an :class:`~followbench.episode.EpisodeLog`
    alone, so that it works on real-robot logs too."""

    name: ClassVar[str]
    unit: ClassVar[str]
    higher_is_better: ClassVar[bool | None]

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> Any: ...
