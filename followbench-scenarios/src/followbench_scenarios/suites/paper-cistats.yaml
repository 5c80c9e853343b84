# tab:ciStats of the paper: back following at 1.5 m, 100 trials each, in Perpendicular Crossing
# with 20 humans (released NormalPerpendicularOrcaH20W0) and Cluttered Space with 20 obstacles and
# 30 humans (released ClutterOrcaObs20H30): 2 x 100 = 200 episodes per planner (the same episodes
# as the older bundled `cistats`, which stays).
# Measured estimate (fb bench paper-cistats --workers 2 --dry-run, 2-core development machine; CPU
# time per planner, wall = CPU / 2; 2026-12-17): sfm 7 min, dwa 6 min, dwa-traj 8 min, bso-hfc
# 9 min, adap-rpf 16 min, rl 20 min, mpc 19 min, mpc-traj 22 min, mpc-ds 18 min.
name: paper-cistats
description: "Table ciStats: Perpendicular Crossing H20 and Cluttered Space Obs20 H30, back 1.5 m, 100 seeds"
seeds: 100
follow:
  - {mode: back, distance: 1.5}
scenarios:
  - {scenario: perpendicular, params: {humans: 20}}
  - {scenario: cluttered, params: {obstacles: 20, humans: 30}}
