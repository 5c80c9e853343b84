# Table V, "Layout (F)": back / side at {1.0, 1.5, 2.0, 2.5} m in the four layouts at their
# fixed conditions, 100 seeds: 4 x 8 x 100 = 3200 episodes.
name: layout-f
description: "Table V Layout (F): back/side at 1.0-2.5 m in corridor, intersection, doorway, cluttered"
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
  - {scenario: corridor, params: {humans: 20, width: 5.6}}
  - {scenario: intersection, params: {humans: 18, width: 4.8}}
  - {scenario: doorway, params: {humans: 10, gap: 2.8}}
  - {scenario: cluttered, params: {humans: 30, obstacles: 30}}
