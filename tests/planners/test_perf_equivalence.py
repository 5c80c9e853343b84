"""Equivalence checks for the speed-optimised paths: dense / kd-tree DBSCAN against
scikit-learn, LineString-fed GEOS rectangles against shapely's MultiPoint rectangles, and
the covariance-cached batched CVKF against filterpy with tracks of mixed ages and gaps."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from filterpy.kalman import KalmanFilter
from sklearn.cluster import DBSCAN

from followbench_planners.common import _kernels
from followbench_planners.common.perception import (
    _beam_intrusion_numpy,
    _dbscan_dense_numpy,
    beam_intrusion,
    dbscan,
    min_area_rectangles,
)
from followbench_planners.common.tracking import BatchedCVKF, KFParams


def _cloud(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 150))
    kind = seed % 3
    if kind == 0:
        return rng.uniform(-3, 3, (n, 2))
    if kind == 1:  # chains (long thin components, like walls)
        return np.cumsum(rng.normal(0, 0.3, (n, 2)), axis=0)
    return np.round(rng.uniform(-3, 3, (n, 2)) / 0.5) * 0.5  # many pairs exactly eps apart


@pytest.mark.parametrize("seed", range(30))
@pytest.mark.parametrize(("eps", "min_samples"), [(0.5, 3), (0.3, 2), (1.0, 5), (0.5, 1)])
def test_dense_dbscan_identical_to_sklearn(seed: int, eps: float, min_samples: int) -> None:
    pts = _cloud(seed)
    ref = DBSCAN(eps=eps, min_samples=min_samples).fit_predict(pts)
    np.testing.assert_array_equal(dbscan(pts, eps, min_samples), ref)


@pytest.mark.parametrize("seed", range(60))
def test_compiled_dense_dbscan_is_its_numpy_definition(seed: int) -> None:
    pts = _cloud(seed)
    if seed % 4 == 3:  # up to the dense path's 400 points
        pts = np.concatenate([pts, np.random.default_rng(seed).uniform(-6, 6, (250, 2))])
    for eps, min_samples in ((0.5, 3), (0.3, 2), (1.0, 5), (0.5, 1), (2.0, 6)):
        np.testing.assert_array_equal(dbscan(pts, eps, min_samples), _dbscan_dense_numpy(pts, eps, min_samples))


@pytest.mark.parametrize("seed", range(40))
def test_compiled_beam_intrusion_is_its_numpy_definition(seed: int) -> None:
    """Random clouds, walls and grids, the sensor outside, inside and on a cluster's point."""
    rng = np.random.default_rng(seed)
    hit = 0
    for case in range(40):
        pts = _cloud(seed * 40 + case)
        if pts.shape[0] < 4:
            continue
        labels = dbscan(pts, 0.5, 3)
        rects = min_area_rectangles(pts, labels)
        if rects.shape[0] == 0:
            continue
        origin = pts[0].copy() if case % 5 == 0 else rng.uniform(-3, 3, 2)
        got = beam_intrusion(rects, origin, pts, labels)
        want = _beam_intrusion_numpy(rects, origin, pts, labels)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        hit += int((want[0] > 0).any())
    assert hit  # beams that do run inside occur


_NO_COMPILE_IN_CLUSTER = r"""
import numpy as np
from followbench_planners.common import _kernels
from followbench_planners.common.perception import ObstacleExtractor

def signatures():
    return {n: tuple(getattr(_kernels, n).signatures) for n in dir(_kernels)
            if hasattr(getattr(_kernels, n), "signatures")}

ex = ObstacleExtractor()
before = signatures()
assert all(before.values()), before
rng = np.random.default_rng(3)
for n in (5, 40, 180, 399):
    ex.cluster(np.cumsum(rng.normal(0, 0.2, (n, 2)), axis=0), origin=np.zeros(2))
    ex.cluster(rng.uniform(-5, 5, (n, 2)).astype(np.float32).astype(float)[::-1], origin=np.zeros(2))
assert signatures() == before, (before, signatures())
print("ok")
"""


def test_building_the_extractor_compiles_the_kernels_so_no_cluster_compiles() -> None:
    """A first compilation (seconds) must not happen in plan() (5 s call limit): building the
    extractor (in a planner's reset()) compiles, or loads from the cache, every perception kernel
    with the signatures clustering uses (a fresh interpreter: in this one they are compiled already)."""
    import subprocess
    import sys

    _kernels.warm_up()
    proc = subprocess.run([sys.executable, "-c", _NO_COMPILE_IN_CLUSTER], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]


