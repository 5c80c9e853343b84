"""Dynamic-crowd scenes (paper Sec. III-B, Fig. "benchDynamicCrowds"; released ``dynamic_scenarios/config``).

30 x 30 m, no walls. The target walks from (8, 15) to (28, 15) (A* route, which is a
straight line; goal threshold 2.0 m as released). ``humans`` pedestrians (5..30; Table V)
start inside the central 10 x 10 m square [10, 20]^2 and walk the flow's routes:

* ``parallel``: start x in [11, 20], y in [10.8, 18.3]; walk along +x (with the target,
  probability ``with_flow``) or -x for 5..10 m;
* ``perpendicular``: start x in [11, 19], y in [11, 20]; walk along +y or -y for 5..10 m;
* ``circular``: start on a circle of radius 5 m about (15, 15) at random angles (at least
  0.8 m apart), walk to the antipode;
* ``random``: start and goal uniform in [10, 20]^2, at least 3 m apart.

Humans then ``reverse`` by default (``after_last``), so the crowd stays dynamic for the
whole N_max = 2 N_min episode; ``stop`` reproduces the released code's frozen crowds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from followbench.errors import WorldSpecError
from followbench.params import ParamSpec
from followbench.scenario import (
    Layout,
    Placer,
    ScenarioBase,
    after_last_param,
    humans_param,
    person,
    released_value,
)

BOUNDS = (0.0, 0.0, 30.0, 30.0)
TARGET_START = (8.0, 15.0)
TARGET_GOAL = (28.0, 15.0)
CENTRE = (15.0, 15.0)

#: Released N_min (steps) per (crowd model, humans): the ``-m`` values of the released eval configs
#: (MedlarTea/follow-bench ``socialRPF/example/robot_person_following/evaluate_scripts/``
#: ``config_dynamic_crowd_eval.yaml`` for ORCA, ``config_dynamic_crowd_sfm_eval1.yaml`` for SFM).
_H = (5, 10, 15, 20, 25, 30)
RELEASED_N_MIN: dict[str, dict[tuple[str, int], int]] = {
    "circular": {
        **dict(zip((("orca", h) for h in _H), (80, 95, 107, 112, 121, 128), strict=True)),
        **dict(zip((("sfm", h) for h in _H), (86, 113, 155, 118, 162, 201), strict=True)),
    },
    "random": {
        **dict(zip((("orca", h) for h in _H), (76, 82, 89, 98, 108, 116), strict=True)),
        **dict(zip((("sfm", h) for h in _H), (75, 90, 98, 112, 126, 146), strict=True)),
    },
    "parallel": {
        **dict(zip((("orca", h) for h in _H), (72, 77, 74, 76, 77, 80), strict=True)),
        **dict(zip((("sfm", h) for h in _H), (65, 69, 74, 82, 89, 97), strict=True)),
    },
    "perpendicular": {
        **dict(zip((("orca", h) for h in _H), (76, 84, 89, 99, 106, 112), strict=True)),
        **dict(zip((("sfm", h) for h in _H), (74, 88, 101, 116, 127, 145), strict=True)),
    },
}


class CrowdScenario(ScenarioBase):
    """Base of the four dynamic-crowd scenes: subclasses implement :meth:`human_route`."""

    family: ClassVar[str] = "crowd"
    scenario_params: ClassVar[tuple[ParamSpec, ...]] = (
        humans_param(20, 0, 40, "pedestrians in the central 10 x 10 m square (Table V: 5..30; 20 in Dynamic(F))"),
        after_last_param("reverse"),
    )

    def human_routes(
        self, n: int, placer: Placer, params: Mapping[str, Any], rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """(start, goal) of each of the ``n`` humans; starts placed with ``placer``."""
        raise NotImplementedError

    def released_n_min(self, params: Mapping[str, Any]) -> int | None:
        return released_value(RELEASED_N_MIN.get(self.name, {}), str(params["crowd"]), int(params["humans"]))

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        target = person(0, TARGET_START, (TARGET_GOAL,), goal_threshold_m=2.0, after_last="stop", yields_to_robot=False)
        placer = Placer(bounds=BOUNDS, obstacles=(), target_xy=TARGET_START, target_heading=0.0, rng=rng)
        placer.add_person(TARGET_START, target.radius)
        routes = self.human_routes(int(params["humans"]), placer, params, rng)
        humans = tuple(person(i + 1, s, (g,), after_last=params["after_last"]) for i, (s, g) in enumerate(routes))
        return Layout(
            bounds=BOUNDS,
            obstacles=(),
            target=target,
            target_heading=0.0,
            humans=humans,
            safe_dist=0.5,
            route_inflation_m=0.7,
        )


def _clip(v: float, lo: float = 1.0, hi: float = 29.0) -> float:
    return min(max(v, lo), hi)


class Parallel(CrowdScenario):
    """Pedestrians walking along the target's direction (mostly with it, some against)."""

    name = "parallel"
    summary = "Parallel crossing: 5-30 pedestrians walking along +-x through the centre (paper III-B)"
    scenario_params = (
        *CrowdScenario.scenario_params,
        ParamSpec(
            name="with_flow",
            type="float",
            default=0.7,
            low=0.0,
            high=1.0,
            help="fraction of pedestrians walking with the target (+x); released: most",
        ),
    )

    def human_routes(
        self, n: int, placer: Placer, params: Mapping[str, Any], rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        out = []
        for i in range(n):
            s = placer.place_start(lambda g: (g.uniform(11.0, 20.0), g.uniform(10.8, 18.3)), f"human {i}")
            sign = 1.0 if rng.random() < params["with_flow"] else -1.0
            out.append((s, (_clip(s[0] + sign * rng.uniform(5.0, 10.0)), s[1])))
        return out


class Perpendicular(CrowdScenario):
    """Pedestrians crossing the target's path along +-y."""

    name = "perpendicular"
    summary = "Perpendicular crossing: 5-30 pedestrians walking along +-y across the target's path (paper III-B)"

    def human_routes(
        self, n: int, placer: Placer, params: Mapping[str, Any], rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        out = []
        for i in range(n):
            s = placer.place_start(lambda g: (g.uniform(11.0, 19.0), g.uniform(11.0, 20.0)), f"human {i}")
            sign = 1.0 if rng.random() < 0.5 else -1.0
            out.append((s, (s[0], _clip(s[1] + sign * rng.uniform(5.0, 10.0)))))
        return out


class Circular(CrowdScenario):
    """Pedestrians on a 5 m circle walking to the antipode (all cross the centre)."""

    name = "circular"
    summary = "Circular crossing: 5-30 pedestrians on a 5 m circle walking to the antipode (paper III-B)"
    radius_m: ClassVar[float] = 5.0
    min_gap_m: ClassVar[float] = 0.8
    # at most 39 people fit on the 5 m circle 0.8 m apart (2 pi / (2 asin(0.08)) = 39.2):
    # the declared range is what the generator can build
    scenario_params = (
        humans_param(
            20,
            0,
            math.ceil(2.0 * math.pi / (2.0 * math.asin(min_gap_m / (2.0 * radius_m)))) - 1,
            "pedestrians on the circle (Table V: 5..30; at most 39 fit 0.8 m apart)",
        ),
        after_last_param("reverse"),
    )

    def human_routes(
        self, n: int, placer: Placer, params: Mapping[str, Any], rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        if n == 0:
            return []
        r = self.radius_m
        min_gap = 2.0 * math.asin(min(1.0, self.min_gap_m / (2.0 * r)))
        slack = 2.0 * math.pi - n * min_gap
        if slack <= 0:
            raise WorldSpecError(f"circular: {n} pedestrians do not fit on a {r} m circle {self.min_gap_m} m apart")
        # uniformly random angles with a minimum spacing: random spacings (Dirichlet) + min gap
        gaps = min_gap + slack * rng.dirichlet(np.ones(n))
        angles = rng.uniform(0.0, 2.0 * math.pi) + np.concatenate(([0.0], np.cumsum(gaps[:-1])))
        order = rng.permutation(n)
        out = []
        for i, k in enumerate(order):
            a = float(angles[k])
            s = (CENTRE[0] + r * math.cos(a), CENTRE[1] + r * math.sin(a))
            if not placer.start_ok(s):
                raise WorldSpecError(f"circular: human {i} start ({s[0]:.2f}, {s[1]:.2f}) is not free")
            placer.add_person(s)
            out.append((s, (2.0 * CENTRE[0] - s[0], 2.0 * CENTRE[1] - s[1])))
        return out


class RandomCrowd(CrowdScenario):
    """Pedestrians walking between uniformly random points of the central square."""

    name = "random"
    summary = "Random crowd: 5-30 pedestrians between random points of the central 10 x 10 m (paper III-B)"

    def human_routes(
        self, n: int, placer: Placer, params: Mapping[str, Any], rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        out = []
        for i in range(n):
            s = placer.place_start(lambda g: (g.uniform(10.0, 20.0), g.uniform(10.0, 20.0)), f"human {i}")
            for _ in range(200):
                goal = (float(rng.uniform(10.0, 20.0)), float(rng.uniform(10.0, 20.0)))
                if math.hypot(goal[0] - s[0], goal[1] - s[1]) >= 3.0:
                    break
            out.append((s, goal))
        return out


CROWD_SCENARIOS: tuple[type[CrowdScenario], ...] = (Parallel, Perpendicular, Circular, RandomCrowd)

__all__ = ["CROWD_SCENARIOS", "RELEASED_N_MIN", "Circular", "CrowdScenario", "Parallel", "Perpendicular", "RandomCrowd"]
