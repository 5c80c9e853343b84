# Table V, "Dynamic (H)": human number {5, 10, 15, 20, 25, 30} in the four dynamic-crowd
# scenes, back and side at 1.5 m, 100 seeds: 4 x 6 x 2 x 100 = 4800 episodes.
name: dynamic-h
description: "Table V Dynamic (H): 4 crowd flows x humans {5..30}, back/side at 1.5 m"
seeds: 100
follow:
  - {mode: back, distance: 1.5}
  - {mode: side, distance: 1.5}
scenarios:
  - scenario: circular
    grid: {humans: [5, 10, 15, 20, 25, 30]}
  - scenario: random
    grid: {humans: [5, 10, 15, 20, 25, 30]}
  - scenario: parallel
    grid: {humans: [5, 10, 15, 20, 25, 30]}
  - scenario: perpendicular
    grid: {humans: [5, 10, 15, 20, 25, 30]}
