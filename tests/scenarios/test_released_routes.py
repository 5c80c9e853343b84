"""The crowd scenes with ``routes=released``: crowds drawn as the release's trial files are.

The reference figures are measured on the release's own files (MedlarTea/follow-bench
``socialRPF/dynamic_scenarios/config/``, docs/scenarios.md "The release's crowds"):

* ``NormalPerpendicularOrcaH20W0_back_{1..100}.yaml`` (2000 people): starts in [10, 20]^2 at least
  1.19 m apart, goal straight along y towards the target's line y = 15 (every start below 15 walks
  up, every start above walks down), |goal y - start y| with quartiles 2.45 / 4.06 / 5.64 m and
  minimum 0.90 m, corr(start y, goal y) = -0.374, and 75-82 % ending on the far side of y = 15;
* ``NormalParallelOrcaH20W0_back_{1..30}`` (600): along x only, 50.2 % +x, walks 2.01-14.99 m with
  quartiles 4.69 / 7.74 / 10.78, goals in x [0.71, 29.38], humans 1-10 at y in [15.60, 19.40] and
  11-20 in [10.61, 14.40];
* ``NormalCrowdOrcaH20W0_back_{1..30}`` (600): starts and goals in [10.61, 19.40]^2, walks with
  quartiles 2.98 / 4.80 / 6.47 m;
* ``NormalCircularOrcaH20W0_back_{1..10}`` (200): starts on a radius-8 circle about (15, 15),
  goal the antipode, target at (5, 15) and robot at (3.5, 15).
"""

from __future__ import annotations

import numpy as np
import pytest

from followbench.scenario import build_instance
from followbench_scenarios.crowds import (
    RELEASED_MIN_WALK_M,
    RELEASED_START_GAP_M,
    Circular,
    Parallel,
    Perpendicular,
    RandomCrowd,
)

SEEDS = range(100)


def _people(
    seed: int, routes: str = "released", humans: int = 20, scene: type = Perpendicular
) -> tuple[np.ndarray, np.ndarray]:
    world = build_instance(scene, {"humans": humans, "routes": routes}, seed)
    starts = np.array([h.start for h in world.humans])
    goals = np.array([h.waypoints[-1] for h in world.humans])
    return starts, goals


@pytest.fixture(scope="module")
def released() -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    per_seed = [_people(s) for s in SEEDS]
    starts = np.concatenate([p[0] for p in per_seed])
    goals = np.concatenate([p[1] for p in per_seed])
    return starts, goals, [p[0] for p in per_seed]


def test_every_person_walks_along_y_towards_the_targets_line(released) -> None:
    starts, goals, _ = released
    assert starts.shape == (2000, 2)
    assert np.all((starts >= 10.0) & (starts <= 20.0))
    assert np.all((goals[:, 1] >= 10.0) & (goals[:, 1] <= 20.0))
    assert np.array_equal(goals[:, 0], starts[:, 0])
    below = starts[:, 1] < 15.0
    assert np.all(goals[below, 1] >= starts[below, 1] + RELEASED_MIN_WALK_M - 1e-9)
    assert np.all(goals[~below, 1] <= starts[~below, 1] - RELEASED_MIN_WALK_M + 1e-9)


