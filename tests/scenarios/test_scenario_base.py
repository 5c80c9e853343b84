"""followbench.scenario: the base class, following pose, parameters and build_instance."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest

from followbench.errors import ParamError, WorldSpecError
from followbench.params import ParamSpec
from followbench.scenario import (
    COMMON_PARAMS,
    FreeSpace,
    Layout,
    Placer,
    ScenarioBase,
    box,
    build_instance,
    fit_robot_start,
    follow_start,
    person,
    rect,
)
from followbench.serialize import content_hash, world_from_dict, world_to_dict
from followbench.types import FollowConfig


class Tiny(ScenarioBase):
    name = "tiny"
    version = 3
    family = "extra"
    summary = "a test scenario"
    scenario_params = (ParamSpec(name="humans", type="int", default=2, low=0, high=5),)

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        bounds = (0.0, 0.0, 20.0, 20.0)
        target = person(0, (10, 10), ((18, 10),))
        placer = Placer(bounds=bounds, obstacles=(), target_xy=(10, 10), target_heading=0.0, rng=rng)
        placer.add_person((10, 10))
        humans = tuple(
            person(i + 1, placer.place_start(lambda g: g.uniform(2, 18, 2), f"human {i}"), ((1, 1),))
            for i in range(params["humans"])
        )
        return Layout(bounds=bounds, obstacles=(), target=target, target_heading=0.0, humans=humans)


def test_params_spec_is_own_then_common() -> None:
    names = [p.name for p in Tiny.params_spec]
    assert names == [
        "humans",
        "follow",
        "distance",
        "side",
        "crowd",
        "robot",
        "n_min",
        "people_accel",
        "robot_avoidance",
    ]
    assert Tiny.versioned_name() == "tiny-v3"
    assert [p.name for p in ScenarioBase.params_spec] == [p.name for p in COMMON_PARAMS]


def test_common_param_can_be_redeclared() -> None:
    class Other(Tiny):
        scenario_params = (ParamSpec(name="crowd", type="str", default="sfm", choices=("sfm",)),)

    spec = {p.name: p for p in Other.params_spec}
    assert spec["crowd"].default == "sfm"
    assert [p.name for p in Other.params_spec].count("crowd") == 1


def test_bad_family_is_rejected() -> None:
    with pytest.raises(TypeError, match="family must be one of"):
        type("Bad", (ScenarioBase,), {"family": "nope"})


@pytest.mark.parametrize(
    ("mode", "side", "dx", "dy"),
    [("back", "left", -1.0, 0.0), ("side", "left", 0.0, 1.0), ("side", "right", 0.0, -1.0)],
)
@pytest.mark.parametrize("distance", [1.0, 1.5, 2.0, 2.5])
def test_follow_start(mode: str, side: str, dx: float, dy: float, distance: float) -> None:
    f = FollowConfig(mode=mode, distance_m=distance, side=side)  # type: ignore[arg-type]
    s = follow_start((5.0, 10.0), 0.0, f)
    assert (s.x, s.y, s.theta) == pytest.approx((5.0 + distance * dx, 10.0 + distance * dy, 0.0))
    # rotated target heading: robot faces the target's heading
    s = follow_start((0.0, 0.0), math.pi / 2, f)
    assert (s.x, s.y) == pytest.approx((-distance * dy, distance * dx))
    assert s.theta == pytest.approx(math.pi / 2)


def test_fit_robot_start_moves_closer_to_clear_a_wall() -> None:
    wall = box(0.0, 11.6, 20.0, 12.0)
    f = FollowConfig(mode="side", distance_m=2.5)
    state, d = fit_robot_start((8.0, 10.0), 0.0, f, (wall,), (0.0, 0.0, 20.0, 20.0))
    assert d < 2.5
    assert state.y + 0.275 <= 11.6 - 0.05 + 1e-9
    with pytest.raises(WorldSpecError, match="no collision-free side start"):
        fit_robot_start((8.0, 10.0), 0.0, f, (box(0.0, 10.4, 20.0, 12.0),), (0.0, 0.0, 20.0, 20.0))


def test_build_instance_stamps_meta_and_is_deterministic() -> None:
    w = build_instance(Tiny, {"humans": "3", "follow": "side"}, seed=7)
    meta = w.meta_dict()
    assert meta["scenario"] == "tiny" and meta["version"] == 3 and meta["seed"] == 7
    assert dict(meta["params"]) == {
        "humans": 3,
        "follow": "side",
        "distance": 1.5,
        "side": "left",
        "crowd": "orca",
        "robot": "followbench",
        "n_min": "measured",
        "people_accel": "limited",
        "robot_avoidance": "full",
    }
    assert content_hash(w) == content_hash(build_instance(Tiny, {"humans": 3, "follow": "side"}, seed=7))
    assert content_hash(w) != content_hash(build_instance(Tiny, {"humans": 3, "follow": "side"}, seed=8))
    assert world_from_dict(world_to_dict(w)) == w
    assert w.follow == FollowConfig(mode="side", distance_m=1.5, side="left")


def test_param_errors_name_parameter_and_allowed_values() -> None:
    with pytest.raises(ParamError) as e:
        build_instance(Tiny, {"humans": 9}, 0)
    assert str(e.value) == "scenario 'tiny-v3': parameter 'humans' must be an integer in [0, 5], got 9"
    with pytest.raises(ParamError) as e:
        build_instance(Tiny, {"follow": "front"}, 0)
    assert str(e.value) == "scenario 'tiny-v3': parameter 'follow' must be one of back, side, got 'front'"
    with pytest.raises(ParamError) as e:
        build_instance(Tiny, {"distance": 3.0}, 0)
    assert str(e.value) == "scenario 'tiny-v3': parameter 'distance' must be a number in [1, 2.5], got 3.0"
    with pytest.raises(ParamError) as e:
        build_instance(Tiny, {"humanz": 1}, 0)
    assert str(e.value) == (
        "scenario 'tiny-v3': unknown parameter 'humanz'; did you mean 'humans'? "
        "(known: crowd, distance, follow, humans, n_min, people_accel, robot, robot_avoidance, side)"
    )


def test_placer_rejects_robot_zone_people_and_obstacles() -> None:
    rng = np.random.default_rng(0)
    obstacles = (rect(15.0, 15.0, 2.0, 2.0, 0.3),)
    p = Placer(
        bounds=(0.0, 0.0, 30.0, 30.0),
        obstacles=obstacles,
        target_xy=(5.0, 5.0),
        target_heading=0.0,
        rng=rng,
        inflation=0.7,
    )
    p.add_person((5.0, 5.0))
    assert not p.start_ok((5.0, 5.5))  # overlaps the target
    assert not p.start_ok((3.5, 5.0))  # behind the target: robot back-start zone
    assert not p.start_ok((5.0, 7.0))  # left: side-start zone
    assert not p.start_ok((15.0, 15.0))  # inside the obstacle
    assert not p.start_ok((0.1, 20.0))  # outside the bounds by the radius
    assert p.start_ok((20.0, 20.0))
    with pytest.raises(WorldSpecError, match="human 0: no valid start found"):
        p.place_start(lambda g: (15.0, 15.0), "human 0")


def test_free_space_components() -> None:
    wall = box(9.9, 0.0, 10.1, 20.0)
    fs = FreeSpace((0.0, 0.0, 20.0, 20.0), (wall,), 0.5)
    assert fs.is_free((5.0, 5.0)) and not fs.is_free((10.0, 5.0)) and not fs.is_free((10.55, 5.0))
    assert not fs.reachable((5.0, 5.0), (15.0, 5.0))
    fs2 = FreeSpace((0.0, 0.0, 20.0, 20.0), (box(9.9, 0.0, 10.1, 17.0),), 0.5)
    assert fs2.reachable((5.0, 5.0), (15.0, 5.0))


def test_robot_profile_parameter() -> None:
    from followbench.scenario import build_instance

    default = build_instance(Tiny, {}, 0)
    paper = build_instance(Tiny, {"robot": "paper"}, 0)
    released = build_instance(Tiny, {"robot": "released"}, 0)
    assert default.robot.v_max_mps == 2.0 and default.robot.decel_max_mps2 is None
    assert paper.robot.v_max_mps == 1.5 and paper.robot.decel_max_mps2 is None
    assert released.robot.v_max_mps == 2.0 and released.robot.decel_max_mps2 == 100.0
    # the robot profile does not change the crowd
    assert paper.humans == released.humans == default.humans
