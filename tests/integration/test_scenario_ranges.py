"""Class 3 of issue 11: a scenario's declared parameter ranges are what its generator can
build. A value the declaration allows must give a world (the check happens before
anything runs; a generator that cannot build it would be an error in mid-sweep)."""

from __future__ import annotations

from typing import Any

import pytest

pytest.importorskip("followbench_scenarios")

from followbench.errors import ParamError  # noqa: E402
from followbench.plugins import get_registry  # noqa: E402
from followbench.scenario import build_instance  # noqa: E402


def _bounds(cls: Any) -> list[tuple[str, float]]:
    out = []
    for spec in cls.params_spec:
        if spec.type in ("int", "float"):
            out += [(spec.name, v) for v in (spec.low, spec.high) if v is not None]
    return out


def test_circular_declares_what_fits_on_its_circle() -> None:
    cls = get_registry().load("scenario", "circular")
    humans = next(s for s in cls.params_spec if s.name == "humans")
    assert humans.high == 39  # 2 pi / (2 asin(0.8 / 10)) = 39.2 people 0.8 m apart on the 5 m circle
    for seed in range(3):
        assert len(build_instance(cls, {"humans": 39}, seed).humans) == 39
    with pytest.raises(ParamError, match=r"parameter 'humans' must be an integer in \[0, 39\], got 40"):
        build_instance(cls, {"humans": 40}, 0)


def test_rotate_then_walk_builds_its_smallest_turns() -> None:
    cls = get_registry().load("scenario", "rotate-then-walk")
    for seed in range(6):
        world = build_instance(cls, {"turn_deg": 45.0, "legs": 6}, seed)
        assert all(3.0 <= x <= 27.0 and 3.0 <= y <= 27.0 for x, y in world.target.waypoints)


@pytest.mark.slow
def test_every_scenario_builds_every_declared_bound() -> None:
    reg = get_registry()
    failures = []
    for entry in reg.entries_of("scenario"):
        cls = entry.load()
        for name, value in _bounds(cls):
            for seed in range(5):
                try:
                    build_instance(cls, {name: value}, seed)
                except Exception as exc:  # noqa: BLE001 - collect them all
                    failures.append(f"{entry.name} {name}={value:g} seed {seed}: {exc}")
    assert not failures, "\n".join(failures)
