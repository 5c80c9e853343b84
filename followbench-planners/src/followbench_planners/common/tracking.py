"""Constant-velocity Kalman tracking and prediction of people, keyed by person id.

The released Follow-Bench code (``traj_predictor/cvkf.py``, see
MedlarTea/follow-bench ``socialRPF/traj_predictor/cvkf.py``) runs one filterpy ``KalmanFilter`` per person on the state
``(x, y, vx, vy)`` with a full-state measurement (position and velocity), ``F`` = constant
velocity, ``P0 = diag(0.1^2)``, ``R = diag(0.5^2)``, ``Q = diag(0.05^2)`` and a 2 s /
20-step rollout; the normalised innovation squared (NIS) of the last update is its
uncertainty signal (MPC w/ Traj. stops when NIS > 4, paper Tab. appendixHyperparams).

Defects of the released predictor fixed here:

* filters were created once, for the agents present at the first call, and matched to
  agents by position in a sorted id list, so filters and people got mixed up as soon as
  someone new appeared. Here every track is keyed by its person id;
* a measurement after a gap of ``k`` steps was treated as one step apart. Here the
  filter is propagated ``k`` steps (``F^k``, accumulated ``Q``) before the update.

:class:`BatchedCVKF` filters all tracks at once with numpy (the filterpy equations; the
Joseph-form covariance update is replaced by its equal (I - K) P; tested against filterpy to 1e-9).
A track not measured for ``drop_after_s`` is dropped. The target uses its own instance
(:class:`TargetTracker`) that never drops, so that the search module can keep predicting
through occlusion: the prediction of an unseen track is the constant-velocity
extrapolation of its last filtered state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from followbench.types import FloatArray, IntArray, Person, readonly

__all__ = ["BatchedCVKF", "KFParams", "TargetTracker", "TrackPrediction"]


@dataclass(frozen=True, slots=True, kw_only=True)
class KFParams:
    """CVKF noise model; defaults are the released ``cvkf.py`` values.

    All standard deviations are per state component: positions in m, velocities in m/s.
    """

    dt_s: float = 0.1
    p0_pos_std: float = 0.1
    p0_vel_std: float = 0.1
    r_pos_std: float = 0.5
    r_vel_std: float = 0.5
    q_pos_std: float = 0.05
    q_vel_std: float = 0.05
    #: A track not measured for longer than this is forgotten (s); ``inf`` keeps it.
    drop_after_s: float = 1.0

    def F(self, steps: int = 1) -> FloatArray:
        """Constant-velocity transition over ``steps`` periods, (4, 4)."""
        f = np.eye(4)
        f[0, 2] = f[1, 3] = self.dt_s * steps
        return f

    @property
    def P0(self) -> FloatArray:
        return np.diag([self.p0_pos_std**2] * 2 + [self.p0_vel_std**2] * 2)

    @property
    def R(self) -> FloatArray:
        return np.diag([self.r_pos_std**2] * 2 + [self.r_vel_std**2] * 2)

    @property
    def Q(self) -> FloatArray:
        return np.diag([self.q_pos_std**2] * 2 + [self.q_vel_std**2] * 2)


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackPrediction:
    """Predicted future of ``N`` tracks over ``H`` steps of ``dt_s``.

    ``means[i, k]`` is track ``i``'s position ``k + 1`` steps after ``t0_s`` (m);
    ``covs[i, k]`` its 2x2 position covariance (m^2); ``velocities[i]`` the filtered
    velocity (m/s, constant under the CV model); ``nis[i]`` the NIS of its last update
    (0 before the second measurement); ``age_s[i]`` the time since it was last measured.
    """

    ids: IntArray
    t0_s: float
    dt_s: float
    means: FloatArray
    covs: FloatArray
    velocities: FloatArray
    nis: FloatArray
    age_s: FloatArray

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def index(self, person_id: int) -> int | None:
        hit = np.flatnonzero(self.ids == person_id)
        return int(hit[0]) if hit.size else None


class _CovarianceTable:
    """The distinct covariances of one noise model and the cached updates and rollouts
    between them (see the note in :class:`BatchedCVKF`)."""

    _shared: dict[tuple[float, ...], _CovarianceTable] = {}

    def __init__(self, p0: FloatArray) -> None:
        self.covs: list[FloatArray] = [p0]
        self.ids: dict[bytes, int] = {p0.tobytes(): 0}
        # every covariance also in one growing (capacity, 4, 4) buffer, for gathers by id (a fresh
        # np.stack of the whole list per new covariance cost 0.4 ms a call in crowds)
        self._stack = np.empty((64, *p0.shape))
        self._stack[0] = p0
        self.update: dict[tuple[int, int], tuple[FloatArray, FloatArray, FloatArray, int]] = {}
        self.roll: dict[tuple[int, int], FloatArray] = {}
        # F^k with its accumulated process noise, and their stacks for rollouts
        self.prop: dict[int, tuple[FloatArray, FloatArray]] = {}
        self.rollout: dict[int, tuple[FloatArray, FloatArray]] = {}

    @classmethod
    def shared(cls, params: KFParams, renew: bool = False) -> _CovarianceTable:
        key = tuple(float(getattr(params, f)) for f in params.__dataclass_fields__ if f != "drop_after_s")
        table = cls._shared.get(key)
        if table is None or renew:
            table = cls._shared[key] = cls(params.P0)
            BatchedCVKF._warm_table(params, table)
        return table

    def cov_id(self, P: FloatArray) -> int:
        key = P.tobytes()
        cid = self.ids.get(key)
        if cid is None:
            cid = len(self.covs)
            self.covs.append(P.copy())
            self.ids[key] = cid
            if cid == self._stack.shape[0]:  # full: double the capacity
                grown = np.empty((2 * cid, *self._stack.shape[1:]))
                grown[:cid] = self._stack
                self._stack = grown
            self._stack[cid] = P
        return cid

    def table(self) -> FloatArray:
        """All covariances stacked, (C, 4, 4) (for gathers by id; a view, not to be written)."""
        return self._stack[: len(self.covs)]


class BatchedCVKF:
    """Constant-velocity Kalman filters for many people at once, keyed by id.

    State per track: ``x`` = (x, y, vx, vy) and its covariance ``P``; the measurement is
    the full state (the position and velocity an observation reports), ``H = I``. Call
    :meth:`update` once per step with the people seen at that step.
    """

    def __init__(self, params: KFParams | None = None) -> None:
        self.params = params or KFParams()
        p = self.params
        self._R = p.R
        self._Q = p.Q
        self.reset()
        self._ct = _CovarianceTable.shared(p)

    def reset(self) -> None:
        self.ids: IntArray = np.zeros(0, np.int64)
        self.x: FloatArray = np.zeros((0, 4))
        self.P: FloatArray = np.zeros((0, 4, 4))
        self.t_last: FloatArray = np.zeros(0)
        self.nis: FloatArray = np.zeros(0)
        #: per track: the id of its covariance in ``_covs`` (see :meth:`_covariance_update`)
        self._cid: IntArray = np.zeros(0, np.int64)
        self._index: dict[int, int] = {}
        #: every track has the same covariance id and the same last update time (the usual
        #: state: the same people measured every step): updates skip the per-track checks
        self._uniform = False

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def __contains__(self, person_id: int) -> bool:
        return int(person_id) in self._index

    # ------------------------------------------------------------------ internals

    def _propagation(self, k: int) -> tuple[FloatArray, FloatArray]:
        """``(F^k, Q_k)`` with ``Q_k = sum_{i<k} F^i Q F^iT`` (``k`` filterpy predicts)."""
        ct = self._ct
        hit = ct.prop.get(k)
        if hit is None:
            F = self.params.F()
            Fk, Qk = np.eye(4), np.zeros((4, 4))
            for _ in range(k):
                Fk = F @ Fk
                Qk = F @ Qk @ F.T + self._Q
            hit = (Fk, Qk)
            ct.prop[k] = hit
        return hit

    def _rollout(self, horizon: int) -> tuple[FloatArray, FloatArray]:
        """Stacked ``F^k`` and ``Q_k`` for k = 1..horizon, shapes (H, 4, 4)."""
        ct = self._ct
        hit = ct.rollout.get(horizon)
        if hit is None:
            pairs = [self._propagation(k) for k in range(1, horizon + 1)]
            hit = (np.stack([a for a, _ in pairs]), np.stack([b for _, b in pairs]))
            ct.rollout[horizon] = hit
        return hit

    # Covariance caching. With H = I and constant Q and R the covariance recursion does not
    # depend on the measurements: a track's P is a function of its history of update gaps
    # only, and every track with the same history (e.g. born together, measured every
    # step) has the same P. Each track therefore carries the id of its P in a table of
    # distinct covariances; the update (Fk, gain K, S^-1, next id) is computed once per
    # (id, gap) and reused by every track and every later step. The table is shared by all
    # filters with the same noise model in the process (a pure function of it), so later
    # episodes and planners start warm. The recursion converges (to a float fixed point,
    # ~160 steps from P0 at the released noise, deduplicated by value), so the table stays
    # small; a filter whose table grows past ``_COV_CACHE_MAX`` starts a fresh one.

    _COV_CACHE_MAX = 4096

    def _renew_covariance_table(self) -> None:
        """Start a fresh table (shared from now on) and re-key the live tracks by value."""
        self._ct = _CovarianceTable.shared(self.params, renew=True)
        if len(self.P):
            self._cid = np.array([self._cov_id(P) for P in self.P], np.int64)

    @property
    def _covs(self) -> list[FloatArray]:
        return self._ct.covs

    def _cov_id(self, P: FloatArray) -> int:
        return self._ct.cov_id(P)

    def _covariance_update(self, cid: int, k: int) -> tuple[FloatArray, FloatArray, FloatArray, int]:
        """``(F^k, K, S^-1, next id)`` of a track with covariance ``cid`` measured after
        ``k`` periods (filterpy's predict x k, then update with H = I; the Joseph form
        equals (I - K) P for the optimal gain, symmetrised)."""
        ct = self._ct
        hit = ct.update.get((cid, k))
        if hit is None:
            Fk, Qk = self._propagation(k)
            P = Fk @ ct.covs[cid] @ Fk.T + Qk
            SI = np.asarray(np.linalg.inv(P + self._R), dtype=np.float64)
            K = P @ SI
            P = P - K @ P
            P = 0.5 * (P + P.T)
            new: tuple[FloatArray, FloatArray, FloatArray, int] = (Fk, K, SI, ct.cov_id(P))
            ct.update[(cid, k)] = new
            return new
        return hit

    def _covariance_rollout(self, cid: int, horizon: int) -> FloatArray:
        """Position covariances (H, 2, 2) of the rollout from covariance ``cid``."""
        ct = self._ct
        hit = ct.roll.get((cid, horizon))
        if hit is None:
            P = ct.covs[cid]
            kk = (self.params.dt_s * np.arange(1, horizon + 1))[:, None, None]
            _, Qs = self._rollout(horizon)
            # position block of F^k P F^kT + Q_k with F^k = [[I, k dt I], [0, I]]:
            # Ppp + k dt (Ppv + Pvp) + (k dt)^2 Pvv + Q_k
            hit = P[:2, :2] + kk * (P[:2, 2:] + P[2:, :2]) + (kk * kk) * P[2:, 2:] + Qs[:, :2, :2]
            hit.flags.writeable = False
            ct.roll[(cid, horizon)] = hit
        return hit

    @staticmethod
    def _warm_table(params: KFParams, table: _CovarianceTable) -> None:
        kf = BatchedCVKF.__new__(BatchedCVKF)
        kf.params, kf._R, kf._Q, kf._ct = params, params.R, params.Q, table
        kf.warm()

    def warm(self, steps: int = 400) -> None:
        """Fill the table along the every-step history from ``P0`` (until it reaches its
        fixed point, at most ``steps`` updates): what every continuously seen track walks
        through. Called once per shared table."""
        cid = 0
        for _ in range(steps):
            nxt = self._covariance_update(cid, 1)[3]
            if nxt == cid:
                break
            cid = nxt

    def _rebuild_index(self) -> None:
        self._index = {int(i): n for n, i in enumerate(self.ids.tolist())}

    # ------------------------------------------------------------------ public API

    def update(self, t_s: float, ids: IntArray, positions: FloatArray, velocities: FloatArray) -> None:
        """Fuse the people measured at time ``t_s`` (s): ``ids`` (M,), ``positions`` and
        ``velocities`` (M, 2). New ids start a track at the measurement (``P0``); known
        ids are predicted over the elapsed steps, then updated (filterpy equations).
        Tracks unseen for more than ``drop_after_s`` are dropped afterwards."""
        p = self.params
        if len(self._ct.update) > self._COV_CACHE_MAX:
            self._renew_covariance_table()
        ids = np.asarray(ids, np.int64).reshape(-1)
        z = np.concatenate(
            [np.asarray(positions, float).reshape(-1, 2), np.asarray(velocities, float).reshape(-1, 2)], axis=1
        )
        n_old = len(self)
        rows: IntArray | slice
        if ids.shape[0] == n_old and n_old and bool((ids == self.ids).all()):
            rows = slice(None)  # the usual case: the same people as last time (views, no gathers)
            known = None
            zk = z
        else:
            get = self._index.get
            idx = np.array([get(i, -1) for i in ids.tolist()], np.int64)
            known = idx >= 0
            rows = idx[known]
            zk = z[known]
        n_rows = n_old if isinstance(rows, slice) else int(rows.size)
        if n_rows:
            if known is None and self._uniform:
                # one history for all, known without looking (the same steps as below: np.rint
                # and round both round half to even)
                steps = None
                c0, k0 = int(self._cid[0]), max(round((t_s - float(self.t_last[0])) / p.dt_s), 1)
                uniform = True
            else:
                steps = np.maximum(np.rint((t_s - self.t_last[rows]) / p.dt_s).astype(np.int64), 1)
                cids = self._cid[rows]
                c0, k0 = int(cids[0]), int(steps[0])
                uniform = bool((cids == c0).all()) and bool((steps == k0).all())
            if uniform:
                self._fuse_one_history(rows, zk, c0, k0, t_s)
            else:
                assert steps is not None
                x = self.x[rows]
                key = cids * (int(steps.max()) + 1) + steps
                inv = np.unique(key, return_inverse=True)[1]
                first = np.unique(inv.reshape(-1), return_index=True)[1]
                ups = [self._covariance_update(int(cids[i]), int(steps[i])) for i in first.tolist()]
                g = inv.reshape(-1)
                Fk = np.stack([u[0] for u in ups])[g]
                K = np.stack([u[1] for u in ups])[g]
                SI = np.stack([u[2] for u in ups])[g]
                ncs = np.array([u[3] for u in ups], np.int64)[g]
                x = (Fk @ x[:, :, None])[:, :, 0]
                y = zk - x
                x += (K @ y[:, :, None])[:, :, 0]
                self.nis[rows] = (y * (SI @ y[:, :, None])[:, :, 0]).sum(axis=1)
                self._cid[rows] = ncs
                self.P[rows] = self._ct.table()[ncs]
                self.x[rows] = x
                self.t_last[rows] = t_s
        if known is None:
            # every track was measured now: none is new, none is stale
            self._uniform = uniform if n_rows else False
            return
        self._uniform = False
        new = ~known
        if new.any():
            # an id seen twice in one call would create two tracks: keep the first
            new_ids, first = np.unique(ids[new], return_index=True)
            zn = z[new][first]
            n = new_ids.shape[0]
            self.ids = np.concatenate([self.ids, new_ids])
            self.x = np.concatenate([self.x, zn])
            self.P = np.concatenate([self.P, np.broadcast_to(p.P0, (n, 4, 4))])
            self.t_last = np.concatenate([self.t_last, np.full(n, float(t_s))])
            self.nis = np.concatenate([self.nis, np.zeros(n)])
            self._cid = np.concatenate([self._cid, np.zeros(n, np.int64)])
            self._rebuild_index()
        self.drop_stale(t_s)

    def _fuse_one_history(self, rows: IntArray | slice, zk: FloatArray, cid: int, k: int, t_s: float) -> None:
        """Update the tracks ``rows``, which all have covariance ``cid`` and were last measured
        ``k`` periods ago (the usual case), with their measurements ``zk``: one cached
        (F^k, K, S^-1) for all, plain 2-D products."""
        Fk, K, SI, nc = self._covariance_update(cid, k)
        x = self.x[rows] @ Fk.T
        y = zk - x
        x += y @ K.T
        self.nis[rows] = (y * (y @ SI.T)).sum(axis=1)
        self._cid[rows] = nc
        self.P[rows] = self._covs[nc]
        self.x[rows] = x
        self.t_last[rows] = t_s

    def drop_stale(self, t_s: float) -> None:
        """Forget tracks last measured more than ``drop_after_s`` before ``t_s``."""
        if not math.isfinite(self.params.drop_after_s) or len(self) == 0:
            return
        keep = (t_s - self.t_last) <= self.params.drop_after_s + 1e-9
        if not keep.all():
            self.ids, self.x, self.P = self.ids[keep], self.x[keep], self.P[keep]
            self.t_last, self.nis, self._cid = self.t_last[keep], self.nis[keep], self._cid[keep]
            self._rebuild_index()

    def predict(
        self,
        horizon_steps: int = 20,
        *,
        ids: IntArray | None = None,
        t_s: float | None = None,
        from_last_update: bool = True,
    ) -> TrackPrediction:
        """Roll the tracks forward ``horizon_steps`` periods (released: 20 x 0.1 s).

        With ``from_last_update`` (the released behaviour) the rollout starts at each
        track's last measurement; otherwise at ``t_s`` (the current time), i.e. an unseen
        track is first extrapolated over the time since it was last measured.
        ``ids`` selects tracks (unknown ids are skipped)."""
        n = len(self)
        if from_last_update and self._uniform and n:
            if ids is None:
                return self._predict_uniform(int(horizon_steps), t_s)
            ids = np.asarray(ids).reshape(-1)
            if ids.shape[0] == n and bool((ids == self.ids).all()):
                return self._predict_uniform(int(horizon_steps), t_s)
        if ids is None:
            rows = np.arange(len(self))
        else:
            ids = np.asarray(ids).reshape(-1)
            if ids.shape == self.ids.shape and bool((ids == self.ids).all()):
                rows = np.arange(len(self))
            else:
                rows = np.array([self._index[int(i)] for i in ids.tolist() if int(i) in self._index], np.int64)
        now = float(self.t_last.max()) if (t_s is None and len(self)) else float(t_s or 0.0)
        age = now - self.t_last[rows]
        x = self.x[rows]
        H = int(horizon_steps)
        kdt = _step_times(self.params.dt_s, H)
        if not from_last_update and rows.size:
            P = self.P[rows]
            steps = np.rint(age / self.params.dt_s).astype(np.int64)
            for k in np.unique(steps).tolist():
                if k <= 0:
                    continue
                sel = steps == k
                Fk, Qk = self._propagation(int(k))
                x[sel] = x[sel] @ Fk.T
                P[sel] = Fk @ P[sel] @ Fk.T + Qk
            _, Qs = self._rollout(H)
            Ppp, Ppv, Pvv = P[:, None, :2, :2], P[:, None, :2, 2:], P[:, None, 2:, 2:]
            kk = kdt[None, :, None, None]
            covs = Ppp + kk * (Ppv + Ppv.transpose(0, 1, 3, 2)) + (kk * kk) * Pvv + Qs[None, :, :2, :2]
        else:
            # from the last update: the rollout covariance depends on the track's
            # covariance id only (cached per id and horizon)
            cids = self._cid[rows]
            if rows.size and bool((cids == cids[0]).all()):
                covs = np.empty((rows.size, H, 2, 2))
                covs[...] = self._covariance_rollout(int(cids[0]), H)  # broadcast copy
            else:
                covs = np.empty((rows.size, H, 2, 2))
                for c in np.unique(cids).tolist():
                    covs[cids == c] = self._covariance_rollout(int(c), H)
        means = x[:, None, :2] + kdt[None, :, None] * x[:, None, 2:]
        return TrackPrediction(
            ids=readonly(self.ids[rows], np.int64),
            t0_s=now,
            dt_s=self.params.dt_s,
            means=means,
            covs=covs,
            velocities=x[:, 2:].copy(),
            nis=self.nis[rows].copy(),
            age_s=age,
        )

    def _predict_uniform(self, H: int, t_s: float | None) -> TrackPrediction:
        """:meth:`predict` of every track, from the last update, when all share one
        covariance and one update time (``_uniform``): the same arithmetic on whole arrays
        (views instead of gathers) and one rollout covariance for all."""
        now = float(self.t_last.max()) if t_s is None else float(t_s)
        x = self.x
        kdt = _step_times(self.params.dt_s, H)
        covs = np.empty((x.shape[0], H, 2, 2))
        covs[...] = self._covariance_rollout(int(self._cid[0]), H)  # broadcast copy
        return TrackPrediction(
            ids=readonly(self.ids, np.int64),
            t0_s=now,
            dt_s=self.params.dt_s,
            means=x[:, None, :2] + kdt[None, :, None] * x[:, None, 2:],
            covs=covs,
            velocities=x[:, 2:].copy(),
            nis=self.nis.copy(),
            age_s=now - self.t_last,
        )


class TargetTracker:
    """The target's own CV Kalman track: never dropped, so it keeps predicting through
    occlusion (the constant-velocity extrapolation of the last visible state)."""

    def __init__(self, params: KFParams | None = None) -> None:
        base = params or KFParams()
        self.kf = BatchedCVKF(
            KFParams(**{**{f: getattr(base, f) for f in base.__dataclass_fields__}, "drop_after_s": math.inf})
        )
        self.last_seen_s: float | None = None
        self._pred: tuple[int, TrackPrediction] | None = None

    def reset(self) -> None:
        self.kf.reset()
        self.last_seen_s = None
        self._pred = None

    @property
    def has_track(self) -> bool:
        return len(self.kf) > 0

    def update(self, t_s: float, target: Person | None) -> None:
        """Fuse the target's measurement (or nothing when it is not visible)."""
        if target is None:
            return
        kf = self.kf
        z = np.array([[target.x, target.y, target.vx, target.vy]])
        if len(kf) == 1 and int(kf.ids[0]) == target.id:
            # one known track: BatchedCVKF.update's usual case without its bookkeeping
            steps = max(round((t_s - float(kf.t_last[0])) / kf.params.dt_s), 1)
            kf._fuse_one_history(slice(None), z, int(kf._cid[0]), steps, t_s)
        else:
            if len(kf):
                kf.reset()  # a different target id: start over
            kf.update(t_s, np.array([target.id]), z[:, :2], z[:, 2:])
        self.last_seen_s = t_s
        self._pred = None

    @property
    def state(self) -> FloatArray | None:
        """Filtered (x, y, vx, vy) at the last sighting, or ``None``."""
        return self.kf.x[0].copy() if len(self.kf) else None

    @property
    def nis(self) -> float:
        return float(self.kf.nis[0]) if len(self.kf) else 0.0

    def predict(self, horizon_steps: int = 20) -> TrackPrediction | None:
        """Prediction from the last sighting (released behaviour), or ``None``.

        It changes only when the target is measured: while it is unseen the same
        (read-only) prediction is returned."""
        if not len(self.kf):
            return None
        hit = self._pred
        if hit is None or hit[0] != horizon_steps:
            kf = self.kf
            H = int(horizon_steps)
            kdt = _step_times(kf.params.dt_s, H)
            x = kf.x  # (1, 4): BatchedCVKF.predict's arithmetic on its one row, views where it copies
            pred = TrackPrediction(
                ids=_frozen(kf.ids.view()),
                t0_s=float(kf.t_last[0]),
                dt_s=kf.params.dt_s,
                means=_frozen(x[:, None, :2] + kdt[None, :, None] * x[:, None, 2:]),
                covs=kf._covariance_rollout(int(kf._cid[0]), H)[None],
                velocities=_frozen(x[:, 2:].copy()),
                nis=_frozen(kf.nis.copy()),
                age_s=_ZERO_AGE,
            )
            hit = self._pred = (H, pred)
        return hit[1]


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


_ZERO_AGE = _frozen(np.zeros(1))
_STEP_TIMES: dict[tuple[float, int], FloatArray] = {}


def _step_times(dt_s: float, horizon: int) -> FloatArray:
    """``dt * (1, ..., horizon)`` (s), cached."""
    k = _STEP_TIMES.get((dt_s, horizon))
    if k is None:
        k = _STEP_TIMES[(dt_s, horizon)] = readonly(dt_s * np.arange(1, horizon + 1))
    return k
