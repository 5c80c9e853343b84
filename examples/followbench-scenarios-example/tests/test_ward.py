"""Tests of the example pack: the scenario builds valid, reproducible, paired worlds."""

from __future__ import annotations

import pytest
from followbench_hospital import HospitalWard

from followbench.errors import ParamError
from followbench.scenario import FreeSpace, build_instance
from followbench.serialize import content_hash


@pytest.mark.parametrize("seed", range(10))
def test_builds_valid_worlds(seed: int) -> None:
    for follow in ("back", "side"):
        w = build_instance(HospitalWard, {"follow": follow, "distance": 2.0}, seed)  # validated on build
        fs = FreeSpace(w.bounds, w.obstacles, w.route_inflation_m)
        assert all(fs.reachable(w.target.start, p) for p in w.target.waypoints)
        assert all(fs.reachable(h.start, h.waypoints[-1]) for h in w.humans)


def test_reproducible_and_paired() -> None:
    a = build_instance(HospitalWard, {}, 3)
    assert content_hash(a) == content_hash(build_instance(HospitalWard, {}, 3))
    b = build_instance(HospitalWard, {"follow": "side"}, 3)
    assert a.humans == b.humans and a.target == b.target
    assert a.meta_dict()["scenario"] == "hospital-ward" and 2 <= a.meta_dict()["room"] <= 4


def test_param_errors() -> None:
    with pytest.raises(ParamError, match=r"parameter 'door' must be a number in \[1.1, 2\], got 3"):
        build_instance(HospitalWard, {"door": 3}, 0)


def test_registered_through_the_entry_point() -> None:
    from followbench.plugins import get_registry, reset_registry

    reset_registry()
    reg = get_registry()
    if "hospital-ward-v1" not in reg.names("scenario"):
        pytest.skip("followbench-scenarios-example is not installed")
    assert reg.load("scenario", "hospital-ward") is HospitalWard


def test_target_reaches_the_room() -> None:
    pytest.importorskip("followbench.sim.simulator")
    from followbench.nmin import compute_n_min

    assert 50 < compute_n_min(build_instance(HospitalWard, {}, 0), 0, cache=False, limit_steps=2000) < 2000
