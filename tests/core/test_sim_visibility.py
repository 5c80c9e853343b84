"""Analytic visibility: hand-worked occlusion cases (each with the value the definition in
docs/simulator.md gives, worked out below) and a densely sampled reference."""

from __future__ import annotations

import math
import warnings
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from followbench.sim import geometry as geo
from followbench.sim import visibility as vis
from followbench.sim.visibility import union_length, visible_fractions
from followbench.sim.world import StaticWorld, compile_world, validate_world
from followbench.types import AgentSpec, CircleObstacle, PolygonObstacle, RobotState, VisibilitySpec, WorldSpec

SPEC = VisibilitySpec()


def world(*obstacles, target=(0.0, 19.0), humans=()):  # type: ignore[no-untyped-def]
    return WorldSpec(
        bounds=(-20, -20, 20, 20),
        obstacles=tuple(obstacles),
        robot_start=RobotState(x=0, y=0, theta=0),
        target=AgentSpec(id=0, start=target, waypoints=()),
        humans=tuple(AgentSpec(id=i + 1, start=h, waypoints=()) for i, h in enumerate(humans)),
    )


def static(*obstacles):  # type: ignore[no-untyped-def]
    return compile_world(world(*obstacles))


def frac(people, radii=None, sw=None, spec=SPEC, theta=0.0, sensor=(0.0, 0.0)):  # type: ignore[no-untyped-def]
    p = np.asarray(people, dtype=float)
    r = np.full(len(p), 0.3) if radii is None else np.asarray(radii, dtype=float)
    return visible_fractions(sensor, theta, p, r, static() if sw is None else sw, spec)


def sampled(sensor, theta, pts, r, sw: StaticWorld, spec: VisibilitySpec, k: int):  # type: ignore[no-untyped-def]
    """The definition by dense angular sampling: for each person, ``k`` rays at the middles
    of ``k`` equal parts of its extent, each occluded when outside the FOV or when a ray
    cast against every other disk, circle obstacle and polygon edge (no culling of any
    kind) meets one before the person's disk; a body containing the sensor hides all.
    Returns the fractions and, per person, how often the sampled occlusion flips along
    the extent (the sampling error is below (flips + 2) / k)."""
    s = np.asarray(sensor, dtype=float)
    pts = np.asarray(pts, dtype=float)
    n = len(pts)
    f = np.zeros(n)
    flips = np.zeros(n, dtype=int)
    d = np.hypot(*(pts - s).T)
    if (d <= r).any():
        f[d <= r] = 1.0
        return f, flips
    in_static = bool(sw.circles.shape[0]) and bool((np.hypot(*(sw.circles[:, :2] - s).T) <= sw.circles[:, 2]).any())
    if sw.segments.shape[0]:
        in_static |= bool(geo.points_in_polygons(s[None], sw.segments, sw.segment_owner, sw.n_obstacles).any())
        in_static |= bool((geo.point_segment_distances(s[None], sw.segments) == 0.0).any())
    if in_static:
        return f, flips
    for i in range(n):
        if d[i] - r[i] > spec.range_m:
            continue
        half = math.asin(r[i] / d[i])
        u = math.atan2(pts[i, 1] - s[1], pts[i, 0] - s[0]) + half * ((np.arange(k) + 0.5) / k * 2 - 1)
        dirs = np.column_stack((np.cos(u), np.sin(u)))
        tc = geo.ray_circle_hits(s, dirs, np.column_stack((pts, r)))
        own = tc[:, i].copy()
        tc[:, i] = np.inf
        first = tc.min(axis=1)
        if sw.circles.shape[0]:
            first = np.minimum(first, geo.ray_circle_hits(s, dirs, sw.circles).min(axis=1))
        if sw.segments.shape[0]:
            first = np.minimum(first, geo.ray_segment_hits(s, dirs, sw.segments).min(axis=1))
        occ = first < own
        if spec.fov_rad < 2 * math.pi - 1e-12:
            occ |= np.abs((u - theta + math.pi) % (2 * math.pi) - math.pi) > 0.5 * spec.fov_rad
        f[i] = 1.0 - occ.mean()
        flips[i] = int(np.count_nonzero(occ[1:] != occ[:-1]))
    return f, flips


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


# ---------------------------------------------------------------------------- occluders beyond range_m


# The target at (5.3, 0), r = 0.3: its near side is exactly at the 5 m range (in range), its
# flanks at sqrt(5.3^2 - 0.3^2) = 5.29 m, and its half-extent is a = asin(0.3 / 5.3).
A_T = math.asin(0.3 / 5.3)


