# Table V, "Layout (H)": human number per layout at its fixed occupancy, back and side at
# 1.5 m, 100 seeds: 4 layouts x 4 levels x 2 x 100 = 3200 episodes.
name: layout-h
description: "Table V Layout (H): humans per layout at fixed width/obstacles, back/side at 1.5 m"
seeds: 100
follow:
  - {mode: back, distance: 1.5}
  - {mode: side, distance: 1.5}
scenarios:
  - scenario: corridor
    params: {width: 5.6}
    grid: {humans: [4, 12, 20, 28]}
  - scenario: intersection
    params: {width: 4.8}
    grid: {humans: [2, 10, 18, 26]}
  - scenario: doorway
    params: {gap: 2.8}
    grid: {humans: [2, 6, 10, 14]}
  - scenario: cluttered
    params: {obstacles: 30}
    grid: {humans: [10, 20, 30, 40]}
