"""Per-episode random streams.

One integer seed gives independent ``numpy.random.Generator`` streams for each
component, so that every planner meets the same crowd for the same seed, and back and
side episodes of one seed share the same scenario instance:

* ``scenario``: the scenario generator's ``build`` (routes, obstacle placement);
* ``crowd``: the crowd model and route follower (e.g. new goals, SFM noise);
* ``sensor``: LiDAR noise and dropout;
* ``planner``: passed to ``Planner.reset``.

Streams are derived with ``SeedSequence(seed).spawn`` in a fixed order; adding a
stream appends to the end so existing streams never change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_STREAMS = ("scenario", "crowd", "sensor", "planner")


@dataclass(frozen=True, slots=True)
class Streams:
    scenario: np.random.Generator
    crowd: np.random.Generator
    sensor: np.random.Generator
    planner: np.random.Generator


def streams(seed: int) -> Streams:
    """The episode's generators for ``seed`` (a non-negative integer)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    children = np.random.SeedSequence(int(seed)).spawn(len(_STREAMS))
    return Streams(*(np.random.default_rng(c) for c in children))


def stream(seed: int, name: str) -> np.random.Generator:
    """One named stream of :func:`streams` (``scenario``, ``crowd``, ``sensor``, ``planner``)."""
    return getattr(streams(seed), name)  # type: ignore[no-any-return]
