"""Closed-loop regression on the target-trajectory scenarios (issue 7, "Done when").

Every built-in planner runs every target-trajectory scenario (no humans, no obstacles),
back and side following, default robot profile (``robot=followbench``: 2 m/s), seed 0,
through :func:`followbench.runner.run_episode`; the metrics come from
:func:`followbench.metrics.compute_metrics` (profile ``paper``). ``MEASURED`` records
ASR, TVR and TinTPerson (%) of this version; a deviation beyond the tolerances is a
regression (or an improvement: then update the table). The target walks back toward the
robot in several of these and does not yield, so these episodes test that the planners
avoid the person they follow (``avoid_target``, docs/planners.md). Cases that still
collide with the target are strict ``xfail``: fixing one makes its test fail, so the
table gets updated.

A smoke test runs every planner for a few steps on the ``quick`` suite's crowd and
layout scenarios.
"""

from __future__ import annotations

from importlib import resources

import pytest
import yaml

from followbench.metrics import compute_metrics
from followbench.runner import RunOptions, make_planner, make_world, run_episode

SCENARIOS = (
    "two-triangle",
    "two-square",
    "u-turn",
    "figure-eight",
    "l-turn-30",
    "l-turn-45",
    "l-turn-60",
    "back-and-forth",
)
PLANNERS = ("sfm", "dwa", "dwa-traj")

#: (planner, follow, scenario) -> (ASR, TVR, TinTPerson), %, measured with avoid_target=true
MEASURED: dict[tuple[str, str, str], tuple[float, float, float]] = {
    ("sfm", "back", "two-triangle"): (100, 100.00, 9.46),
    ("sfm", "back", "two-square"): (100, 100.00, 12.32),
    ("sfm", "back", "u-turn"): (100, 100.00, 6.37),
    ("sfm", "back", "figure-eight"): (100, 100.00, 1.93),
    ("sfm", "back", "l-turn-30"): (100, 100.00, 7.28),
    ("sfm", "back", "l-turn-45"): (100, 100.00, 6.69),
    ("sfm", "back", "l-turn-60"): (100, 100.00, 6.78),
    ("sfm", "back", "back-and-forth"): (100, 92.80, 15.79),
    ("sfm", "side", "two-triangle"): (100, 100.00, 63.18),
    ("sfm", "side", "two-square"): (100, 100.00, 48.62),
    ("sfm", "side", "u-turn"): (100, 100.00, 78.66),
    ("sfm", "side", "figure-eight"): (100, 100.00, 57.11),
    ("sfm", "side", "l-turn-30"): (100, 100.00, 76.16),
    ("sfm", "side", "l-turn-45"): (100, 100.00, 66.22),
    ("sfm", "side", "l-turn-60"): (100, 100.00, 66.10),
    ("sfm", "side", "back-and-forth"): (100, 100.00, 32.96),
    ("dwa", "back", "two-triangle"): (100, 100.00, 12.27),
    ("dwa", "back", "two-square"): (100, 64.83, 3.57),
    ("dwa", "back", "u-turn"): (100, 71.97, 7.96),
    ("dwa", "back", "figure-eight"): (100, 84.82, 3.61),
    ("dwa", "back", "l-turn-30"): (100, 80.13, 12.58),
    ("dwa", "back", "l-turn-45"): (100, 100.00, 12.04),
    ("dwa", "back", "l-turn-60"): (100, 100.00, 10.85),
    ("dwa", "back", "back-and-forth"): (100, 54.85, 11.08),
    ("dwa", "side", "two-triangle"): (100, 61.37, 4.83),
    ("dwa", "side", "two-square"): (100, 72.61, 27.88),
    ("dwa", "side", "u-turn"): (100, 51.91, 4.78),
    ("dwa", "side", "figure-eight"): (100, 13.98, 2.65),
    ("dwa", "side", "l-turn-30"): (100, 65.56, 15.89),
    ("dwa", "side", "l-turn-45"): (100, 49.83, 5.02),
    ("dwa", "side", "l-turn-60"): (100, 44.07, 5.08),
    ("dwa", "side", "back-and-forth"): (100, 64.54, 8.86),
    ("dwa-traj", "back", "two-triangle"): (100, 100.00, 35.21),
    ("dwa-traj", "back", "two-square"): (100, 100.00, 26.09),
    ("dwa-traj", "back", "u-turn"): (100, 100.00, 33.76),
    ("dwa-traj", "back", "figure-eight"): (100, 100.00, 1.20),
    ("dwa-traj", "back", "l-turn-30"): (100, 100.00, 34.11),
    ("dwa-traj", "back", "l-turn-45"): (100, 100.00, 39.13),
    ("dwa-traj", "back", "l-turn-60"): (100, 100.00, 35.93),
    ("dwa-traj", "back", "back-and-forth"): (0, 100.00, 29.52),
    ("dwa-traj", "side", "two-triangle"): (100, 98.59, 43.06),
    ("dwa-traj", "side", "two-square"): (100, 98.87, 22.85),
    ("dwa-traj", "side", "u-turn"): (100, 100.00, 75.48),
    ("dwa-traj", "side", "figure-eight"): (0, 100.00, 17.71),
    ("dwa-traj", "side", "l-turn-30"): (0, 100.00, 61.22),
    ("dwa-traj", "side", "l-turn-45"): (100, 100.00, 73.91),
    ("dwa-traj", "side", "l-turn-60"): (100, 100.00, 70.51),
    ("dwa-traj", "side", "back-and-forth"): (100, 100.00, 15.51),
}
TVR_TOL = 2.0  # percentage points
TINT_TOL = 5.0
#: Visibility floor of the planners that track the pose closely (the one-step DWA falls behind on turns,
#: see docs/planners.md); its own floor is its measured value minus TVR_TOL.
TVR_FLOOR = {"sfm": 99.0, "dwa-traj": 98.0}