@pytest.mark.parametrize("seed", range(4))
def test_kdtree_dbscan_identical_to_sklearn(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts = np.concatenate([rng.uniform(-8, 8, (450, 2)), np.round(rng.uniform(-3, 3, (60, 2)) / 0.5) * 0.5])
    np.testing.assert_array_equal(dbscan(pts, 0.5, 3), DBSCAN(eps=0.5, min_samples=3).fit_predict(pts))


def _reference_rectangles(pts: np.ndarray, labels: np.ndarray) -> list[shapely.Geometry]:
    return [shapely.minimum_rotated_rectangle(shapely.MultiPoint(pts[labels == k])) for k in range(labels.max() + 1)]


@pytest.mark.parametrize("seed", range(40))
def test_rectangles_equal_shapely_multipoint_rectangles(seed: int) -> None:
    rng = np.random.default_rng(seed)
    clusters = []
    for _ in range(int(rng.integers(1, 7))):
        m = int(rng.integers(1, 30))
        c = rng.uniform(-20, 20, 2)
        shape = rng.integers(0, 3)
        if shape == 0:
            q = c + rng.normal(0, 0.5, (m, 2)) * rng.uniform(0.05, 1, 2)
        elif shape == 1:  # an exactly axis-aligned wall: a segment, thickened
            q = np.column_stack((c[0] + np.round(rng.uniform(0, 4, m), 2), np.full(m, c[1])))
        else:  # an arc
            a = np.sort(rng.uniform(0, 3, m))
            q = c + 0.4 * np.column_stack((np.cos(a), np.sin(a)))
        clusters.append(q)
    pts = np.concatenate(clusters)
    labels = np.concatenate([np.full(len(q), i) for i, q in enumerate(clusters)])
    perm = rng.permutation(len(pts))
    pts, labels = pts[perm], labels[perm]
    rects = min_area_rectangles(pts, labels)
    for r, ref in zip(rects, _reference_rectangles(pts, labels), strict=True):
        poly = shapely.Polygon(r)
        assert poly.exterior.is_ccw
        if ref.geom_type == "Polygon":
            assert poly.area == pytest.approx(ref.area, rel=1e-9, abs=1e-9)
            assert poly.normalize().equals_exact(ref.normalize(), 1e-9)
        else:  # segment / point: thickened to 5 cm
            assert poly.area > 0 and poly.buffer(1e-9).covers(ref)


def test_batched_kf_with_mixed_ages_and_gaps_matches_filterpy() -> None:
    rng = np.random.default_rng(11)
    p = KFParams(drop_after_s=0.35)
    kf = BatchedCVKF(p)
    ref: dict[int, KalmanFilter] = {}
    last: dict[int, int] = {}
    for k in range(80):
        t = 0.1 * k
        # people appear at different times, skip 1-3 steps at random and are dropped after 0.35 s
        present = np.array([i for i in range(12) if k >= 3 * i and rng.random() < 0.7], np.int64)
        z = rng.normal(size=(present.size, 4))
        tracked = set(kf.ids.tolist())  # dropped tracks (unseen > 0.35 s) start over
        kf.update(t, present, z[:, :2], z[:, 2:])
        for i, pid in enumerate(present.tolist()):
            if pid in tracked:
                f = ref[pid]
                for _ in range(k - last[pid]):
                    f.predict()
                f.update(z[i])
            else:  # new, or dropped and reborn
                f = KalmanFilter(dim_x=4, dim_z=4)
                f.x, f.F, f.H, f.P, f.R, f.Q = z[i].copy(), p.F(), np.eye(4), p.P0, p.R, p.Q
                ref[pid] = f
            last[pid] = k
        for pid in kf.ids.tolist():
            row = kf._index[pid]
            np.testing.assert_allclose(kf.x[row], ref[pid].x, rtol=0, atol=1e-9)
            np.testing.assert_allclose(kf.P[row], ref[pid].P, rtol=0, atol=1e-9)
        pred = kf.predict(20)
        for n, pid in enumerate(pred.ids.tolist()):
            f = ref[pid]
            P = f.P.copy()
            for h in range(20):
                P = p.F() @ P @ p.F().T + p.Q
                np.testing.assert_allclose(pred.covs[n, h], P[:2, :2], atol=1e-9)
