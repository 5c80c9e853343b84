"""A parameter added to a scenario after its episodes were stored (``keyed_at_default=False``)
leaves the episode key alone at its default, so old stores keep resuming; any other value is keyed."""

from __future__ import annotations

import dataclasses

from followbench.bench.jobs import JobFactory
from followbench.params import ParamSpec


def test_a_late_parameter_at_its_default_keeps_the_key_of_the_stores_made_before_it() -> None:
    factory = JobFactory()
    implicit = factory.make("sfm", "perpendicular", 4, scenario_params={"humans": 20})
    explicit = factory.make("sfm", "perpendicular", 4, scenario_params={"humans": 20, "routes": "followbench"})
    assert ("scenario", "routes") in implicit.unkeyed
    assert implicit.key == explicit.key
    # the key a job had before the late parameters existed: the same identity without them
    late = {"routes", "people_accel", "robot_avoidance"}
    before = dataclasses.replace(
        implicit, scenario_params=tuple(p for p in implicit.scenario_params if p[0] not in late), unkeyed=()
    )
    assert before.compute_key() == implicit.key
    # the stored row still says which value ran
    assert dict(implicit.scenario_params)["routes"] == "followbench"


def test_a_late_parameter_away_from_its_default_is_keyed() -> None:
    factory = JobFactory()
    default = factory.make("sfm", "perpendicular", 4, scenario_params={"humans": 20})
    released = factory.make("sfm", "perpendicular", 4, scenario_params={"humans": 20, "routes": "released"})
    assert set(released.unkeyed) == {("scenario", "people_accel"), ("scenario", "robot_avoidance")}
    assert released.key != default.key
    assert released.key != factory.make("sfm", "perpendicular", 5, scenario_params={"routes": "released"}).key


def test_parameters_are_keyed_at_their_default_unless_declared_otherwise() -> None:
    assert ParamSpec(name="x", type="int", default=1).keyed_at_default
    job = JobFactory().make("sfm", "perpendicular", 0)
    # only the declared late parameters are left out; `humans` (an original one) is keyed at its default
    assert set(job.unkeyed) == {("scenario", "routes"), ("scenario", "people_accel"), ("scenario", "robot_avoidance")}
    assert "humans" in job.identity()["scenario"]["params"]