def _metrics(planner: str, scenario: str, follow: str, **params: object) -> dict[str, float]:
    world = make_world(scenario, {"follow": follow}, 0).obj
    log = run_episode(make_planner(planner, params).obj, world, 0)
    assert log.header["termination"] in ("completed", "collision"), log.header["error"]
    m = compute_metrics(log)
    return {k: float(m[k].value) for k in ("asr", "tvr", "tin_tperson", "collisions_target")}


def _cases() -> list[object]:
    out = []
    for key, (asr, _, _) in MEASURED.items():
        marks = []
        if asr < 100:
            marks.append(
                pytest.mark.xfail(
                    strict=True,
                    reason="still collides with the target: the target curves toward the robot or closes head-on, "
                    "and DWA w/ Traj. gives way only with give_way_reverse=true (see docs/planners.md)",
                )
            )
        out.append(pytest.param(*key, marks=marks, id="-".join(key)))
    return out


def test_table_covers_every_case() -> None:
    assert set(MEASURED) == {(p, f, s) for p in PLANNERS for f in ("back", "side") for s in SCENARIOS}


@pytest.mark.parametrize(("planner", "follow", "scenario"), _cases())
def test_trajectory_scenario(planner: str, follow: str, scenario: str) -> None:
    _, tvr, tint = MEASURED[(planner, follow, scenario)]
    m = _metrics(planner, scenario, follow)
    assert m["collisions_target"] == 0 and m["asr"] == 100.0, m
    # a back-and-forth that now runs to its end loses sight of the target while it gives way: its floor is its own
    assert m["tvr"] >= min(TVR_FLOOR.get(planner, tvr - TVR_TOL), tvr - TVR_TOL), m
    assert abs(m["tvr"] - tvr) <= TVR_TOL, (m, tvr)
    assert abs(m["tin_tperson"] - tint) <= TINT_TOL, (m, tint)


@pytest.mark.parametrize(
    ("planner", "scenario", "follow"),
    [("sfm", "u-turn", "side"), ("sfm", "back-and-forth", "back"), ("dwa-traj", "u-turn", "side")],
)
def test_released_behaviour_drives_into_the_target(planner: str, scenario: str, follow: str) -> None:
    """avoid_target=false (released: the target's points removed, nothing in their place)
    collides with the target where the fixed planners do not (or later)."""
    m = _metrics(planner, scenario, follow, avoid_target=False)
    assert m["collisions_target"] == 1.0 and m["asr"] == 0.0, m


@pytest.mark.parametrize(
    ("planner", "scenario", "follow", "params"),
    [
        ("sfm", "back-and-forth", "back", {"reverse": "never"}),
        ("sfm", "l-turn-30", "side", {"give_way_horizon_s": 0.0}),
        ("dwa", "back-and-forth", "back", {"give_way_reverse": False, "target_braking_check": False}),
        ("dwa", "two-triangle", "side", {"give_way_reverse": False, "target_braking_check": False}),
    ],
)
def test_without_give_way_the_target_is_hit(planner: str, scenario: str, follow: str, params: dict) -> None:
    """The pre-give-way behaviour stays reachable (and still collides): the released heading controller
    (reverse=never), the DWA without its give-way terms, or no give way at all (give_way_horizon_s=0)."""
    m = _metrics(planner, scenario, follow, **params)
    assert m["collisions_target"] == 1.0 and m["asr"] == 0.0, m


def test_dwa_traj_give_way_reverse_fixes_back_and_forth() -> None:
    m = _metrics("dwa-traj", "back-and-forth", "back", give_way_reverse=True)
    assert m["collisions_target"] == 0.0 and m["asr"] == 100.0, m


def _quick_crowd_layout() -> list[tuple[str, dict[str, object]]]:
    text = (resources.files("followbench_scenarios") / "suites" / "quick.yaml").read_text()
    out = []
    for item in yaml.safe_load(text)["scenarios"]:
        name, params = (item, {}) if isinstance(item, str) else (item["scenario"], dict(item.get("params", {})))
        if name not in SCENARIOS:
            out.append((name, params))
    return out


QUICK = _quick_crowd_layout()


def test_quick_suite_has_crowd_and_layout_scenarios() -> None:
    assert len(QUICK) == 8


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize(("scenario", "params"), QUICK, ids=[s for s, _ in QUICK])
def test_quick_suite_smoke(planner: str, scenario: str, params: dict[str, object]) -> None:
    for follow in ("back", "side"):
        world = make_world(scenario, {**params, "follow": follow}, 0).obj
        log = run_episode(make_planner(planner, {}).obj, world, 0, options=RunOptions(max_steps=40))
        assert log.header["termination"] in ("completed", "collision"), log.header["error"]
        assert log.header["steps_run"] >= 1
