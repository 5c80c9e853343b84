"""The MPC family: an RDA-style MPC solver (:mod:`~followbench_planners.mpc.rda`, its dual
sub-problems :mod:`~followbench_planners.mpc.dual`, geometry
:mod:`~followbench_planners.mpc.geometry`) and the paper's three MPC planners: ``mpc``
(:mod:`~followbench_planners.mpc.mpc`), ``mpc-traj`` and ``mpc-ds``. docs/planners-mpc.md
documents the formulation, every parameter with its source, the fixes and the timings."""
