# Table V, "Dynamic (F)": back / side at {1.0, 1.5, 2.0, 2.5} m with 20 humans in the four
# dynamic-crowd scenes, 100 seeds: 4 x 8 x 100 = 3200 episodes. The robot starts at the
# episode's distance (the released code always started it at 1.5 m).
name: dynamic-f
description: "Table V Dynamic (F): back/side at 1.0-2.5 m, 20 humans, 4 crowd flows"
seeds: 100
follow:
  - {mode: back, distance: 1.0}
  - {mode: back, distance: 1.5}
  - {mode: back, distance: 2.0}
  - {mode: back, distance: 2.5}
  - {mode: side, distance: 1.0}
  - {mode: side, distance: 1.5}
  - {mode: side, distance: 2.0}
  - {mode: side, distance: 2.5}
scenarios:
  - {scenario: circular, params: {humans: 20}}
  - {scenario: random, params: {humans: 20}}
  - {scenario: parallel, params: {humans: 20}}
  - {scenario: perpendicular, params: {humans: 20}}