def test_starts_are_spaced_as_in_the_release(released) -> None:
    for s in released[2]:
        d = np.hypot(*(s[:, None, :] - s[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert d.min() >= RELEASED_START_GAP_M - 1e-9


def test_the_walks_have_the_release_files_distribution(released) -> None:
    starts, goals, _ = released
    walk = np.abs(goals[:, 1] - starts[:, 1])
    q1, med, q3 = np.percentile(walk, [25, 50, 75])
    # the release's files: 2.45 / 4.06 / 5.64 m (2000 people; a quartile's sampling error here ~0.1 m)
    assert abs(q1 - 2.45) < 0.3 and abs(med - 4.06) < 0.3 and abs(q3 - 5.64) < 0.3
    assert abs(np.corrcoef(starts[:, 1], goals[:, 1])[0, 1] - (-0.374)) < 0.08
    crossing = np.mean((starts[:, 1] - 15.0) * (goals[:, 1] - 15.0) < 0)
    assert 0.70 < crossing < 0.87
    # uniform starts: every 1 m band of y holds about a tenth of them
    counts = np.histogram(starts[:, 1], bins=10, range=(10.0, 20.0))[0]
    assert counts.min() > 140 and counts.max() < 260


def test_the_default_routes_are_unchanged_and_released_ones_are_seeded() -> None:
    s0, g0 = _people(3, routes="followbench")
    walk = np.abs(g0[:, 1] - s0[:, 1])
    # ours: 5..10 m walks (clipped at 1 / 29 m), either direction
    assert np.all(walk <= 10.0 + 1e-9) and np.mean(walk >= 5.0 - 1e-9) > 0.8
    a, b = _people(7), _people(7)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(_people(8)[0], a[0])


@pytest.mark.parametrize("scene", [Perpendicular, Parallel, RandomCrowd, Circular])
def test_thirty_people_still_fit_and_starts_are_spaced(scene: type) -> None:
    for seed in range(5):
        starts, _ = _people(seed, humans=30, scene=scene)
        assert starts.shape == (30, 2)
        d = np.hypot(*(starts[:, None, :] - starts[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert d.min() >= RELEASED_START_GAP_M - 1e-9


def _pooled(scene: type, seeds: range = range(60)) -> tuple[np.ndarray, np.ndarray]:
    pairs = [_people(s, scene=scene) for s in seeds]
    return np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs])


def test_parallel_walks_along_x_in_two_bands_as_released() -> None:
    one_s, _ = _people(2, scene=Parallel)
    assert np.all((one_s[:10, 1] >= 15.6) & (one_s[:10, 1] <= 19.4))
    assert np.all((one_s[10:, 1] >= 10.6) & (one_s[10:, 1] <= 14.4))
    starts, goals = _pooled(Parallel)
    assert np.array_equal(goals[:, 1], starts[:, 1])
    assert np.all((starts[:, 0] >= 10.6) & (starts[:, 0] <= 19.4))
    assert np.all((goals[:, 0] >= 0.6) & (goals[:, 0] <= 29.4))
    walk = np.abs(goals[:, 0] - starts[:, 0])
    assert walk.min() >= 2.0 - 1e-9 and walk.max() <= 15.0 + 1e-9
    assert 0.45 < np.mean(goals[:, 0] > starts[:, 0]) < 0.55
    q1, med, q3 = np.percentile(walk, [25, 50, 75])
    assert abs(q1 - 4.69) < 0.5 and abs(med - 7.74) < 0.5 and abs(q3 - 10.78) < 0.5


def test_random_crowd_is_uniform_on_the_released_square() -> None:
    starts, goals = _pooled(RandomCrowd)
    for a in (starts, goals):
        assert np.all((a >= 10.6) & (a <= 19.4))
    walk = np.hypot(*(goals - starts).T)
    assert walk.min() >= RELEASED_MIN_WALK_M - 1e-9
    q1, med, q3 = np.percentile(walk, [25, 50, 75])
    assert abs(q1 - 2.98) < 0.35 and abs(med - 4.80) < 0.35 and abs(q3 - 6.47) < 0.35
    assert abs(np.corrcoef(starts[:, 0], goals[:, 0])[0, 1]) < 0.1


def test_circular_uses_the_released_eight_metre_circle_and_target_start() -> None:
    world = build_instance(Circular, {"humans": 20, "routes": "released"}, 4)
    starts = np.array([h.start for h in world.humans])
    goals = np.array([h.waypoints[-1] for h in world.humans])
    assert np.allclose(np.hypot(starts[:, 0] - 15.0, starts[:, 1] - 15.0), 8.0)
    assert np.allclose(starts + goals, 30.0)
    assert world.target.start == (5.0, 15.0)
    assert (world.robot_start.x, world.robot_start.y) == pytest.approx((3.5, 15.0))
    default = build_instance(Circular, {"humans": 20}, 4)
    assert default.target.start == (8.0, 15.0)


def test_instant_people_accel_lifts_everyones_acceleration_limit() -> None:
    from followbench.scenario import INSTANT_ACCEL_MPS2

    instant = build_instance(Parallel, {"people_accel": "instant", "routes": "released"}, 0)
    people = (instant.target, *instant.humans)
    assert all(p.a_max_mps2 == INSTANT_ACCEL_MPS2 for p in people)
    default = build_instance(Parallel, {"routes": "released"}, 0)
    assert all(p.a_max_mps2 == 1.0 for p in (default.target, *default.humans))
    # nothing else changes: same people, same routes
    assert [h.waypoints for h in instant.humans] == [h.waypoints for h in default.humans]


def test_released_robot_avoidance_reaches_the_orca_model() -> None:
    world = build_instance(Perpendicular, {"robot_avoidance": "released"}, 0)
    assert world.crowd.param_dict() == {"robot_rule": "released", "safe_dist": 0.5}
    # the default world is the one stored before the parameter existed
    assert build_instance(Perpendicular, {}, 0).crowd.param_dict() == {"safe_dist": 0.5}
