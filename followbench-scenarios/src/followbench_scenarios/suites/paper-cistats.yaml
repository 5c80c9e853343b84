# The paper's Table "ciStats" scenes: back following at 1.5 m, 100 trials each.
# Perpendicular Crossing with 20 humans (released NormalPerpendicularOrcaH20W0) and Cluttered Space
# with 20 obstacles and 30 humans (released ClutterOrcaObs20H30): 2 x 100 = 200 episodes per planner.
# docs/fidelity.py runs it with our defaults and with compat released and writes docs/fidelity.md's table.
name: paper-cistats
description: "Table ciStats: Perpendicular Crossing H20 and Cluttered Space Obs20 H30, back 1.5 m, 100 seeds"
seeds: 100
follow:
  - {mode: back, distance: 1.5}
scenarios:
  - {scenario: perpendicular, params: {humans: 20}}
  - {scenario: cluttered, params: {obstacles: 20, humans: 30}}
