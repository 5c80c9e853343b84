"""Analytic visibility: hand-worked occlusion cases and a sampled reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.sim import geometry as geo
from followbench.sim.visibility import union_length, visible_fractions
from followbench.sim.world import compile_world
from followbench.types import AgentSpec, CircleObstacle, PolygonObstacle, RobotState, VisibilitySpec, WorldSpec

SPEC = VisibilitySpec()


def static(*obstacles):  # type: ignore[no-untyped-def]
    w = WorldSpec(
        bounds=(-20, -20, 20, 20),
        obstacles=tuple(obstacles),
        robot_start=RobotState(x=0, y=0, theta=0),
        target=AgentSpec(id=0, start=(0, 19), waypoints=()),
        humans=(),
    )
    return compile_world(w)


def frac(people, radii=None, sw=None, spec=SPEC, theta=0.0):  # type: ignore[no-untyped-def]
    p = np.asarray(people, dtype=float)
    r = np.full(len(p), 0.3) if radii is None else np.asarray(radii, dtype=float)
    return visible_fractions((0.0, 0.0), theta, p, r, static() if sw is None else sw, spec)


def test_free_line_of_sight() -> None:
    assert frac([[3.0, 0.0]]).tolist() == [1.0]


def test_behind_pillar() -> None:
    sw = static(CircleObstacle(center=(1.5, 0.0), radius=0.3))
    assert frac([[3.0, 0.0]], sw=sw).tolist() == [0.0]


def test_behind_human_and_not_the_other_way() -> None:
    f = frac([[4.0, 0.0], [2.0, 0.0]])
    assert f.tolist() == [0.0, 1.0]  # the nearer human hides the target, not vice versa


def test_half_occluded_by_wall_edge() -> None:
    # a box whose top edge lies on the line of sight: exactly the lower half of the target's extent is hidden
    sw = static(PolygonObstacle(vertices=((2.0, -3.0), (2.5, -3.0), (2.5, 0.0), (2.0, 0.0))))
    assert frac([[4.0, 0.0]], sw=sw)[0] == pytest.approx(0.5, abs=1e-12)


def test_partial_by_human_hand_computed() -> None:
    # target at 4 m (half-width asin(0.3/4)); human at 2 m on bearing b covering [b - asin(.15), b + asin(.15)]
    a_t = math.asin(0.3 / 4.0)
    a_h = math.asin(0.3 / 2.0)
    b = a_t  # human centred on the target's upper edge direction
    f = frac([[4.0, 0.0], [2.0 * math.cos(b), 2.0 * math.sin(b)]])
    hidden = min(b + a_h, a_t) - max(b - a_h, -a_t)
    assert f[0] == pytest.approx(1.0 - hidden / (2 * a_t), abs=1e-12)


def test_edge_of_range() -> None:
    f = frac([[5.3, 0.0], [-5.3 - 1e-9, 0.0]])
    assert f.tolist() == [1.0, 0.0]


def test_outside_90_deg_fov() -> None:
    spec = VisibilitySpec(fov_rad=math.pi / 2)
    f = frac([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [3.0, 3.0]], spec=spec)
    # +-45 deg FOV: ahead visible, beside and behind not, exactly on the FOV edge half visible
    assert f.tolist() == pytest.approx([1.0, 0.0, 0.0, 0.5], abs=1e-12)


def test_union_length() -> None:
    lo = np.array([[0.0, 0.5, 3.0, -1.0]])
    hi = np.array([[1.0, 2.0, 4.0, -1.0]])
    assert union_length(lo, hi, np.array([-1.0]))[0] == pytest.approx(3.0)


def test_matches_sampled_reference() -> None:
    rng = np.random.default_rng(11)
    boxes = [rng.uniform(-5, 5, 2) for _ in range(6)]
    polys = [
        PolygonObstacle(
            vertices=(
                (c[0] - 0.5, c[1] - 0.4),
                (c[0] + 0.5, c[1] - 0.4),
                (c[0] + 0.5, c[1] + 0.4),
                (c[0] - 0.5, c[1] + 0.4),
            )
        )
        for c in boxes
        if np.hypot(*c) > 1.5
    ]
    sw = static(*polys)
    people: list[np.ndarray] = []
    while len(people) < 25:
        p = rng.uniform(-6, 6, 2)
        if (
            np.hypot(*p) < 0.5
            or geo.point_segment_distances(p[None], sw.segments).min() < 0.31
            or geo.points_in_polygons(p[None], sw.segments, sw.segment_owner, sw.n_obstacles).any()
            or (people and np.hypot(*(np.array(people) - p).T).min() < 0.61)
        ):
            continue
        people.append(p)
    pts = np.array(people)
    r = np.full(len(pts), 0.3)
    got = visible_fractions((0.0, 0.0), 0.0, pts, r, sw, SPEC)
    k = 4000
    for i, c in enumerate(pts):
        d = np.hypot(*c)
        if d - 0.3 > SPEC.range_m:
            assert got[i] == 0.0
            continue
        half = math.asin(0.3 / d)
        u = math.atan2(c[1], c[0]) + half * ((np.arange(k) + 0.5) / k * 2 - 1)
        dirs = np.column_stack((np.cos(u), np.sin(u)))
        tc = geo.ray_circle_hits(np.zeros(2), dirs, np.column_stack((pts, r)))
        own = tc[:, i].copy()
        tc[:, i] = np.inf
        occ = np.minimum(tc.min(axis=1), geo.ray_segment_hits(np.zeros(2), dirs, sw.segments).min(axis=1)) < own
        assert got[i] == pytest.approx(1.0 - occ.mean(), abs=2.0 / k)
