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
    assert set(implicit.unkeyed) == {("scenario", n) for n in late} | {("planner", "detour_clearance_m")}
    before = dataclasses.replace(
        implicit,
        scenario_params=tuple(p for p in implicit.scenario_params if p[0] not in late),
        planner_params=tuple(p for p in implicit.planner_params if p[0] != "detour_clearance_m"),
        unkeyed=(),
    )
    assert before.compute_key() == implicit.key
    # the stored row still says which value ran
    assert dict(implicit.scenario_params)["routes"] == "followbench"


def test_a_late_parameter_away_from_its_default_is_keyed() -> None:
    factory = JobFactory()
    default = factory.make("sfm", "perpendicular", 4, scenario_params={"humans": 20})
    released = factory.make("sfm", "perpendicular", 4, scenario_params={"humans": 20, "routes": "released"})
    assert set(released.unkeyed) == {
        ("scenario", "people_accel"),
        ("scenario", "robot_avoidance"),
        ("planner", "detour_clearance_m"),
    }
    assert released.key != default.key
    assert released.key != factory.make("sfm", "perpendicular", 5, scenario_params={"routes": "released"}).key


def test_parameters_are_keyed_at_their_default_unless_declared_otherwise() -> None:
    assert ParamSpec(name="x", type="int", default=1).keyed_at_default
    job = JobFactory().make("sfm", "perpendicular", 0)
    # only the declared late parameters are left out; `humans` (an original one) is keyed at its default
    assert set(job.unkeyed) == {
        ("scenario", "routes"),
        ("scenario", "people_accel"),
        ("scenario", "robot_avoidance"),
        ("planner", "detour_clearance_m"),
    }
    assert "humans" in job.identity()["scenario"]["params"]


def test_a_late_fix_keeps_the_released_keys_and_rekeys_the_default() -> None:
    """``keyed_at_released=False`` (mpc-traj's ``prediction_heading``, a fix added after the stores):
    under compat released at its released value it is left out of the key, so the released rows,
    which ran that value, keep resuming; the default, a new behaviour, is keyed."""
    factory = JobFactory()
    released = factory.make("mpc-traj", "perpendicular", 4, compat="released")
    assert dict(released.planner_params)["prediction_heading"] == "differences"
    assert ("planner", "prediction_heading") in released.unkeyed
    before = dataclasses.replace(
        released,
        planner_params=tuple(p for p in released.planner_params if p[0] != "prediction_heading"),
        unkeyed=tuple(u for u in released.unkeyed if u != ("planner", "prediction_heading")),
    )
    assert before.compute_key() == released.key
    default = factory.make("mpc-traj", "perpendicular", 4)
    assert ("planner", "prediction_heading") not in default.unkeyed
    assert default.identity()["planner"]["params"]["prediction_heading"] == "held"
    # outside compat released the released value is keyed like any other
    explicit = factory.make("mpc-traj", "perpendicular", 4, planner_params={"prediction_heading": "differences"})
    assert explicit.identity()["planner"]["params"]["prediction_heading"] == "differences"
    assert explicit.key != default.key


def test_keyed_at_released_needs_a_released_value() -> None:
    import pytest

    with pytest.raises(ValueError, match="keyed_at_released=False needs a released value"):
        ParamSpec(name="x", type="int", default=1, keyed_at_released=False)


def test_a_late_planner_parameter_is_keyed_away_from_its_default() -> None:
    """``detour_clearance_m`` (every planner, added after the stores): 0 leaves the key alone, 0.745 is keyed."""
    factory = JobFactory()
    default = factory.make("mpc", "cluttered", 2)
    explicit = factory.make("mpc", "cluttered", 2, planner_params={"detour_clearance_m": 0.0})
    clear = factory.make("mpc", "cluttered", 2, planner_params={"detour_clearance_m": 0.745})
    assert explicit.key == default.key
    assert ("planner", "detour_clearance_m") not in clear.unkeyed
    assert clear.key != default.key
