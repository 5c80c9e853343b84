"""Scenes beyond the paper (family ``extra``): the situations its Table I marks as missing
from RPF benchmarks.

* ``rotate-then-walk``: the target stands, turns in place and leaves in a new direction
  (spin turns, Hu et al. 2014; Leisiazar et al. 2025);
* ``join-leave-crowd``: the target catches up with a slower walking group, walks into it
  and leaves it;
* ``elevator``: the target walks from a lobby through a narrow door into an elevator car
  while people leave the car and others wait beside the door; tighter proxemics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from followbench.errors import WorldSpecError
from followbench.params import ParamSpec
from followbench.scenario import Layout, Placer, ScenarioBase, after_last_param, boundary_walls, box, person
from followbench.types import AgentSpec

#: Route draws rotate-then-walk makes before it gives up on a seed.
_ROUTE_ATTEMPTS = 200


class ExtraScenario(ScenarioBase):
    family: ClassVar[str] = "extra"


class RotateThenWalk(ExtraScenario):
    """The target stands facing +x for ``wait_s``, spins by ``turn_deg`` (left or right,
    per seed) and walks off; at each of its ``legs`` waypoints it spins again by
    ``turn_deg`` (random side per seed, kept inside the room). With ``turn_deg`` 180 the
    first leg runs straight through a back-following robot's start."""

    name = "rotate-then-walk"
    summary = "Target stands, turns in place by 45-180 deg and leaves; repeated spin turns (beyond the paper)"
    scenario_params = (
        ParamSpec(
            name="wait_s",
            type="float",
            default=2.0,
            low=0.0,
            high=10.0,
            help="seconds the target stands before its first turn",
        ),
        ParamSpec(
            name="turn_deg",
            type="float",
            default=135.0,
            low=45.0,
            high=180.0,
            help="heading change of each spin turn, deg",
        ),
        ParamSpec(name="legs", type="int", default=3, low=1, high=6, help="straight legs after the first turn"),
    )

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        bounds = (0.0, 0.0, 30.0, 30.0)
        start = (15.0, 15.0)
        turn = math.radians(float(params["turn_deg"]))
        # a route whose spin turns all go one way can leave the room (small turn_deg, many
        # legs): draw it again; the first draw, the only one for most seeds, is unchanged
        for _ in range(_ROUTE_ATTEMPTS):
            wps = self._route(start, turn, int(params["legs"]), rng)
            if wps is not None:
                break
        else:
            raise WorldSpecError(
                f"rotate-then-walk: no route of {params['legs']} legs with {params['turn_deg']:g} deg turns "
                f"stays in the room after {_ROUTE_ATTEMPTS} draws"
            )
        target = person(
            0,
            start,
            wps,
            plan_path=False,
            start_delay_s=float(params["wait_s"]),
            after_last="stop",
            yields_to_robot=False,
        )
        return Layout(
            bounds=bounds,
            obstacles=(),
            target=target,
            target_heading=0.0,
            safe_dist=0.4,
            route_inflation_m=0.7,
            meta=(("first_turn_deg", round(math.degrees(math.atan2(wps[0][1] - start[1], wps[0][0] - start[0])), 6)),),
        )

    @staticmethod
    def _route(
        start: tuple[float, float], turn: float, legs: int, rng: np.random.Generator
    ) -> list[tuple[float, float]] | None:
        """The waypoints of one draw, or None when a leg cannot stay inside [3, 27]^2."""
        heading = 0.0
        cur, wps = start, []
        for _ in range(legs):
            sign = 1.0 if rng.random() < 0.5 else -1.0
            length = float(rng.uniform(4.0, 7.0))
            for s in (sign, -sign):
                h = heading + s * turn
                nxt = (cur[0] + length * math.cos(h), cur[1] + length * math.sin(h))
                if 3.0 <= nxt[0] <= 27.0 and 3.0 <= nxt[1] <= 27.0:
                    break
            else:
                return None
            heading, cur = h, nxt
            wps.append(cur)
        return wps


class JoinLeaveCrowd(ExtraScenario):
    """A group of ``group`` people walks along y = 15 at ``group_speed``; the target
    (1.5 m/s) starts behind it at (5, 15), catches up, walks into the group and leaves it
    diagonally at x = 23 towards (27, 21). The group is a tight formation (rows of 2-3,
    1.0 m apart) the robot cannot simply follow through."""

    name = "join-leave-crowd"
    summary = "Target walks into a slower walking group and out of it again (beyond the paper)"
    scenario_params = (
        ParamSpec(name="group", type="int", default=6, low=2, high=12, help="people in the walking group"),
        ParamSpec(name="group_speed", type="float", default=1.0, low=0.5, high=1.4, help="group walking speed, m/s"),
        after_last_param("stop"),
    )

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        bounds = (0.0, 0.0, 30.0, 30.0)
        start = (5.0, 15.0)
        target = person(
            0,
            start,
            ((23.0, 15.0), (27.0, 21.0)),
            plan_path=False,
            after_last="stop",
            waypoint_threshold_m=0.5,
            yields_to_robot=False,
        )
        placer = Placer(bounds=bounds, obstacles=(), target_xy=start, target_heading=0.0, rng=rng)
        placer.add_person(start)
        n = int(params["group"])
        per_row = 3 if n >= 6 else 2
        rear = float(rng.uniform(9.5, 10.5))
        speed = float(params["group_speed"])
        humans: list[AgentSpec] = []
        for i in range(n):
            row, col = divmod(i, per_row)
            in_row = min(per_row, n - row * per_row)
            lat = (col - 0.5 * (in_row - 1)) * 1.0
            p = (rear + row * 1.1 + rng.uniform(-0.1, 0.1), 15.0 + lat + rng.uniform(-0.1, 0.1))
            if not placer.start_ok(p):
                raise WorldSpecError(f"join-leave-crowd: group member {i} overlaps at ({p[0]:.2f}, {p[1]:.2f})")
            placer.add_person(p)
            humans.append(
                person(
                    i + 1, p, ((p[0] + 14.0, p[1]),), plan_path=False, v_pref_mps=speed, after_last=params["after_last"]
                )
            )
        return Layout(
            bounds=bounds,
            obstacles=(),
            target=target,
            target_heading=0.0,
            humans=tuple(humans),
            safe_dist=0.5,
            route_inflation_m=0.7,
            meta=(("group_ids", tuple(h.id for h in humans)),),
        )


