"""MPC w/ DS (paper Alg. mpcDS; Ye et al. 2025, RPF-Search): the `mpc` tracker while the target
is visible; on loss, RPF-Search's dynamic search field picks the point the MPC tracks.

Released: MedlarTea/follow-bench ``socialRPF/example/robot_person_following/rda_dyna_search_planner_diff.py``.
On the first step without the target the search direction is frozen: last seen target position
- robot position; the fake target is then robot + direction, every step. The overtaking field
(:func:`~followbench_planners.mpc.search_field.overtake`) looks for a pose beyond the occluder
(the tracked person nearest to the line of sight robot -> fake target) that sees past it; when
none survives (or no occluder is found) the fluid-following field
(:func:`~followbench_planners.mpc.search_field.fluid`) picks a point that moves with the crowd's
flow through low density. The chosen pose, repeated over the horizon, is the MPC's reference
(Alg. mpcDS: P_t = [p_G, ..., p_G]).

The MPC is the `mpc` one (horizon 10, ws 10, wu 1; released ``MPC(..., receding=10, ws=10.0,
wu=1.0, slack_gain=10)``) with the released scan clustering of this planner, DBSCAN eps 0.5 /
min_samples 3 (``released_clusters=true`` clusters the raw scan, people included).

Occupancy: a candidate is occupied within ``occupancy_clearance_m`` of a scan point, an
obstacle rectangle or (plus its radius) a visible person. The released test read the candidate's
0.1 m cell of the LiDAR's local occupancy grid (occupied = a scan end point there), so a pose
0.15 m from a wall passed; here the robot has to fit (its circumradius, ours).

``PlanDebug``: mode ``follow`` / ``overtake`` / ``fluid``, ``goal`` the chosen point, ``info``
``field_cost``, ``occluder`` (person id, -1 none), ``candidates`` (surviving overtake candidates).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import ClassVar

import numpy as np

from followbench.params import ParamSpec
from followbench.types import Command, FloatArray, Observation
from followbench_planners.common.base import ControlOutput, Perception
from followbench_planners.mpc.base import BASE_PARAMS, RDAPlannerBase, cluster_params
from followbench_planners.mpc.search_field import BoolArray, FieldChoice, find_occluder, fluid, occupied, overtake

__all__ = ["MPCDSPlanner"]

_SCRIPT = "rda_dyna_search_planner_diff.py"
_GP = "global_params.py"


class MPCDSPlanner(RDAPlannerBase):
    """The MPC with RPF-Search's dynamic search field on loss (Alg. mpcDS)."""

    name: ClassVar[str] = "mpc-ds"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "MPC w/ DS: RDA MPC, RPF-Search's overtaking / fluid field on loss (Ye et al. 2025)"
    params: ClassVar[tuple[ParamSpec, ...]] = (
        *BASE_PARAMS,
        *cluster_params(0.5, 0.5, 3, 3, _SCRIPT),
        ParamSpec(
            name="overtake_samples",
            type="int",
            default=20,
            low=1,
            high=1000,
            help=f"overtaking candidates, Korobov lattice (1, 7) (released n_sampled_point=20, {_SCRIPT})",
        ),
        ParamSpec(
            name="overtake_r_in_m",
            type="float",
            default=0.5,
            low=0.0,
            high=10.0,
            help=f"m; inner radius of the overtaking half-disk beyond the occluder (released 0.5, {_SCRIPT})",
        ),
        ParamSpec(
            name="overtake_r_out_m",
            type="float",
            default=3.0,
            low=0.1,
            high=20.0,
            help=f"m; outer radius of the overtaking half-disk (released 3.0, {_SCRIPT})",
        ),
        ParamSpec(
            name="iou_threshold",
            type="float",
            default=0.3,
            low=0.0,
            high=1.0,
            help="reject a candidate whose viewing triangles to target and occluder overlap more (IoU; released "
            f"iou_threshold=0.3, {_SCRIPT})",
        ),
        ParamSpec(
            name="delta_c",
            type="float",
            default=3.5,
            low=0.0,
            high=1e6,
            help="overtaking cost threshold: above it, fluid following (paper Tab. appendixHyperparams: 3.5; "
            f"released cost_threshold=3.5, {_SCRIPT})",
        ),
        ParamSpec(
            name="repulse_range_m",
            type="float",
            default=2.0,
            low=0.1,
            high=20.0,
            help="m; the occluder's repulsion (1/d - 1/range)/d^2 vanishes beyond this (released max_dist=2.0, "
            f"{_SCRIPT})",
        ),
        ParamSpec(
            name="fluid_samples",
            type="int",
            default=30,
            low=1,
            high=1000,
            help=f"fluid-following candidates (released n_sampled_point=30, {_SCRIPT})",
        ),
        ParamSpec(
            name="fluid_radius_m",
            type="float",
            default=2.5,
            low=0.1,
            high=20.0,
            help="m; radius of the fluid-following half-disk ahead along the search direction (released 2.5, "
            f"{_SCRIPT})",
        ),
        ParamSpec(
            name="sigma",
            type="float",
            default=1.0,
            low=0.01,
            high=10.0,
            help=f"m; Gaussian kernel of the crowd density (released sigma=1.0, {_GP})",
        ),
        ParamSpec(
            name="gamma",
            type="float",
            default=0.1,
            low=0.0,
            high=10.0,
            help="1/m^2; 'viscosity' of the velocity field and cost weight (paper Tab. appendixHyperparams: 0.1; "
            f"{_GP})",
        ),
        ParamSpec(
            name="occupancy_clearance_m",
            type="float",
            default=0.445,
            low=0.0,
            high=5.0,
            released=0.1,
            help="m; a candidate this close to a scan point, obstacle or person is occupied (ours: the robot's "
            "circumradius; released: its 0.1 m cell of the LiDAR's local map)",
        ),
    )

    def on_reset(self) -> None:
        super().on_reset()
        self._last_seen: FloatArray | None = None
        self._direction: FloatArray | None = None
        self._field_goal: tuple[float, float] | None = None
        self.last_choice: FieldChoice | None = None

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        if per.target_visible:
            assert per.target_position is not None
            self._last_seen = per.target_position.copy()
            self._direction = None
            return super().control(obs, per)
        return self.search_field(obs, per)

    def search_field(self, obs: Observation, per: Perception) -> ControlOutput:
        """Lost: the overtaking field, else the fluid-following field; the MPC tracks the point."""
        p = self.p
        r = obs.robot
        rpos = np.array([r.x, r.y])
        if self._direction is None:  # frozen at the loss (released INITIALIZED_SEARCH_DIRECTION)
            seen = self._last_seen if self._last_seen is not None else (per.goal.position if per.goal else rpos)
            self._direction = np.asarray(seen, float) - rpos
        fake = rpos + self._direction
        humans = per.humans
        pos = np.asarray(humans.positions, float)
        choice: FieldChoice | None = None
        occluder = -1
        hp = per.human_prediction
        if len(humans) and hp is not None and len(hp):
            tracked = np.isin(humans.ids, hp.ids)
            k = find_occluder(rpos, fake, pos, tracked)
            if k >= 0:
                occluder = int(humans.ids[k])
                row = hp.index(occluder)
                assert row is not None
                rad = np.asarray(humans.radii, float)
                points = np.asarray(per.points, float)
                rects = np.asarray(per.obstacles.polygons, float) if per.obstacles is not None else np.zeros((0, 4, 2))
                clear = float(p["occupancy_clearance_m"])

                def busy(samples: FloatArray) -> BoolArray:
                    occ = occupied(samples, points, rects, clear)
                    if pos.shape[0]:
                        d = np.hypot(samples[:, None, 0] - pos[None, :, 0], samples[:, None, 1] - pos[None, :, 1])
                        occ |= (d < clear + rad[None, :]).any(axis=1)
                    return occ

                choice = overtake(
                    rpos,
                    fake,
                    pos[k],
                    np.asarray(hp.means[row], float),
                    per.target_radius,
                    busy,
                    n=int(p["overtake_samples"]),
                    r_in=float(p["overtake_r_in_m"]),
                    r_out=float(p["overtake_r_out_m"]),
                    iou_threshold=float(p["iou_threshold"]),
                    cost_threshold=float(p["delta_c"]),
                    repulse_range_m=float(p["repulse_range_m"]),
                )
        mode = "overtake"
        if choice is None or choice.point is None:
            v = np.array([r.v * math.cos(r.theta), r.v * math.sin(r.theta)])
            choice = fluid(
                rpos,
                v,
                self._direction,
                pos,
                np.asarray(humans.velocities, float),
                n=int(p["fluid_samples"]),
                r_out=float(p["fluid_radius_m"]),
                sigma=float(p["sigma"]),
                gamma=float(p["gamma"]),
            )
            mode = "fluid"
        self.last_choice = choice
        assert choice.point is not None
        self._mode = mode
        ref = np.array([choice.point[0], choice.point[1], choice.yaw])
        out = self.solve(obs, per, ref, None)
        info = dict(out.info or {})
        info.update(
            field_cost=float(choice.cost),
            occluder=float(occluder),
            candidates=float(np.isfinite(choice.costs).sum()),
            field_x=float(choice.point[0]),
            field_y=float(choice.point[1]),
        )
        self._field_goal = (float(choice.point[0]), float(choice.point[1]))
        return ControlOutput(out.v, out.w, path=out.path, info=info)

    def plan(self, obs: Observation) -> Command:
        self._field_goal = None
        cmd = super().plan(obs)
        if self._field_goal is not None and cmd.debug is not None:
            cmd = replace(cmd, debug=replace(cmd.debug, goal=self._field_goal))
        return cmd
