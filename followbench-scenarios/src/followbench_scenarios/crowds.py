"""Dynamic-crowd scenes (paper Sec. III-B, Fig. "benchDynamicCrowds"; released ``dynamic_scenarios/config``).

30 x 30 m, no walls. The target walks from (8, 15) to (28, 15) (A* route, which is a
straight line; goal threshold 2.0 m as released). ``humans`` pedestrians (5..30; Table V)
start inside the central 10 x 10 m square [10, 20]^2 and walk the flow's routes:

* ``parallel``: start x in [11, 20], y in [10.8, 18.3]; walk along +x (with the target,
  probability ``with_flow``) or -x for 5..10 m;
* ``perpendicular``: start x in [11, 19], y in [11, 20]; walk along +y or -y for 5..10 m
  (``routes=released``: the release's own trial files, below);
* ``circular``: start on a circle of radius 5 m about (15, 15) at random angles (at least
  0.8 m apart), walk to the antipode;
* ``random``: start and goal uniform in [10, 20]^2, at least 3 m apart.

Humans then ``reverse`` by default (``after_last``), so the crowd stays dynamic for the
whole N_max = 2 N_min episode; ``stop`` reproduces the released code's frozen crowds.

``routes=released`` draws the crowds the way the release's pre-drawn trial files are distributed
(MedlarTea/follow-bench ``socialRPF/dynamic_scenarios/config/Normal{Perpendicular,Parallel,Crowd,
Circular}OrcaH*W0_back_*.yaml``; fitted on 120, 30, 30 and 10 files, docs/scenarios.md, "The
release's crowds"). In every scene the starts are at least 1.2 m apart and each person walks
straight to one goal:

* ``perpendicular``: starts uniform in [10, 20]^2; each walks along y towards the target's line
  y = 15, to a goal y uniform between 0.9 m from its start and the square's far edge
  (Kolmogorov-Smirnov p = 0.62 against that law);
* ``parallel``: starts x uniform in [10.6, 19.4], half of them with y in [15.6, 19.4] and half in
  [10.6, 14.4] (the band round the target's line is empty); +x or -x with equal odds, for a length
  uniform in [2, min(15, room)], room being the way to x = 29.4 or x = 0.6 (KS p = 0.97);
* ``random``: starts and goals uniform in [10.6, 19.4]^2, independent, goals 1.2 m apart and at
  least 0.9 m from their start;
* ``circular``: starts on a circle of radius 8 m (not 5) about (15, 15) at uniform angles (1.2 m
  chords apart), walking to the antipode; the target starts at (5, 15) instead of (8, 15), outside
  the circle.

The files' ``goal_threshold: 2.0`` does not stop anyone early: the fork's people walk their desired
velocity to within 0.1 m of the last goal whatever the threshold (``desired_omni_vel``; the
threshold only raises ``arrive_flag``), as ours do.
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


#: The release's trial files: the smallest distance between two starts of one file (1.19-1.21 m
#: in every scene, coordinates rounded to 1 cm).
RELEASED_START_GAP_M = 1.2
#: The shortest walk of the released Perpendicular Crossing (0.90 m over 2350 people) and random crowd.
RELEASED_MIN_WALK_M = 0.9
#: The square the released parallel and random crowds are drawn in (x and y uniform on it: KS p 0.38-0.84).
RELEASED_SQUARE = (10.6, 19.4)
#: Released parallel crossing: the two y bands and the walk lengths (m), goals inside x in [0.6, 29.4].
RELEASED_PARALLEL_BANDS = ((15.6, 19.4), (10.6, 14.4))
RELEASED_PARALLEL_WALK = (2.0, 15.0)
RELEASED_PARALLEL_X = (0.6, 29.4)
#: Released circular crossing: circle radius and the target's start (robot 1.5 m behind it).
RELEASED_CIRCLE_RADIUS_M = 8.0
RELEASED_CIRCULAR_TARGET_START = (5.0, 15.0)


def _spaced(p: tuple[float, float], taken: list[tuple[float, float]], gap: float = RELEASED_START_GAP_M) -> bool:
    return all(math.hypot(p[0] - q[0], p[1] - q[1]) >= gap for q in taken)


def _released_start(
    placer: Placer,
    rng: np.random.Generator,
    draw: Any,
    starts: list[tuple[float, float]],
    what: str,
) -> tuple[float, float]:
    """A start drawn with ``draw(rng)``, valid for ``placer`` and 1.2 m from ``starts`` (recorded)."""
    for _ in range(placer.attempts):
        x, y = draw(rng)
        p = (float(x), float(y))
        if _spaced(p, starts) and placer.start_ok(p):
            placer.add_person(p)
            starts.append(p)
            return p
    raise WorldSpecError(
        f"{what} (routes=released): no start at least {RELEASED_START_GAP_M} m from the others in "
        f"{placer.attempts} attempts (too many people for the square?)"
    )


def routes_param() -> ParamSpec:
    """The ``routes`` parameter of the crowd scenes that model the release's trial files."""
    return ParamSpec(
        name="routes",
        type="str",
        default="followbench",
        choices=("followbench", "released"),
        help="crowd routes: followbench (the scene's documented generator) or released (drawn as the "
        "release's pre-drawn trial files are distributed; docs/scenarios.md)",
        released="released",
        keyed_at_default=False,  # added after stores of these scenes existed (followbench.bench.jobs)
    )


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

    def released_routes(
        self, n: int, placer: Placer, rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """:meth:`human_routes` with ``routes=released``: drawn as the release's trial files are."""
        raise NotImplementedError

    def released_n_min(self, params: Mapping[str, Any]) -> int | None:
        return released_value(RELEASED_N_MIN.get(self.name, {}), str(params["crowd"]), int(params["humans"]))

    def target_start(self, params: Mapping[str, Any]) -> tuple[float, float]:
        """Where the target starts (it walks to (28, 15))."""
        return TARGET_START

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        start = self.target_start(params)
        target = person(0, start, (TARGET_GOAL,), goal_threshold_m=2.0, after_last="stop", yields_to_robot=False)
        placer = Placer(bounds=BOUNDS, obstacles=(), target_xy=start, target_heading=0.0, rng=rng)
        placer.add_person(start, target.radius)
        n = int(params["humans"])
        if params.get("routes") == "released":
            routes = self.released_routes(n, placer, rng)
        else:
            routes = self.human_routes(n, placer, params, rng)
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
            help="fraction of pedestrians walking with the target (+x; routes=released: 0.5, as the release's files)",
        ),
        routes_param(),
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

    def released_routes(
        self, n: int, placer: Placer, rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        starts: list[tuple[float, float]] = []
        out = []
        lo_x, hi_x = RELEASED_PARALLEL_X
        for i in range(n):
            band = RELEASED_PARALLEL_BANDS[0 if i < (n + 1) // 2 else 1]  # the files: first half above y = 15

            def in_band(g: np.random.Generator, b: tuple[float, float] = band) -> tuple[float, float]:
                return (g.uniform(*RELEASED_SQUARE), g.uniform(*b))

            p = _released_start(placer, rng, in_band, starts, f"parallel human {i}")
            sign = 1.0 if rng.random() < 0.5 else -1.0
            room = hi_x - p[0] if sign > 0 else p[0] - lo_x
            walk = rng.uniform(RELEASED_PARALLEL_WALK[0], min(RELEASED_PARALLEL_WALK[1], room))
            out.append((p, (p[0] + sign * float(walk), p[1])))
        return out


class Perpendicular(CrowdScenario):
    """Pedestrians crossing the target's path along +-y."""

    name = "perpendicular"
    summary = "Perpendicular crossing: 5-30 pedestrians walking along +-y across the target's path (paper III-B)"
    scenario_params = (*CrowdScenario.scenario_params, routes_param())

    def human_routes(
        self, n: int, placer: Placer, params: Mapping[str, Any], rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        out = []
        for i in range(n):
            s = placer.place_start(lambda g: (g.uniform(11.0, 19.0), g.uniform(11.0, 20.0)), f"human {i}")
            sign = 1.0 if rng.random() < 0.5 else -1.0
            out.append((s, (s[0], _clip(s[1] + sign * rng.uniform(5.0, 10.0)))))
        return out

    def released_routes(
        self, n: int, placer: Placer, rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        def square(g: np.random.Generator) -> tuple[float, float]:
            return (g.uniform(10.0, 20.0), g.uniform(10.0, 20.0))

        starts: list[tuple[float, float]] = []
        out = []
        for i in range(n):
            p = _released_start(placer, rng, square, starts, f"perpendicular human {i}")
            y = p[1]
            # towards the target's line y = 15: from 0.9 m past the start to the square's far edge
            if y < CENTRE[1]:
                gy = rng.uniform(y + RELEASED_MIN_WALK_M, 20.0)
            else:
                gy = rng.uniform(10.0, y - RELEASED_MIN_WALK_M)
            out.append((p, (p[0], float(gy))))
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
        routes_param(),
    )

    def target_start(self, params: Mapping[str, Any]) -> tuple[float, float]:
        return RELEASED_CIRCULAR_TARGET_START if params.get("routes") == "released" else TARGET_START

    def human_routes(
        self, n: int, placer: Placer, params: Mapping[str, Any], rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        return self._on_circle(n, self.radius_m, self.min_gap_m, placer, rng)

    def released_routes(
        self, n: int, placer: Placer, rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        return self._on_circle(n, RELEASED_CIRCLE_RADIUS_M, RELEASED_START_GAP_M, placer, rng)

    @staticmethod
    def _on_circle(
        n: int, r: float, gap_m: float, placer: Placer, rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        if n == 0:
            return []
        min_gap = 2.0 * math.asin(min(1.0, gap_m / (2.0 * r)))
        slack = 2.0 * math.pi - n * min_gap
        if slack <= 0:
            raise WorldSpecError(f"circular: {n} pedestrians do not fit on a {r} m circle {gap_m} m apart")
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
    scenario_params = (*CrowdScenario.scenario_params, routes_param())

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

    def released_routes(
        self, n: int, placer: Placer, rng: np.random.Generator
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        def square(g: np.random.Generator) -> tuple[float, float]:
            return (g.uniform(*RELEASED_SQUARE), g.uniform(*RELEASED_SQUARE))

        starts: list[tuple[float, float]] = []
        goals: list[tuple[float, float]] = []
        out = []
        for i in range(n):
            p = _released_start(placer, rng, square, starts, f"random human {i}")
            for _ in range(placer.attempts):
                x, y = square(rng)
                goal = (float(x), float(y))
                if math.hypot(goal[0] - p[0], goal[1] - p[1]) >= RELEASED_MIN_WALK_M and _spaced(goal, goals):
                    break
            else:
                raise WorldSpecError(f"random human {i} (routes=released): no goal 1.2 m from the others")
            goals.append(goal)
            out.append((p, goal))
        return out


CROWD_SCENARIOS: tuple[type[CrowdScenario], ...] = (Parallel, Perpendicular, Circular, RandomCrowd)

__all__ = ["CROWD_SCENARIOS", "RELEASED_N_MIN", "Circular", "CrowdScenario", "Parallel", "Perpendicular", "RandomCrowd"]
