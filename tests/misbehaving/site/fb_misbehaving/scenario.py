"""A short, cheap scenario (40 steps, N_min 30, no obstacles, one pedestrian)."""

from __future__ import annotations

import dataclasses
from typing import Any

from followbench.scenario import Layout, ScenarioBase, humans_param, person


class Walk(ScenarioBase):
    """The target walks +x along y = 5; ``humans`` pedestrians walk -x above it."""

    name = "mb-walk"
    version = 1
    family = "extra"
    summary = "the target walks +x; 40 steps"
    scenario_params = (humans_param(1, 0, 2),)

    def layout(self, params: Any, rng: Any) -> Layout:
        y0 = 5.0 + float(rng.uniform(-0.2, 0.2))
        target = person(0, (4.0, y0), [(12.0, y0)], plan_path=False, after_last="stop", yields_to_robot=False)
        humans = tuple(
            person(i + 1, (14.5, 8.0 + i), [(1.0, 8.0 + i)], plan_path=False) for i in range(int(params["humans"]))
        )
        return Layout(bounds=(0.0, 0.0, 16.0, 10.0), obstacles=(), target=target, target_heading=0.0, humans=humans)

    def build(self, params: Any, rng: Any) -> Any:
        return dataclasses.replace(super().build(params, rng), n_min_steps=30, time_limit_steps=40)