def test_wall_faces_just_beyond_range_hide_the_flanks() -> None:
    # Two 1 cm thick walls whose faces lie on x = 5.02, from y = +-0.14 outwards (lower edges
    # along the line of sight, so they cover no arc). The face is hit at (5.02, 5.02 tan u);
    # the disk's part with x <= 5.02 has |y| <= sqrt(0.3^2 - 0.28^2) = 0.108 < 5.0 * 0.14 / 5.02,
    # so wherever the face is, it is met first: the directions |u| >= atan(0.14 / 5.02) are
    # occluded, f = atan(0.14 / 5.02) / a. (The faces' lines are 5.02 m away: a cull at
    # range_m dropped them and gave 1.0.)
    y0 = 0.14
    up = PolygonObstacle(vertices=((5.02, y0), (5.03, y0 * 5.03 / 5.02), (5.03, 1.0), (5.02, 1.0)))
    down = PolygonObstacle(vertices=((5.02, -y0), (5.02, -1.0), (5.03, -1.0), (5.03, -y0 * 5.03 / 5.02)))
    validate_world(world(up, down, target=(5.3, 0.0)))  # a valid world: the target clears both walls
    got = frac([[5.3, 0.0]], sw=static(up, down))
    assert got[0] == pytest.approx(math.atan(y0 / 5.02) / A_T, abs=1e-12)  # 0.4923


def test_pillar_just_beyond_range_hides_a_flank() -> None:
    # A 2 cm pillar 5.1 m away on the bearing of the target's upper flank (its near side at
    # 5.08 m > range_m): it covers [a - asin(0.02 / 5.1), a + ...]; along the lower end of that
    # arc the pillar is met at 5.1 m and the target only at 5.125 m, so it wins the part
    # inside the target's extent, [a - asin(0.02 / 5.1), a]: f = 1 - asin(0.02 / 5.1) / (2 a).
    c = (5.1 * math.cos(A_T), 5.1 * math.sin(A_T))
    pillar = CircleObstacle(center=c, radius=0.02)
    validate_world(world(pillar, target=(5.3, 0.0)))
    got = frac([[5.3, 0.0]], sw=static(pillar))
    assert got[0] == pytest.approx(1.0 - math.asin(0.02 / 5.1) / (2 * A_T), abs=1e-12)  # 0.9654


def test_person_beyond_range_still_occludes() -> None:
    # The same with a 5 cm person 5.08 m away (near side 5.03 m: out of range itself, f = 0).
    c = (5.08 * math.cos(A_T), 5.08 * math.sin(A_T))
    got = frac([[5.3, 0.0], c], radii=[0.3, 0.05])
    assert got[0] == pytest.approx(1.0 - math.asin(0.05 / 5.08) / (2 * A_T), abs=1e-12)  # 0.9131
    assert got[1] == 0.0


# ---------------------------------------------------------------------------- the sensor inside a body


BOX = PolygonObstacle(vertices=((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)))
# an L whose inner corner is at the origin (non-convex: the even-odd test, not half-planes)
ELL = PolygonObstacle(vertices=((-1.0, -1.0), (3.0, -1.0), (3.0, 0.0), (0.0, 0.0), (0.0, 3.0), (-1.0, 3.0)))


@pytest.mark.parametrize(
    ("obstacle", "sensor", "expect"),
    [
        (BOX, (0.0, 0.0), 0.0),  # inside a wall
        (BOX, (1.0, 0.3), 0.0),  # on its boundary (the body is closed)
        (CircleObstacle(center=(0.1, 0.0), radius=0.5), (0.0, 0.0), 0.0),  # inside a pillar
        (ELL, (-0.5, 1.5), 0.0),  # inside a non-convex polygon
        (ELL, (0.0, 0.0), 0.0),  # on its inner corner
        (ELL, (0.5, 0.5), 1.0),  # inside its bounding box, not in it: the target at (2, 2) is in plain view
    ],
)
def test_a_body_containing_the_sensor_hides_everybody(obstacle, sensor, expect) -> None:  # type: ignore[no-untyped-def]
    # the body meets every ray at t = 0, before the target (the old back-face cull let the
    # target be seen through it: 1.0)
    assert frac([[2.0, 2.0]], sw=static(obstacle), sensor=sensor).tolist() == [expect]


def test_sensor_inside_a_person() -> None:
    # that person fills the view (f = 1) and hides the other one (f = 0, not 1)
    assert frac([[3.0, 0.0], [0.1, 0.1]]).tolist() == [0.0, 1.0]


# ---------------------------------------------------------------------------- overlapping bodies


def test_person_pushed_into_a_wall() -> None:
    # The wall face x = 5 cuts the target (centre (5.1, 0), r = 0.3) at (5, +-sqrt(0.08)). The cap
    # in front of the face is seen within |u| < atan(sqrt(0.08) / 5) and is met before the face
    # there; beyond, the face is met first (the flanks are behind it). f = atan(sqrt(0.08) / 5)
    # / asin(0.3 / 5.1) = 0.9601 (the single ray at the lower end gave 0).
    wall = PolygonObstacle(vertices=((5.0, -2.0), (6.0, -2.0), (6.0, 2.0), (5.0, 2.0)))
    got = frac([[5.1, 0.0]], sw=static(wall))
    assert got[0] == pytest.approx(math.atan(math.sqrt(0.08) / 5.0) / math.asin(0.3 / 5.1), abs=1e-12)


