"""The cluttered room with ``layout=released``: drawn as the release's trial files are.

The reference figures are measured on the release's own files (MedlarTea/follow-bench
``socialRPF/layout_scenarios/config/``, docs/scenarios.md "The release's cluttered room"):

* ``ClutterOrcaObs20H30_back_{1..30}.yaml`` (600 boxes, 900 walks): 14 axis-aligned boxes, one per
  7.5 m cell of a 4 x 4 grid over the whole room, filled column by column from the target's
  corner; the first cell is empty in 20 files of 30 and the last one (at the goal) in all of them;
  centres within +-1.875 m (cell / 4) of their cell's centre; the other 6 boxes rotated with
  centres in [0.7, 29.4]; box edges at least 1.97 m from the target's start and 2.57 m from its
  goal; the closest two boxes 0.65 m apart; sides in [0.6, 2.0] m; people start and walk in
  [1.40, 28.60]^2, legs 2.00-4.00 m, 20 waypoints, ``goal_threshold`` 1.0;
* ``ClutterOrcaObs40H30_back_1.yaml``: 28 axis-aligned boxes on a 6 x 6 grid of 5 m cells, filled
  in the same order (first cell empty), 12 rotated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from followbench.scenario import build_instance
from followbench_scenarios.layouts import Cluttered

START, GOAL = (2.5, 2.5), (28.5, 28.5)


def _boxes(world) -> tuple[list[shapely.Polygon], list[bool]]:
    """The interior boxes (not the four walls) and whether each is axis-aligned."""
    polys, aligned = [], []
    for o in world.obstacles:
        if not o.name.startswith("box-"):
            continue
        v = np.array(o.vertices)
        polys.append(shapely.Polygon(v))
        edges = np.diff(np.vstack([v, v[:1]]), axis=0)
        aligned.append(bool(np.all(np.isclose(edges, 0.0, atol=1e-6).any(axis=1))))
    return polys, aligned


def _grid_cells(polys, aligned, k: int) -> list[tuple[int, int]]:
    cell = 30.0 / k
    return [(int(p.centroid.x // cell), int(p.centroid.y // cell)) for p, a in zip(polys, aligned, strict=True) if a]


@pytest.fixture(scope="module")
def rooms20():
    return [build_instance(Cluttered, {"obstacles": 20, "layout": "released"}, s) for s in range(40)]


def test_the_grid_fills_the_whole_room_column_by_column(rooms20) -> None:
    first_empty = 0
    for world in rooms20:
        polys, aligned = _boxes(world)
        assert len(polys) == 20 and sum(aligned) == 14
        cells = _grid_cells(polys, aligned, 4)
        assert len(set(cells)) == 14  # one box per cell
        order = [c[0] * 4 + c[1] for c in cells]
        assert order == sorted(order)  # x outer, y inner, from the target's corner
        assert (3, 3) not in cells  # the goal's cell is never reached
        first_empty += (0, 0) not in cells
        for p, a in zip(polys, aligned, strict=True):
            if a:  # within a quarter cell of its cell's centre
                cx, cy = ((p.centroid.x // 7.5) + 0.5) * 7.5, ((p.centroid.y // 7.5) + 0.5) * 7.5
                assert abs(p.centroid.x - cx) <= 1.875 + 1e-9 and abs(p.centroid.y - cy) <= 1.875 + 1e-9
    # the files: 20 of 30 (0.67); a binomial 40-draw interval around it
    assert 0.45 <= first_empty / len(rooms20) <= 0.85


def test_boxes_keep_the_files_distances(rooms20) -> None:
    room = shapely.box(0.0, 0.0, 30.0, 30.0)
    for world in rooms20:
        polys, aligned = _boxes(world)
        for i, p in enumerate(polys):
            assert room.contains(p)
            assert p.distance(shapely.Point(START)) >= 1.9 - 1e-9
            assert p.distance(shapely.Point(GOAL)) >= 1.9 - 1e-9
            assert min(p.distance(q) for j, q in enumerate(polys) if j != i) >= 0.6 - 1e-9
            w, h = sorted(np.ptp(np.array(p.exterior.coords), axis=0)) if aligned[i] else (0.6, 0.6)
            assert w >= 0.6 - 1e-6 and h <= 2.0 + 1e-6
    rotated = np.array([[p.centroid.x, p.centroid.y] for w in rooms20 for p, a in zip(*_boxes(w)) if not a])
    # spread over the whole room as in the files ([0.7, 29.4]), not over the central [3.5, 26.5]
    assert rotated.min() < 2.5 and rotated.max() > 27.5


def test_forty_boxes_use_a_six_by_six_grid() -> None:
    for seed in range(5):
        world = build_instance(Cluttered, {"obstacles": 40, "layout": "released"}, seed)
        polys, aligned = _boxes(world)
        assert len(polys) == 40 and sum(aligned) == 28
        cells = _grid_cells(polys, aligned, 6)
        assert len(set(cells)) == 28
        assert [c[0] * 6 + c[1] for c in cells] == sorted(c[0] * 6 + c[1] for c in cells)


def test_walks_are_the_files_legs_inside_their_square(rooms20) -> None:
    legs = []
    for world in rooms20[:10]:
        assert len(world.humans) == 30
        for h in world.humans:
            pts = np.array([h.start, *h.waypoints])
            assert len(h.waypoints) == 20
            assert np.all((pts >= 1.4) & (pts <= 28.6))
            assert h.goal_threshold_m == 1.0
            d = np.hypot(*np.diff(pts, axis=0).T)
            # a walk that reaches a dead end continues from its start (the generator's rule)
            from_start = np.hypot(*(pts[1:] - pts[0]).T)
            ok = ((d >= 2.0 - 1e-6) & (d <= 4.0 + 1e-6)) | ((from_start >= 2.0 - 1e-6) & (from_start <= 4.0 + 1e-6))
            assert ok.all()
            legs.extend(d[(d >= 2.0 - 1e-6) & (d <= 4.0 + 1e-6)])
    legs = np.array(legs)
    # the files: uniform on [2, 4] (mean 2.95); ours 2..3.5 m by default
    assert 2.85 <= legs.mean() <= 3.05 and legs.max() > 3.8


def test_the_default_layout_is_unchanged_and_the_two_differ() -> None:
    ours = build_instance(Cluttered, {"obstacles": 20}, 3)
    released = build_instance(Cluttered, {"obstacles": 20, "layout": "released"}, 3)
    centres = np.array([[shapely.Polygon(o.vertices).centroid.x] for o in ours.obstacles if o.name.startswith("box-")])
    assert centres.min() >= 3.5 - 1e-9 and centres.max() <= 26.5 + 1e-9  # the central region
    assert all(h.goal_threshold_m == pytest.approx(0.1) for h in ours.humans)
    assert [o.vertices for o in ours.obstacles] != [o.vertices for o in released.obstacles]
    assert dict(released.meta)["params"] != dict(ours.meta)["params"]
    assert math.isclose(ours.target.goal_threshold_m, 1.0) and math.isclose(released.target.goal_threshold_m, 1.0)
