"""CV Kalman tracking: hand-worked predictions, filterpy equivalence, identity by id."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from followbench.types import Person
from followbench_planners.common.tracking import BatchedCVKF, KFParams, TargetTracker


def _filterpy(p: KFParams, z0: np.ndarray) -> KalmanFilter:
    kf = KalmanFilter(dim_x=4, dim_z=4)
    kf.x = z0.astype(float).copy()
    kf.F = p.F()
    kf.H = np.eye(4)
    kf.P = p.P0
    kf.R = p.R
    kf.Q = p.Q
    return kf


def test_straight_walker_prediction_is_exact() -> None:
    kf = BatchedCVKF()
    v = np.array([1.0, 0.5])
    for k in range(10):
        t = 0.1 * k
        kf.update(t, np.array([7]), (np.array([2.0, -1.0]) + v * t)[None], v[None])
    pred = kf.predict(20)
    last = np.array([2.0, -1.0]) + v * 0.9
    expect = last + v * 0.1 * np.arange(1, 21)[:, None]
    np.testing.assert_allclose(pred.means[0], expect, atol=1e-12)
    assert pred.means.shape == (1, 20, 2) and pred.covs.shape == (1, 20, 2, 2)
    np.testing.assert_allclose(pred.covs[0], pred.covs[0].transpose(0, 2, 1))
    tr = np.trace(pred.covs[0], axis1=1, axis2=2)
    assert np.all(np.diff(tr) > 0)  # uncertainty grows along the horizon
    assert pred.nis[0] == pytest.approx(0.0, abs=1e-12)  # perfect measurements


def test_matches_filterpy_with_appearing_and_vanishing_people() -> None:
    rng = np.random.default_rng(3)
    p = KFParams(drop_after_s=10.0)
    kf = BatchedCVKF(p)
    ref: dict[int, KalmanFilter] = {}
    last: dict[int, int] = {}
    ids_all = np.array([40, 3, 17, 8, 25])
    for k in range(40):
        t = 0.1 * k
        # people come and go; the newcomer 3 has a smaller id than those already tracked
        present = ids_all[[k < 30, k >= 5, True, k % 4 != 0, k >= 12]]
        z = rng.normal(size=(present.size, 4))
        kf.update(t, present, z[:, :2], z[:, 2:])
        for i, pid in enumerate(present.tolist()):
            if pid not in ref:
                ref[pid] = _filterpy(p, z[i])
            else:
                for _ in range(k - last[pid]):
                    ref[pid].predict()
                ref[pid].update(z[i])
            last[pid] = k
        for pid, f in ref.items():
            row = kf._index[pid]
            np.testing.assert_allclose(kf.x[row], f.x, rtol=0, atol=1e-9)
            np.testing.assert_allclose(kf.P[row], f.P, rtol=0, atol=1e-9)
            if k > 0 and last[pid] == k and pid in kf and f.y is not None and np.any(f.y):
                nis = float(f.y @ np.linalg.inv(f.S) @ f.y)
                assert kf.nis[row] == pytest.approx(nis, abs=1e-9)
    # the batched rollout equals repeated filterpy predicts
    pred = kf.predict(20, ids=np.array([17]))
    f = ref[17]
    for h in range(20):
        f.predict()
        np.testing.assert_allclose(pred.means[0, h], f.x[:2], atol=1e-9)
        np.testing.assert_allclose(pred.covs[0, h], f.P[:2, :2], atol=1e-9)


def test_identity_kept_when_new_people_appear() -> None:
    kf = BatchedCVKF()
    kf.update(0.0, np.array([5, 9]), np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([[1.0, 0.0], [-1.0, 0.0]]))
    # a newcomer with a smaller id, listed first (the released code mismatched filters here)
    kf.update(
        0.1,
        np.array([1, 9, 5]),
        np.array([[50.0, 50.0], [9.9, 0.0], [0.1, 0.0]]),
        np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0]]),
    )
    pred = kf.predict(10)
    i5, i9, i1 = pred.index(5), pred.index(9), pred.index(1)
    assert i5 is not None and i9 is not None and i1 is not None
    np.testing.assert_allclose(pred.means[i5, -1], [1.1, 0.0], atol=1e-9)
    np.testing.assert_allclose(pred.means[i9, -1], [8.9, 0.0], atol=1e-9)
    np.testing.assert_allclose(pred.means[i1, -1], [50.0, 50.0], atol=1e-9)


def test_stale_tracks_are_dropped() -> None:
    kf = BatchedCVKF(KFParams(drop_after_s=0.5))
    kf.update(0.0, np.array([1, 2]), np.zeros((2, 2)), np.zeros((2, 2)))
    for k in range(1, 8):
        kf.update(0.1 * k, np.array([1]), np.zeros((1, 2)), np.zeros((1, 2)))
    assert 1 in kf and 2 not in kf


def test_target_track_predicts_through_occlusion() -> None:
    tt = TargetTracker()
    for k in range(5):
        tt.update(0.1 * k, Person(id=0, x=0.1 * k, y=0.0, vx=1.0, vy=0.0))
    for _ in range(30):
        tt.update(99.0, None)  # not visible: nothing to fuse, never dropped
    pred = tt.predict(20)
    assert pred is not None
    np.testing.assert_allclose(pred.means[0, -1], [0.4 + 2.0, 0.0], atol=1e-9)
