"""Plugin module of followbench-planners (entry point ``followbench: planners``).

Registers the built-in planners lazily: nothing is imported until a planner is used.
"""

from __future__ import annotations

from typing import Any

from followbench.plugins import hookimpl


@hookimpl
def followbench_register_planners(registry: Any) -> None:
    registry.register(
        "sfm", "followbench_planners.reactive.sfm:SFMPlanner", summary="Social-force follower (Ferrer et al. 2017)"
    )
    registry.register(
        "dwa", "followbench_planners.reactive.dwa:DWAPlanner", summary="Dynamic-window follower (Van Dang et al. 2022)"
    )
    registry.register(
        "dwa-traj",
        "followbench_planners.reactive.dwa_traj:DWATrajPlanner",
        summary="DWA w/ Traj.: 2 s rollouts tracking the CVKF-predicted target path",
    )
    registry.register(
        "mpc",
        "followbench_planners.mpc.mpc:MPCPlanner",
        summary="MPC: RDA (ADMM, dual collision constraints) tracking the following pose (Han et al. 2023)",
    )
    registry.register(
        "mpc-traj",
        "followbench_planners.mpc.mpc_traj:MPCTrajPlanner",
        summary="MPC w/ Traj.: RDA tracking the CVKF-predicted target trajectory, braking when NIS > 4",
    )
    registry.register(
        "mpc-ds",
        "followbench_planners.mpc.mpc_ds:MPCDSPlanner",
        summary="MPC w/ DS: RDA MPC, RPF-Search's overtaking / fluid field on loss (Ye et al. 2025)",
    )
    registry.register(
        "bso-hfc",
        "followbench_planners.bso_hfc.planner:BSOHFCPlanner",
        summary="BSO-HFC: Hybrid A* + B-spline optimisation + OSQP MPC tracker (Lyu & Wu 2025)",
    )
    registry.register(
        "adap-rpf",
        "followbench_planners.adap_rpf.planner:AdapRPFPlanner",
        summary="Adap-RPF: Sobol following-point candidates + prediction-aware MPPI (torch)",
        requires=("torch",),
        install_hint="pip install 'followbench-planners[torch]'",
    )
    registry.register(
        "rl",
        "followbench_planners.rl.planner:RLPlanner",
        summary="RL-based: MCTS with A2C value networks and an LSTM human-action prior (Leisiazar et al. 2025)",
        requires=("torch",),
        install_hint="pip install 'followbench-planners[torch]'",
    )
