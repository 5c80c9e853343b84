# The paper's Table "ciStats" protocol for the MPC family: back following at 1.5 m, 100 seeds, in
# Perpendicular Crossing with 20 humans (released NormalPerpendicularOrcaH20W0) and Cluttered
# Space with 20 obstacles and 30 humans (released ClutterOrcaObs20H30): 2 x 100 = 200 episodes
# per planner. docs/planners-mpc.md reports mpc, mpc-traj and mpc-ds on it.
#
# Our defaults:
#   fb bench benchmarks/suites/cistats-mpc.yaml --workers 2 --store cistats-mpc.sqlite
#   fb report cistats-mpc.sqlite --out cistats-mpc-report/
# The released column, with the compat switch (followbench.compat; it selects every declared
# released value, robot=released and the followbench-v1 profile):
#   fb bench benchmarks/suites/cistats-mpc.yaml --compat released --workers 2 --store cistats-mpc-released.sqlite
# (or add "compat: released" to a copy of this file). Without the switch,
# benchmarks/cistats_mpc.py --released applies the same values explicitly.
name: cistats-mpc
description: "Table ciStats for the MPC family: Perpendicular Crossing H20 and Cluttered Space Obs20 H30, back 1.5 m, 100 seeds"
planners: [mpc, mpc-traj, mpc-ds]
seeds: 100
follow:
  - {mode: back, distance: 1.5}
scenarios:
  - {scenario: perpendicular, params: {humans: 20}}
  - {scenario: cluttered, params: {obstacles: 20, humans: 30}}
