"""MPC (paper Alg. mpc; Han et al. 2023, RDA): the RDA MPC tracking the following pose.

Per step: the following goal ``p_G`` (the shared following pose while the target is visible,
the shared search goal from its Kalman prediction when it is lost) is repeated over the
horizon as the reference ``P_t``; the obstacles (scan rectangles, visible humans, the target)
go to :class:`~followbench_planners.mpc.rda.RDASolver`, whose first control is the command
(released ``rda_planner_diff.py`` + ``RDA_planner/mpc_chasing_point2.py``,
MedlarTea/follow-bench). A solver failure gives the zero command (released: ``except
Exception: opt_vel = 0``), counted in ``PlanDebug.info["failures"]``.

``PlanDebug``: ``path`` the planned horizon (T+1, 2); ``info``: ``iterations``,
``primal_residual``, ``dual_residual``, ``min_safety_distance`` (the optimised d_t),
``min_distance`` (the plan's true clearance to its obstacle slots), ``solve_ms``, ``slots``,
``obstacles``, ``dropped``, ``failures``, ``status`` (1 solved, 0 stopped at the iteration
cap, -2 robot already inside an obstacle, -3 QP failure, -1 exception), ``qp_iterations``,
``ipm_problems``.
"""

from __future__ import annotations

from typing import ClassVar

from followbench.params import ParamSpec
from followbench_planners.mpc.base import BASE_PARAMS, RDAPlannerBase, cluster_params

__all__ = ["MPCPlanner"]

_SCRIPT = "rda_planner_diff.py"


class MPCPlanner(RDAPlannerBase):
    """RDA MPC tracking the following pose (paper Alg. mpc)."""

    name: ClassVar[str] = "mpc"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "MPC: RDA (ADMM, dual collision constraints) tracking the following pose (Han et al. 2023)"
    params: ClassVar[tuple[ParamSpec, ...]] = (*BASE_PARAMS, *cluster_params(0.5, 2.0, 3, 6, _SCRIPT))