class Elevator(ExtraScenario):
    """16 x 12 m lobby with an elevator car (``car_width`` x 2.9 m) behind a ``door`` at
    the top. The target walks from (8, 3.5) through the door to the back of the car;
    ``exiting`` people start in the car and leave to the lobby, ``waiting`` people stand
    beside the door and walk off after 3-8 s. People keep a tighter ``safe_dist`` (0.2 m)
    and the world records a tighter personal zone (0.3, 0.8) m for the metrics."""

    name = "elevator"
    summary = "Follow the target through a narrow door into an elevator car; tight proxemics (beyond the paper)"
    inflation: ClassVar[float] = 0.35
    scenario_params = (
        ParamSpec(name="car_width", type="float", default=3.0, low=2.4, high=3.6, help="elevator car width, m"),
        ParamSpec(name="door", type="float", default=1.6, low=1.2, high=2.0, help="door width, m"),
        ParamSpec(name="exiting", type="int", default=2, low=0, high=3, help="people leaving the car"),
        ParamSpec(name="waiting", type="int", default=3, low=0, high=6, help="people waiting in the lobby"),
        after_last_param("stop"),
    )

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        bounds = (0.0, 0.0, 16.0, 12.0)
        cw, door = float(params["car_width"]), float(params["door"])
        if door > cw - 0.4:
            raise WorldSpecError(f"elevator: door {door} m does not fit a {cw} m car")
        cl, cr = 8.0 - cw / 2.0, 8.0 + cw / 2.0
        obstacles = (
            *boundary_walls(bounds, 0.1),
            box(0.1, 8.9, cl, 11.9, "shaft-left"),
            box(cr, 8.9, 15.9, 11.9, "shaft-right"),
            box(cl, 8.9, 8.0 - door / 2.0, 9.0, "door-left"),
            box(8.0 + door / 2.0, 8.9, cr, 9.0, "door-right"),
        )
        start = (8.0, 3.5)
        heading = 0.5 * math.pi
        inside = (8.0 + float(rng.uniform(-1.0, 1.0)) * (cw / 2.0 - 0.6), 10.9)
        target = person(0, start, ((8.0, 7.8), inside), goal_threshold_m=0.2, after_last="stop", yields_to_robot=False)
        placer = Placer(
            bounds=bounds,
            obstacles=obstacles,
            target_xy=start,
            target_heading=heading,
            rng=rng,
            inflation=self.inflation,
        )
        placer.add_person(start)
        if not placer.reachable(start, inside):
            raise WorldSpecError(f"elevator: a {door} m door is closed on the route grid")
        placer.add_person(inside)  # nobody starts where the target will stand
        humans: list[AgentSpec] = []

        def lobby(g: np.random.Generator) -> tuple[float, float]:
            return (g.uniform(1.0, 15.0), g.uniform(1.0, 6.5))

        for i in range(int(params["exiting"])):
            s = placer.place_start(
                lambda g: (g.uniform(cl + 0.45, cr - 0.45), g.uniform(9.45, 11.45)), f"exiting person {i}"
            )
            goal = placer.place_waypoint(lobby, s, f"exiting person {i} goal")
            humans.append(person(len(humans) + 1, s, (goal,), after_last=params["after_last"]))
        for i in range(int(params["waiting"])):

            def beside(g: np.random.Generator) -> tuple[float, float]:
                x = g.uniform(2.0, 6.0) if g.random() < 0.5 else g.uniform(10.0, 14.0)
                return (x, g.uniform(6.5, 8.3))

            s = placer.place_start(beside, f"waiting person {i}")
            goal = placer.place_waypoint(lobby, s, f"waiting person {i} goal")
            humans.append(
                person(
                    len(humans) + 1,
                    s,
                    (goal,),
                    start_delay_s=float(rng.uniform(3.0, 8.0)),
                    after_last=params["after_last"],
                )
            )
        # the placeholder for the target's final spot is not a person
        return Layout(
            bounds=bounds,
            obstacles=obstacles,
            target=target,
            target_heading=heading,
            humans=tuple(humans),
            safe_dist=0.2,
            route_inflation_m=self.inflation,
            meta=(("personal_zone_m", (0.3, 0.8)), ("door_m", door)),
        )


EXTRA_SCENARIOS: tuple[type[ExtraScenario], ...] = (RotateThenWalk, JoinLeaveCrowd, Elevator)
