"""``hospital-ward``: follow a nurse down a ward hallway and into a patient's room.

A 30 x 10 m ward: a hallway ``hall_width`` wide along y = 5 with five 6 m patient rooms
on its north side, each behind a ``door`` wide doorway. The nurse (the target) starts at
the west end of the hallway and walks into one of the rooms 2-4 (drawn per seed),
stopping at the bed. ``humans`` other people use the hallway: staff walking its length
(1.5 m/s) and, with probability ``slow_fraction``, patients walking slowly (0.6 m/s);
they turn around at the end (``after_last``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from followbench.params import ParamSpec
from followbench.scenario import Layout, Placer, ScenarioBase, after_last_param, box, humans_param, person


class HospitalWard(ScenarioBase):
    """Follow a nurse along a ward hallway into a patient room (narrow door, slow patients)."""

    name = "hospital-ward"
    version = 1
    family = "extra"
    summary = "Hospital ward: follow a nurse along a hallway into a patient room"
    inflation: ClassVar[float] = 0.3
    scenario_params = (
        ParamSpec(name="hall_width", type="float", default=3.0, low=2.4, high=3.6, help="hallway width, m"),
        ParamSpec(name="door", type="float", default=1.4, low=1.1, high=2.0, help="room door width, m"),
        humans_param(6, 0, 12, "other people in the hallway"),
        ParamSpec(
            name="slow_fraction",
            type="float",
            default=0.3,
            low=0.0,
            high=1.0,
            help="fraction of the people who are slow-walking patients (0.6 m/s)",
        ),
        after_last_param("reverse"),
    )

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        # 1. static geometry (may depend on params, never on follow/distance/side)
        bounds = (0.0, 0.0, 30.0, 10.0)
        lo, hi = 5.0 - params["hall_width"] / 2.0, 5.0 + params["hall_width"] / 2.0
        door = float(params["door"])
        obstacles = [box(0.0, 0.0, 30.0, lo, "south-wall"), box(0.0, 9.9, 30.0, 10.0, "north-wall")]
        for k in range(5):  # room k spans x in [6k, 6k + 6]; wall with a door at its centre
            cx = 6.0 * k + 3.0
            obstacles += [
                box(6.0 * k, hi, cx - door / 2.0, hi + 0.2, f"room{k}-wall-w"),
                box(cx + door / 2.0, hi, 6.0 * k + 6.0, hi + 0.2, f"room{k}-wall-e"),
            ]
            if k:
                obstacles.append(box(6.0 * k - 0.1, hi + 0.2, 6.0 * k + 0.1, 9.9, f"partition-{k}"))
        obstacles.append(box(0.0, hi + 0.2, 0.1, 9.9, "west-wall"))
        obstacles.append(box(29.9, hi + 0.2, 30.0, 9.9, "east-wall"))

        # 2. the target: route into a random room
        room = int(rng.integers(2, 5))
        cx = 6.0 * room + 3.0
        start = (2.0, 5.0)
        target = person(
            0, start, ((cx, 5.0), (cx, hi + 0.2 + 2.0)), goal_threshold_m=0.3, after_last="stop", yields_to_robot=False
        )

        # 3. people: the Placer keeps them off obstacles, each other and every robot start pose
        placer = Placer(
            bounds=bounds,
            obstacles=tuple(obstacles),
            target_xy=start,
            target_heading=0.0,
            rng=rng,
            inflation=self.inflation,
        )
        placer.add_person(start)
        humans = []
        for i in range(int(params["humans"])):
            s = placer.place_start(lambda g: (g.uniform(1.0, 29.0), g.uniform(lo + 0.4, hi - 0.4)), f"human {i}")
            goal_x = 29.0 if s[0] < 15.0 else 1.0
            g_ = placer.place_waypoint(lambda g: (goal_x, g.uniform(lo + 0.4, hi - 0.4)), s, f"human {i} goal")  # noqa: B023 (called at once)
            slow = rng.random() < params["slow_fraction"]
            humans.append(person(i + 1, s, (g_,), v_pref_mps=0.6 if slow else 1.5, after_last=params["after_last"]))

        # 4. everything but the robot; the base class places it at the following pose
        return Layout(
            bounds=bounds,
            obstacles=tuple(obstacles),
            target=target,
            target_heading=0.0,
            humans=tuple(humans),
            safe_dist=0.3,
            route_inflation_m=self.inflation,
            meta=(("room", room),),
        )
