# Table V, "Layout (O)": passage width / obstacle number per layout at a fixed crowd, back
# and side at 1.5 m, 100 seeds: 4 layouts x 4 levels x 2 x 100 = 3200 episodes.
name: layout-o
description: "Table V Layout (O): width/gap/obstacles per layout at fixed humans, back/side at 1.5 m"
seeds: 100
follow:
  - {mode: back, distance: 1.5}
  - {mode: side, distance: 1.5}
scenarios:
  - scenario: corridor
    params: {humans: 20}
    grid: {width: [6.8, 6.2, 5.6, 5.0]}
  - scenario: intersection
    params: {humans: 18}
    grid: {width: [6.0, 5.4, 4.8, 4.2]}
  - scenario: doorway
    params: {humans: 10}
    grid: {gap: [3.4, 3.1, 2.8, 2.5]}
  - scenario: cluttered
    params: {humans: 30}
    grid: {obstacles: [10, 20, 30, 40]}
