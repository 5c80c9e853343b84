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

The whole ``quick`` suite (crowds and layouts too) is run by tests/integration/test_quick_suite.py.
"""

from __future__ import annotations

import pytest

from followbench.metrics import compute_metrics
from followbench.runner import make_planner, make_world, run_episode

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
    ("sfm", "side", "two-triangle"): (100, 100.00, 62.98),
    ("sfm", "side", "two-square"): (100, 100.00, 48.62),
    ("sfm", "side", "u-turn"): (100, 100.00, 80.89),
    ("sfm", "side", "figure-eight"): (100, 100.00, 57.11),
    ("sfm", "side", "l-turn-30"): (100, 100.00, 76.16),
    ("sfm", "side", "l-turn-45"): (100, 100.00, 66.22),
    ("sfm", "side", "l-turn-60"): (100, 100.00, 81.36),
    ("sfm", "side", "back-and-forth"): (100, 100.00, 32.96),
    ("dwa", "back", "two-triangle"): (100, 100.00, 94.97),
    ("dwa", "back", "two-square"): (100, 100.00, 100.00),
    ("dwa", "back", "u-turn"): (100, 100.00, 96.82),
    ("dwa", "back", "figure-eight"): (100, 100.00, 100.00),
    ("dwa", "back", "l-turn-30"): (100, 100.00, 65.56),
    ("dwa", "back", "l-turn-45"): (100, 100.00, 93.98),
    ("dwa", "back", "l-turn-60"): (100, 100.00, 96.61),
    ("dwa", "back", "back-and-forth"): (100, 100.00, 75.90),
    ("dwa", "side", "two-triangle"): (100, 100.00, 84.91),
    ("dwa", "side", "two-square"): (100, 100.00, 65.15),
    ("dwa", "side", "u-turn"): (100, 100.00, 74.84),
    ("dwa", "side", "figure-eight"): (100, 100.00, 60.96),
    ("dwa", "side", "l-turn-30"): (100, 100.00, 62.91),
    ("dwa", "side", "l-turn-45"): (100, 100.00, 61.20),
    ("dwa", "side", "l-turn-60"): (100, 100.00, 58.64),
    ("dwa", "side", "back-and-forth"): (100, 100.00, 39.06),
    ("dwa-traj", "back", "two-triangle"): (100, 100.00, 35.21),
    ("dwa-traj", "back", "two-square"): (100, 100.00, 26.42),
    ("dwa-traj", "back", "u-turn"): (100, 100.00, 33.76),
    ("dwa-traj", "back", "figure-eight"): (100, 100.00, 1.20),
    ("dwa-traj", "back", "l-turn-30"): (100, 100.00, 35.10),
    ("dwa-traj", "back", "l-turn-45"): (100, 100.00, 40.80),
    ("dwa-traj", "back", "l-turn-60"): (100, 100.00, 35.93),
    ("dwa-traj", "back", "back-and-forth"): (100, 100.00, 31.86),
    ("dwa-traj", "side", "two-triangle"): (100, 97.79, 40.64),
    ("dwa-traj", "side", "two-square"): (100, 100.00, 17.02),
    ("dwa-traj", "side", "u-turn"): (100, 100.00, 52.55),
    ("dwa-traj", "side", "figure-eight"): (100, 98.31, 33.01),
    ("dwa-traj", "side", "l-turn-30"): (100, 100.00, 47.02),
    ("dwa-traj", "side", "l-turn-45"): (100, 100.00, 69.90),
    ("dwa-traj", "side", "l-turn-60"): (100, 100.00, 58.64),
    ("dwa-traj", "side", "back-and-forth"): (100, 91.69, 18.28),
}
TVR_TOL = 2.0  # percentage points
TINT_TOL = 5.0
#: Visibility floor of every planner (the cases below it, where the robot loses the target while it gives way
#: or swings round to the far side, have their measured value minus TVR_TOL as floor; see docs/planners.md).
TVR_FLOOR = {"sfm": 99.0, "dwa": 98.0, "dwa-traj": 98.0}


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
                    reason="still collides with the target (see docs/planners.md)",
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
        (
            "dwa",
            "two-triangle",
            "side",
            {
                "give_way_reverse": False,
                "target_braking_check": False,
                "goal_motion": "static",
                "search_goal_motion": "fixed",
            },
        ),
        ("dwa-traj", "back-and-forth", "back", {"give_way_reverse": False, "target_motion": "predicted"}),
        ("dwa-traj", "figure-eight", "side", {"give_way_reverse": False, "target_motion": "predicted"}),
        ("dwa-traj", "l-turn-30", "side", {"give_way_reverse": False, "target_motion": "predicted"}),
    ],
)
def test_without_give_way_the_target_is_hit(planner: str, scenario: str, follow: str, params: dict) -> None:
    """The pre-give-way behaviour stays reachable (and still collides): the released heading controller
    (reverse=never), the DWA without its give-way terms, no give way at all (give_way_horizon_s=0), or
    DWA w/ Traj. as before its give-way default (give_way_reverse=false, straight-line target prediction)."""
    m = _metrics(planner, scenario, follow, **params)
    assert m["collisions_target"] == 1.0 and m["asr"] == 0.0, m


@pytest.mark.parametrize(
    ("scenario", "follow", "tvr_max"), [("figure-eight", "side", 20.0), ("two-square", "back", 70.0)]
)
def test_dwa_static_goal_falls_behind(scenario: str, follow: str, tvr_max: float) -> None:
    """The one-step DWA aiming at the goal point with the distance-only arrival speed (goal_motion=static, the
    behaviour before the pursuit fix, with the search goal held as before the moving-search fix) orbits the goal
    and falls out of the 5 m range on the turns."""
    m = _metrics("dwa", scenario, follow, goal_motion="static", search_goal_motion="fixed")
    assert m["tvr"] < tvr_max, m
