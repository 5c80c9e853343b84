"""Layout scenes with pedestrian flows (paper Sec. III-B, Fig. "benchTopographies"; released ``layout_scenarios/``).

Geometry follows the released maps; people's routes and (in the cluttered space) the
obstacles are drawn per seed. ``route_inflation_m`` matches the released A* dilation: a
k x k all-ones kernel on the 0.2 m grid grows obstacles by (k - 1) cells in total, i.e.
(k - 1) / 2 x 0.2 m per side: dialate 8 -> 0.7 m (corridor, clutter), 10 -> 0.9 m
(intersection), 12 -> 1.1 m (doorway).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from followbench.errors import WorldSpecError
from followbench.params import ParamSpec
from followbench.scenario import (
    Layout,
    Placer,
    ScenarioBase,
    after_last_param,
    boundary_walls,
    box,
    free_space,
    humans_param,
    person,
    rect,
    released_value,
)
from followbench.types import AgentSpec, PolygonObstacle, RobotSpec


class LayoutScenario(ScenarioBase):
    family: ClassVar[str] = "layout"
    #: Released N_min (steps) per (humans, size parameter) with ORCA crowds: the ``-m`` values of the
    #: released eval configs (MedlarTea/follow-bench ``socialRPF/example/robot_person_following/``
    #: ``evaluate_scripts/config_topography_*_eval.yaml``).
    released_n_min_table: ClassVar[dict[tuple[Any, ...], int]] = {}
    #: The scenario parameter that is the table's second key (width, gap, obstacles).
    size_param: ClassVar[str] = ""

    def released_n_min(self, params: Mapping[str, Any]) -> int | None:
        if params.get("crowd") != "orca":
            return None
        size = params[self.size_param]
        return released_value(self.released_n_min_table, int(params["humans"]), size)


# --------------------------------------------------------------------------- corridor


class Corridor(LayoutScenario):
    """40 x 10 m corridor of ``width``; the target walks its length against a counter-flow.

    Walls: two 40 m rectangles of thickness (10 - width) / 2 along the long sides.
    Target (8, 5) -> (38.5, 5). Humans start anywhere along the corridor (x in [1, 37]);
    a fraction ``with_flow`` (released: about 1/3) walk +x with the target, the others -x,
    over 10 m or more.
    """

    name = "corridor"
    summary = "Corridor (40 x 5.0-6.8 m) with counter-flow pedestrians (paper III-B)"
    inflation: ClassVar[float] = 0.7
    size_param = "width"
    released_n_min_table = {
        (4, 5.6): 204,
        (12, 5.6): 207,
        (20, 5.0): 221,
        (20, 5.6): 218,
        (20, 6.2): 220,
        (20, 6.8): 217,
        (28, 5.6): 234,
    }
    scenario_params = (
        ParamSpec(
            name="width",
            type="float",
            default=5.6,
            low=5.0,
            high=6.8,
            help="corridor width, m (Table V: 5.0, 5.6, 6.2, 6.8)",
        ),
        humans_param(20, 0, 40, "pedestrians in the corridor (Table V: 4, 12, 20, 28)"),
        ParamSpec(
            name="with_flow",
            type="float",
            default=1.0 / 3.0,
            low=0.0,
            high=1.0,
            help="fraction walking with the target (+x); released: about 1/3",
        ),
        after_last_param("reverse"),
    )

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        bounds = (0.0, 0.0, 40.0, 10.0)
        w = float(params["width"])
        t = (10.0 - w) / 2.0
        obstacles = (box(0.0, 0.0, 40.0, t, "wall-south"), box(0.0, 10.0 - t, 40.0, 10.0, "wall-north"))
        start, goal = (8.0, 5.0), (38.5, 5.0)
        target = person(0, start, (goal,), after_last="stop", yields_to_robot=False)
        placer = Placer(
            bounds=bounds, obstacles=obstacles, target_xy=start, target_heading=0.0, rng=rng, inflation=self.inflation
        )
        placer.add_person(start)
        ylo, yhi = t + self.inflation + 0.3, 10.0 - t - self.inflation - 0.3
        humans: list[AgentSpec] = []
        for i in range(int(params["humans"])):
            s = placer.place_start(lambda g: (g.uniform(1.0, 37.0), g.uniform(ylo, yhi)), f"human {i}")
            if rng.random() < params["with_flow"]:
                gx = rng.uniform(min(s[0] + 10.0, 39.0), 39.0)
            else:
                gx = rng.uniform(1.0, max(s[0] - 10.0, 1.0))
            g = placer.place_waypoint(lambda r: (gx, r.uniform(ylo, yhi)), s, f"human {i} goal")  # noqa: B023 (called at once)
            humans.append(person(i + 1, s, (g,), after_last=params["after_last"]))
        return Layout(
            bounds=bounds,
            obstacles=obstacles,
            target=target,
            target_heading=0.0,
            humans=tuple(humans),
            safe_dist=0.5,
            route_inflation_m=self.inflation,
        )


# --------------------------------------------------------------------------- intersection


class Intersection(LayoutScenario):
    """40 x 40 m four-way intersection of arms ``width`` wide (four square corner blocks).

    Target (8, 20) -> (38.5, 20) straight across. Humans start on a random arm and walk to
    the opposite arm (N-S / E-W crossings) or, with probability ``turning``, turn into a
    perpendicular arm through a waypoint near the centre (3 waypoints, as released).
    """

    name = "intersection"
    summary = "Four-way intersection (arms 4.2-6.0 m) with crossing and turning pedestrians (paper III-B)"
    inflation: ClassVar[float] = 0.9
    size_param = "width"
    released_n_min_table = {
        (2, 4.8): 202,
        (10, 4.8): 206,
        (18, 4.2): 211,
        (18, 4.8): 211,
        (18, 5.4): 211,
        (18, 6.0): 209,
        (26, 4.8): 225,
    }
    scenario_params = (
        ParamSpec(
            name="width",
            type="float",
            default=4.8,
            low=4.2,
            high=6.0,
            help="arm width, m (Table V: 4.2, 4.8, 5.4, 6.0)",
        ),
        humans_param(18, 0, 40, "pedestrians (Table V: 2, 10, 18, 26)"),
        ParamSpec(
            name="turning",
            type="float",
            default=1.0 / 3.0,
            low=0.0,
            high=1.0,
            help="fraction of pedestrians turning into a perpendicular arm",
        ),
        after_last_param("reverse"),
    )

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        bounds = (0.0, 0.0, 40.0, 40.0)
        w = float(params["width"])
        b = (40.0 - w) / 2.0
        obstacles = (
            box(0.0, 0.0, b, b, "block-sw"),
            box(0.0, 40.0 - b, b, 40.0, "block-nw"),
            box(40.0 - b, 0.0, 40.0, b, "block-se"),
            box(40.0 - b, 40.0 - b, 40.0, 40.0, "block-ne"),
        )
        start, goal = (8.0, 20.0), (38.5, 20.0)
        target = person(0, start, (goal,), after_last="stop", yields_to_robot=False)
        placer = Placer(
            bounds=bounds, obstacles=obstacles, target_xy=start, target_heading=0.0, rng=rng, inflation=self.inflation
        )
        placer.add_person(start)
        lat = w / 2.0 - self.inflation - 0.3
        # arm unit vectors from the centre: west, east, south, north
        arms = ((-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0))

        def arm_point(g: np.random.Generator, arm: int, near: float = w / 2.0 + 1.0) -> tuple[float, float]:
            ux, uy = arms[arm]
            d = g.uniform(near, 19.0)
            o = g.uniform(-lat, lat)
            return (20.0 + ux * d - uy * o, 20.0 + uy * d + ux * o)

        humans: list[AgentSpec] = []
        for i in range(int(params["humans"])):
            origin = int(rng.integers(4))
            s = placer.place_start(lambda g: arm_point(g, origin), f"human {i}")  # noqa: B023 (called at once)
            opposite = origin ^ 1
            if rng.random() < params["turning"]:
                dest = int(rng.choice([a for a in range(4) if a not in (origin, opposite)]))
                via = placer.place_waypoint(
                    lambda g: (20.0 + g.uniform(-lat, lat), 20.0 + g.uniform(-lat, lat)), s, f"human {i} turn"
                )
                wps: tuple[tuple[float, float], ...] = (via,)
            else:
                dest, wps = opposite, ()
            g_ = placer.place_waypoint(lambda g: arm_point(g, dest, 6.0), s, f"human {i} goal")  # noqa: B023 (called at once)
            humans.append(person(i + 1, s, (*wps, g_), after_last=params["after_last"]))
        return Layout(
            bounds=bounds,
            obstacles=obstacles,
            target=target,
            target_heading=0.0,
            humans=tuple(humans),
            safe_dist=0.4,
            route_inflation_m=self.inflation,
        )


# --------------------------------------------------------------------------- doorway


class Doorway(LayoutScenario):
    """40 x 20 m room split by a 0.4 m wall at y = 10 with a doorway of ``gap`` at x = 20.

    The target starts at (x0, 5) below the wall, facing +y, and walks through the door to
    (x1, 16), goal threshold 1.0 m (x0, x1 uniform in [14, 26] per seed). About 60 % of the
    humans (``with_flow``) walk the same way, the rest from the top room down; x uniform
    in [11, 31].
    """

    name = "doorway"
    summary = "Doorway (2.5-3.4 m gap in a wall) with two-way pedestrian flow (paper III-B)"
    inflation: ClassVar[float] = 1.1
    size_param = "gap"
    released_n_min_table = {
        (2, 2.8): 131,
        (6, 2.8): 127,
        (10, 2.5): 152,
        (10, 2.8): 162,
        (10, 3.1): 139,
        (10, 3.4): 155,
        (14, 2.8): 178,
    }
    scenario_params = (
        ParamSpec(
            name="gap",
            type="float",
            default=2.8,
            low=2.5,
            high=3.4,
            help="doorway width, m (Table V: 2.5, 2.8, 3.1, 3.4)",
        ),
        humans_param(10, 0, 30, "pedestrians (Table V: 2, 6, 10, 14)"),
        ParamSpec(
            name="with_flow",
            type="float",
            default=0.6,
            low=0.0,
            high=1.0,
            help="fraction walking with the target (bottom to top); released: about 60 %",
        ),
        after_last_param("reverse"),
    )

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        bounds = (0.0, 0.0, 40.0, 20.0)
        gap = float(params["gap"])
        half = (40.0 - gap) / 2.0
        obstacles = (box(0.0, 9.8, half, 10.2, "wall-west"), box(40.0 - half, 9.8, 40.0, 10.2, "wall-east"))
        x0, x1 = float(rng.uniform(14.0, 26.0)), float(rng.uniform(14.0, 26.0))
        start = (x0, 5.0)
        heading = 0.5 * math.pi
        target = person(0, start, ((x1, 16.0),), goal_threshold_m=1.0, after_last="stop", yields_to_robot=False)
        placer = Placer(
            bounds=bounds,
            obstacles=obstacles,
            target_xy=start,
            target_heading=heading,
            rng=rng,
            inflation=self.inflation,
        )
        placer.add_person(start)
        if not placer.reachable(start, (x1, 16.0)):
            raise WorldSpecError(f"doorway: a {gap} m door is closed on the route grid (inflation {self.inflation} m)")
        humans: list[AgentSpec] = []
        bottom, top = (4.0, 6.0), (14.0, 17.0)
        for i in range(int(params["humans"])):
            up = rng.random() < params["with_flow"]
            ys, yg = (bottom, top) if up else (top, bottom)
            s = placer.place_start(lambda g: (g.uniform(11.0, 31.0), g.uniform(*ys)), f"human {i}")  # noqa: B023 (called at once)
            g_ = placer.place_waypoint(lambda g: (g.uniform(11.0, 31.0), g.uniform(*yg)), s, f"human {i} goal")  # noqa: B023 (called at once)
            humans.append(person(i + 1, s, (g_,), after_last=params["after_last"]))
        return Layout(
            bounds=bounds,
            obstacles=obstacles,
            target=target,
            target_heading=heading,
            humans=tuple(humans),
            safe_dist=0.4,
            route_inflation_m=self.inflation,
        )


# --------------------------------------------------------------------------- cluttered space


class Cluttered(LayoutScenario):
    """30 x 30 m walled room with ``obstacles`` rectangles and random-walking pedestrians.

    About 70 % of the rectangles (sides 0.6..2.0 m) sit axis-aligned on a jittered grid
    (5 x 5 cells for 30 obstacles: 21 on the grid), the rest are rotated at random places
    (9 for 30), at least 0.8 m apart. The target crosses the diagonal (2.5, 2.5) ->
    (28.5, 28.5), goal threshold 1.0 m; humans random-walk 20 waypoints with 2..3.5 m
    steps. Obstacle sets that leave no route for the target are redrawn.

    ``layout=released`` draws the room as the release's trial files are distributed
    (MedlarTea/follow-bench ``socialRPF/layout_scenarios/config/ClutterOrcaObs*H*_back_*.yaml``;
    fitted on 30 files of 20 obstacles, the grid rule checked on one of 40; docs/scenarios.md,
    "The release's cluttered room"): the grid is k x k cells of 30/k m over the *whole* room
    (k = ceil(sqrt(n_grid + 2)): 4 for 20 obstacles, 6 for 40), tried column by column from the
    target's corner with one jittered box each, a cell skipped when its box comes within 1.9 m
    of the target's start or goal; the rotated boxes anywhere in the room, at least 0.6 m from
    the others; people start in [1.4, 28.6]^2 and random-walk legs of 2..4 m inside it, turning
    1.0 m short of each waypoint (the files' ``goal_threshold``).
    """

    name = "cluttered"
    summary = "Cluttered room: 10-40 grid-jittered/rotated boxes, random-walking pedestrians (paper III-B)"
    inflation: ClassVar[float] = 0.7
    size_param = "obstacles"
    released_n_min_table = {
        (30, 10): 264,
        (30, 20): 265,
        (30, 40): 291,
        (10, 30): 276,
        (20, 30): 280,
        (30, 30): 290,
        (40, 30): 265,
    }
    scenario_params = (
        ParamSpec(
            name="obstacles",
            type="int",
            default=30,
            low=10,
            high=40,
            help="number of rectangular obstacles (Table V: 10, 20, 30, 40)",
        ),
        humans_param(30, 0, 40, "pedestrians (Table V: 10, 20, 30, 40)"),
        ParamSpec(
            name="grid_fraction",
            type="float",
            default=0.7,
            low=0.0,
            high=1.0,
            help="fraction of obstacles on the jittered grid (the rest rotated); released: about 70 %",
        ),
        ParamSpec(
            name="waypoints",
            type="int",
            default=20,
            low=1,
            high=50,
            help="random-walk waypoints per pedestrian (released: 20)",
        ),
        ParamSpec(
            name="layout",
            type="str",
            default="followbench",
            choices=("followbench", "released"),
            help="obstacles and walks: followbench (boxes in the central [3.5, 26.5]^2, 2..3.5 m legs) or "
            "released (drawn as the release's trial files are: the grid over the whole room, 2..4 m legs "
            "turning 1.0 m short of each waypoint; docs/scenarios.md)",
            released="released",
            keyed_at_default=False,  # added after stores of this scene existed (followbench.bench.jobs)
        ),
        after_last_param("reverse"),
    )
    region: ClassVar[tuple[float, float]] = (3.5, 26.5)
    min_gap_m: ClassVar[float] = 0.8
    #: ``layout=released``: the files' rules (fitted on ClutterOrcaObs20H30_back_1..30, see the class doc).
    released_keep_m: ClassVar[float] = 1.9  # box edge to the target's start and goal (files: >= 1.97)
    released_gap_m: ClassVar[float] = 0.6  # between boxes (files: closest pair 0.65 m)
    released_walk: ClassVar[tuple[float, float]] = (1.4, 28.6)  # starts and waypoints (files: 1.40..28.60)
    released_legs_m: ClassVar[tuple[float, float]] = (2.0, 4.0)  # files: 2.00..4.00, mean 2.95
    released_turn_m: ClassVar[float] = 1.0  # the files' goal_threshold

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        bounds = (0.0, 0.0, 30.0, 30.0)
        walls = boundary_walls(bounds, 0.1)
        start, goal = (2.5, 2.5), (28.5, 28.5)
        heading = 0.25 * math.pi
        released = params.get("layout", "followbench") == "released"
        draw_obstacles = self._draw_released_obstacles if released else self._draw_obstacles
        for _ in range(30):
            boxes = draw_obstacles(int(params["obstacles"]), float(params["grid_fraction"]), start, goal, heading, rng)
            obstacles = walls + boxes
            if free_space(bounds, obstacles, self.inflation).reachable(start, goal):
                break
        else:  # pragma: no cover - practically unreachable
            raise WorldSpecError("cluttered: no obstacle set with a route for the target in 30 draws")
        target = person(0, start, (goal,), goal_threshold_m=1.0, after_last="stop", yields_to_robot=False)
        placer = Placer(
            bounds=bounds,
            obstacles=obstacles,
            target_xy=start,
            target_heading=heading,
            rng=rng,
            inflation=self.inflation,
        )
        placer.add_person(start)
        humans: list[AgentSpec] = []
        lo, hi = self.released_walk if released else (1.0, 29.0)
        legs = self.released_legs_m if released else (2.0, 3.5)
        turn = {"goal_threshold_m": self.released_turn_m} if released else {}
        for i in range(int(params["humans"])):
            # starts in the target's free region (not in a pocket between boxes)
            s = placer.place_start(lambda g: (g.uniform(lo, hi), g.uniform(lo, hi)), f"human {i}", reachable_from=start)
            wps: list[tuple[float, float]] = []
            cur = s
            for j in range(int(params["waypoints"])):

                def step(g: np.random.Generator, c: tuple[float, float] = cur) -> tuple[float, float]:
                    while True:  # a leg that leaves the walk's square is drawn again (the files' walks stay inside)
                        a, d = g.uniform(0.0, 2.0 * math.pi), g.uniform(*legs)
                        p = (c[0] + d * math.cos(a), c[1] + d * math.sin(a))
                        if not released or (lo <= p[0] <= hi and lo <= p[1] <= hi):
                            return p

                try:
                    cur = placer.place_waypoint(step, s, f"human {i} waypoint {j}")
                except WorldSpecError:  # a dead end: continue the walk from the start
                    cur = placer.place_waypoint(lambda g: step(g, s), s, f"human {i} waypoint {j}")  # noqa: B023 (called at once)
                wps.append(cur)
            humans.append(person(i + 1, s, wps, after_last=params["after_last"], **turn))
        return Layout(
            bounds=bounds,
            obstacles=obstacles,
            target=target,
            target_heading=heading,
            humans=tuple(humans),
            safe_dist=0.5,
            route_inflation_m=self.inflation,
        )

    @staticmethod
    def _box_adder(
        out: list[PolygonObstacle],
        start: tuple[float, float],
        goal: tuple[float, float],
        heading: float,
        rng: np.random.Generator,
        end_gap_m: float,
        box_gap_m: float,
        inside_room: bool = False,
    ) -> Callable[[PolygonObstacle], bool]:
        """``add(box)``: append the box to ``out`` and return True when it is at least
        ``end_gap_m`` from the target's start and goal, clear of every robot start pose, at
        least ``box_gap_m`` from the boxes added before (and, ``inside_room``, inside the
        30 m room); else False."""
        import shapely

        room = shapely.box(0.0, 0.0, 30.0, 30.0)
        keep = Placer(
            bounds=(0.0, 0.0, 30.0, 30.0), obstacles=(), target_xy=start, target_heading=heading, rng=rng
        ).robot_keepout_lines()
        r_keep = RobotSpec().circumradius_m + 0.3
        ends = [shapely.Point(p) for p in (start, goal)]
        placed: list[Any] = []

        def add(poly: PolygonObstacle) -> bool:
            g = shapely.Polygon(poly.vertices)
            if inside_room and not room.contains(g):
                return False
            if any(g.distance(e) < end_gap_m for e in ends) or g.distance(keep) < r_keep:
                return False
            if any(g.distance(o) < box_gap_m for o in placed):
                return False
            placed.append(g)
            out.append(poly)
            return True

        return add

    def _draw_obstacles(
        self,
        n: int,
        grid_fraction: float,
        start: tuple[float, float],
        goal: tuple[float, float],
        heading: float,
        rng: np.random.Generator,
    ) -> tuple[PolygonObstacle, ...]:
        lo, hi = self.region
        n_grid = round(grid_fraction * n)
        out: list[PolygonObstacle] = []
        add = self._box_adder(out, start, goal, heading, rng, self.inflation + 0.5, self.min_gap_m)

        if n_grid:
            k = math.ceil(math.sqrt(n_grid))
            cell = (hi - lo) / k
            cells = rng.permutation(k * k)[:n_grid]
            for c in cells:
                cx, cy = lo + (c % k + 0.5) * cell, lo + (c // k + 0.5) * cell
                for _ in range(100):
                    w, h = rng.uniform(0.6, 2.0, size=2)
                    jx, jy = rng.uniform(-0.25, 0.25, size=2) * cell
                    if add(rect(cx + jx, cy + jy, float(w), float(h), 0.0, f"box-{len(out)}")):
                        break
        while len(out) < n:
            for _ in range(500):
                w, h = rng.uniform(0.6, 2.0, size=2)
                poly = rect(
                    float(rng.uniform(lo, hi)),
                    float(rng.uniform(lo, hi)),
                    float(w),
                    float(h),
                    float(rng.uniform(0.0, math.pi)),
                    f"box-{len(out)}",
                )
                if add(poly):
                    break
            else:
                raise WorldSpecError(f"cluttered: could not place obstacle {len(out)} of {n}")
        return tuple(out)

    def _draw_released_obstacles(
        self,
        n: int,
        grid_fraction: float,
        start: tuple[float, float],
        goal: tuple[float, float],
        heading: float,
        rng: np.random.Generator,
    ) -> tuple[PolygonObstacle, ...]:
        """``layout=released``: the release's grid over the whole room, then the rotated boxes."""
        size = 30.0
        out: list[PolygonObstacle] = []
        add = self._box_adder(
            out, start, goal, heading, rng, self.released_keep_m, self.released_gap_m, inside_room=True
        )

        n_grid = round(grid_fraction * n)
        if n_grid:
            k = math.ceil(math.sqrt(n_grid + 2))
            cell = size / k
            for c in range(k * k):  # column by column from the target's corner, one box per cell
                if len(out) == n_grid:
                    break
                w, h = rng.uniform(0.6, 2.0, size=2)
                jx, jy = rng.uniform(-0.25, 0.25, size=2) * cell
                add(
                    rect(
                        (c // k + 0.5) * cell + jx,
                        (c % k + 0.5) * cell + jy,
                        float(w),
                        float(h),
                        0.0,
                        f"box-{len(out)}",
                    )
                )
        while len(out) < n:
            for _ in range(500):
                w, h = rng.uniform(0.6, 2.0, size=2)
                x, y = rng.uniform(0.5, size - 0.5, size=2)
                th = float(rng.uniform(-math.pi, math.pi))
                if add(rect(float(x), float(y), float(w), float(h), th, f"box-{len(out)}")):
                    break
            else:
                raise WorldSpecError(f"cluttered (layout=released): could not place obstacle {len(out)} of {n}")
        return tuple(out)


LAYOUT_SCENARIOS: tuple[type[LayoutScenario], ...] = (Corridor, Doorway, Intersection, Cluttered)
