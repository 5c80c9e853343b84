"""Social-force crowds (Helbing & Molnar 1995) with the Follow-Bench appendix gains.

Per agent ``i`` (unit mass, accelerations in m/s^2):

* goal:      ``F_goal = gain_k * (v_pref - v)``
* agents:    ``F_ij = a_agent * exp((safe_dist - d_ij) / b_agent) * n_ij`` for every other agent
  (and the robot, for agents that react to it) with surface distance
  ``d_ij = |p_i - p_j| - r_i - r_j < cutoff_dist``; ``n_ij`` the unit vector from ``j`` to ``i``
* obstacles: ``F_io = a_static * exp((safe_dist / 2 - d_io) / b_static) * n_io`` for every
  obstacle segment and circle with surface distance ``d_io < cutoff_dist``, where ``d_io``
  is measured from the agent's disk to the nearest point of the segment (circle) and
  ``n_io`` points from that nearest point to the agent

Then ``v' = v + dt * (F_goal + sum F)``, the change clipped to ``a_max * dt`` and the speed
to ``v_max``. Parameters and their paper symbols: ``gain_k`` = eta_trk, ``a_static`` =
eta_sa, ``b_static`` = eta_sb, ``a_agent`` = eta_ha, ``b_agent`` = eta_hb, ``cutoff_dist`` =
eta_cut, ``safe_dist`` = eta_safe.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from scipy.spatial import cKDTree

from followbench.errors import FollowbenchError
from followbench.params import ParamSpec
from followbench.sim.crowd._common import VelocityLimits, agent_arrays, resolve_agent_params
from followbench.types import AgentSpec, FloatArray

_PER_AGENT = ("gain_k", "a_agent", "b_agent", "a_static", "b_static", "cutoff_dist", "safe_dist")


class SocialForceCrowd:
    """Social-force crowd model; see the module docstring and docs/crowd.md."""

    name: ClassVar[str] = "sfm"
    params: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec(
            name="gain_k",
            type="float",
            default=1.5,
            low=0.0,
            high=100.0,
            help="goal (relaxation) gain eta_trk (1/s); paper Tab. appendixSimulator",
        ),
        ParamSpec(
            name="a_agent",
            type="float",
            default=7.0,
            low=0.0,
            high=1000.0,
            help="agent repulsion amplitude eta_ha (m/s^2); paper Tab. appendixSimulator",
        ),
        ParamSpec(
            name="b_agent",
            type="float",
            default=0.3,
            low=1e-3,
            high=100.0,
            help="agent repulsion range eta_hb (m); paper Tab. appendixSimulator",
        ),
        ParamSpec(
            name="a_static",
            type="float",
            default=5.0,
            low=0.0,
            high=1000.0,
            help="obstacle repulsion amplitude eta_sa (m/s^2); paper Tab. appendixSimulator",
        ),
        ParamSpec(
            name="b_static",
            type="float",
            default=0.25,
            low=1e-3,
            high=100.0,
            help="obstacle repulsion range eta_sb (m); paper Tab. appendixSimulator",
        ),
        ParamSpec(
            name="cutoff_dist",
            type="float",
            default=5.0,
            low=0.0,
            high=1000.0,
            help="interaction cut-off eta_cut, surface distance (m); paper Tab. appendixSimulator",
        ),
        ParamSpec(
            name="safe_dist",
            type="float",
            default=0.5,
            low=0.0,
            high=5.0,
            help="safe distance eta_safe (m): agents' offset; obstacles use half; paper",
        ),
    )

    def __init__(self) -> None:
        self._n = 0
        self._ready = False

    def reset(
        self,
        agents: Sequence[AgentSpec],
        segments: FloatArray,
        circles: FloatArray,
        params: Mapping[str, Any],
        dt_s: float,
        rng: np.random.Generator,
    ) -> None:
        """Set up for an episode (``rng`` unused: the model is deterministic)."""
        _, per = resolve_agent_params(self.params, params, agents, "crowd model 'sfm'", _PER_AGENT)
        self._p = per
        self._radius, self._vmax, self._amax = agent_arrays(agents)
        self._seg = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
        self._circ = np.asarray(circles, dtype=float).reshape(-1, 3)
        self._dt = float(dt_s)
        self._n = len(agents)
        self._reach = float(np.max(per["cutoff_dist"])) + 2.0 * float(np.max(self._radius)) if agents else 0.0
        self._limits = VelocityLimits(self._vmax, self._amax, self._dt)
        self._ready = True

    def forces(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        pref_velocities: FloatArray,
        robot: FloatArray,
        reacts_to_robot: np.ndarray,
    ) -> FloatArray:
        """The total social force per unit mass on each agent, (N, 2) m/s^2."""
        if not self._ready:
            raise FollowbenchError("crowd model 'sfm': step() called before reset()")
        pos = np.asarray(positions, dtype=float).reshape(-1, 2)
        vel = np.asarray(velocities, dtype=float).reshape(-1, 2)
        pref = np.asarray(pref_velocities, dtype=float).reshape(-1, 2)
        if pos.shape[0] != self._n:
            raise ValueError(f"crowd model 'sfm': expected {self._n} agents, got {pos.shape[0]}")
        p = self._p
        f = p["gain_k"][:, None] * (pref - vel)
        n = self._n
        r = self._radius
        # agent-agent repulsion over the pairs within reach (KD-tree: ~linear in N)
        if n > 1:
            pairs = cKDTree(pos).query_pairs(self._reach, output_type="ndarray")
            if pairs.size:
                i, j = pairs[:, 0], pairs[:, 1]
                d = pos[i] - pos[j]
                dist = np.hypot(d[:, 0], d[:, 1])
                unit = d / np.where(dist > 0, dist, 1.0)[:, None]
                surf = dist - r[i] - r[j]
                for a, _b, sign in ((i, j, 1.0), (j, i, -1.0)):
                    on = surf < p["cutoff_dist"][a]
                    mag = p["a_agent"][a] * np.exp((p["safe_dist"][a] - surf) / p["b_agent"][a])
                    np.add.at(f, a[on], sign * mag[on, None] * unit[on])
        # the robot, for agents that react to it
        rob = np.asarray(robot, dtype=float).reshape(5)
        if rob[4] > 0.0:
            react = np.asarray(reacts_to_robot, dtype=bool).reshape(-1)
            d = pos - rob[0:2]
            dist = np.hypot(d[:, 0], d[:, 1])
            surf = dist - r - rob[4]
            on = react & (surf < p["cutoff_dist"])
            if on.any():
                unit = d[on] / np.where(dist[on] > 0, dist[on], 1.0)[:, None]
                mag = p["a_agent"][on] * np.exp((p["safe_dist"][on] - surf[on]) / p["b_agent"][on])
                f[on] += mag[:, None] * unit
        # static obstacles: nearest point of each segment and circle
        f += self._obstacle_forces(pos)
        return f

    def _obstacle_forces(self, pos: FloatArray) -> FloatArray:
        p = self._p
        r = self._radius
        out = np.zeros_like(pos)
        near_pts = []
        if self._seg.shape[0]:
            a, b = self._seg[:, 0], self._seg[:, 1]
            ab = b - a
            ab_sq = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
            ap = pos[:, None, :] - a[None]
            t = np.clip(np.einsum("nmk,mk->nm", ap, ab) / ab_sq, 0.0, 1.0)
            q = a[None] + t[..., None] * ab[None]
            near_pts.append((pos[:, None, :] - q, np.zeros(self._seg.shape[0])))
        if self._circ.shape[0]:
            c = self._circ
            near_pts.append((pos[:, None, :] - c[None, :, 0:2], c[:, 2]))
        for d, extra in near_pts:
            dist = np.hypot(d[..., 0], d[..., 1])
            surf = dist - extra[None, :] - r[:, None]
            on = surf < p["cutoff_dist"][:, None]
            mag = np.where(
                on,
                p["a_static"][:, None] * np.exp((0.5 * p["safe_dist"][:, None] - surf) / p["b_static"][:, None]),
                0.0,
            )
            unit = d / np.where(dist > 0, dist, 1.0)[..., None]
            out += np.einsum("nm,nmk->nk", mag, unit)
        return out

    def step(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        pref_velocities: FloatArray,
        robot: FloatArray,
        reacts_to_robot: np.ndarray,
    ) -> FloatArray:
        """New velocities (N, 2) m/s: ``v + dt * F``, acceleration- and speed-limited."""
        f = self.forces(positions, velocities, pref_velocities, robot, reacts_to_robot)
        vel = np.asarray(velocities, dtype=float).reshape(-1, 2)
        return self._limits(vel, vel + self._dt * f)
