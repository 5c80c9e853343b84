"""BSO-HFC (Lyu & Wu 2025; paper Alg. bsohfc): Hybrid A* front end, B-spline optimisation back
end, adaptive timing by an incremental PID, OSQP MPC tracker. See docs/planners-bso-hfc.md."""