# Two equal disks at (4, -+0.2), r = 0.3, cross on their radical line y = 0, both at bearing 0.
# Above y = 0 a point of the upper disk's circle is outside the lower disk (its power with
# respect to the lower circle is larger by 0.8 y > 0), so every ray with u > 0 meets the upper
# body first, every ray with u < 0 the lower one. The lower disk (bearing -b, b = atan(0.2 / 4),
# half-extent a = asin(0.3 / sqrt(16.04))) is occluded on [0, a - b]: f = 1 - (a - b) / (2 a).
A_2 = math.asin(0.3 / math.sqrt(16.04))
F_2 = 1.0 - (A_2 - math.atan(0.2 / 4.0)) / (2 * A_2)  # 0.8332


def test_two_people_pushed_into_each_other() -> None:
    # the single ray at the lower end gave 1.0 and 0.666
    assert frac([[4.0, -0.2], [4.0, 0.2]]) == pytest.approx([F_2, F_2], abs=1e-12)


def test_person_pushed_into_a_pillar() -> None:
    got = frac([[4.0, -0.2]], sw=static(CircleObstacle(center=(4.0, 0.2), radius=0.3)))
    assert got[0] == pytest.approx(F_2, abs=1e-12)


@pytest.mark.parametrize("scalar_pairs", [12, -1])  # the scalar and the vectorised crossing path
def test_concentric_bodies(scalar_pairs: int) -> None:
    # Two people on the same spot hide nothing of each other (neither is met strictly before
    # the other); a person centred on a bigger pillar is inside it and hidden (f = 0), one
    # around a smaller pillar hides it (f = 1). No crossing point, no division by zero.
    with mock.patch.object(vis, "_SCALAR_PAIRS", scalar_pairs):
        assert frac([[3.0, 1.0], [3.0, 1.0]]).tolist() == [1.0, 1.0]
        assert frac([[3.0, 1.0]], sw=static(CircleObstacle(center=(3.0, 1.0), radius=0.5))).tolist() == [0.0]
        assert frac([[3.0, 1.0]], sw=static(CircleObstacle(center=(3.0, 1.0), radius=0.1))).tolist() == [1.0]


def test_vectorised_crossing_path_matches_the_scalar_one() -> None:
    # more than _SCALAR_PAIRS crossing pairs go through _crossing_arcs_vec
    with mock.patch.object(vis, "_SCALAR_PAIRS", -1):
        assert frac([[4.0, -0.2], [4.0, 0.2]]) == pytest.approx([F_2, F_2], abs=1e-12)
        wall = PolygonObstacle(vertices=((5.0, -2.0), (6.0, -2.0), (6.0, 2.0), (5.0, 2.0)))
        assert frac([[5.1, 0.0]], sw=static(wall))[0] == pytest.approx(
            math.atan(math.sqrt(0.08) / 5.0) / math.asin(0.3 / 5.1), abs=1e-12
        )


# ---------------------------------------------------------------------------- property test


def _random_world(rng: np.random.Generator) -> tuple[StaticWorld, np.ndarray, np.ndarray]:
    """Up to 3 rotated boxes and 2 pillars and 1-8 people within 6.5 m of the origin, with no
    rejection: bodies overlap each other (and sometimes contain the sensor)."""
    obs: list[PolygonObstacle | CircleObstacle] = []
    for _ in range(rng.integers(0, 4)):
        c = rng.uniform(-5.0, 5.0, 2)
        hx, hy = rng.uniform(0.05, 1.0, 2)
        th = rng.uniform(-math.pi, math.pi)
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ rot.T + c
        obs.append(PolygonObstacle(vertices=tuple(map(tuple, corners.tolist()))))
    for _ in range(rng.integers(0, 3)):
        obs.append(
            CircleObstacle(center=tuple(rng.uniform(-5.0, 5.0, 2).tolist()), radius=float(rng.uniform(0.05, 0.6)))
        )
    n = int(rng.integers(1, 9))
    ang = rng.uniform(-math.pi, math.pi, n)
    dist = rng.uniform(0.2, 6.5, n)
    pts = np.column_stack((dist * np.cos(ang), dist * np.sin(ang)))
    r = rng.uniform(0.15, 0.45, n)
    return compile_world(world(*obs)), pts, r


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), fov=st.sampled_from([2 * math.pi, 1.5 * math.pi, 0.5 * math.pi]))
def test_matches_dense_sampling_with_overlapping_bodies(seed: int, fov: float) -> None:
    rng = np.random.default_rng(seed)
    sw, pts, r = _random_world(rng)
    theta = float(rng.uniform(-math.pi, math.pi))
    spec = VisibilitySpec(fov_rad=fov)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by zero or invalid value anywhere
        got = visible_fractions((0.0, 0.0), theta, pts, r, sw, spec)
        with mock.patch.object(vis, "_SCALAR_PAIRS", -1):  # the vectorised crossing path
            got_vec = visible_fractions((0.0, 0.0), theta, pts, r, sw, spec)
    k = 2000
    ref, flips = sampled((0.0, 0.0), theta, pts, r, sw, spec, k)
    np.testing.assert_array_less(np.abs(got - ref), (flips + 2) / k + 1e-12)
    np.testing.assert_allclose(got_vec, got, atol=1e-12)
