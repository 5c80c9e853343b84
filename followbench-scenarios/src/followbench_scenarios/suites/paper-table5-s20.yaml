# Table V at 20 seeds per cell (seeds 0-19 of paper-table5; trajectories: its one seed): what a
# 2-core machine runs in hours per planner. 3,536 episodes per planner as the paper counts them,
# 3,056 distinct ones.
# Measured estimate (fb bench paper-table5-s20 --workers 2 --dry-run, 2-core development machine;
# CPU time per planner, wall = CPU / 2; 2026-12-17): sfm 61 min, dwa 57 min, dwa-traj 1.5 h,
# adap-rpf 2.4 h, bso-hfc 2.1 h, rl 4.4 h, mpc 5.0 h, mpc-traj 5.7 h, mpc-ds 4.7 h.
name: paper-table5-s20
description: "Table V at 20 seeds per cell (seeds 0-19 of paper-table5): a 2-core machine in hours per planner"
seeds: 20
follow:
  - {mode: back, distance: 1.5}
  - {mode: side, distance: 1.5}
scenarios:
  # Target Trajectory: deterministic scenes (no crowd), one trial each as in the release
  - {scenario: two-triangle, seeds: 1}
  - {scenario: two-square, seeds: 1}
  - {scenario: u-turn, seeds: 1}
  - {scenario: figure-eight, seeds: 1}
  - {scenario: l-turn-30, seeds: 1}
  - {scenario: l-turn-45, seeds: 1}
  - {scenario: l-turn-60, seeds: 1}
  - {scenario: back-and-forth, seeds: 1}
  # Dynamic (H): humans {5..30} in the four crowd flows
  - {scenario: circular, grid: {humans: [5, 10, 15, 20, 25, 30]}}
  - {scenario: random, grid: {humans: [5, 10, 15, 20, 25, 30]}}
  - {scenario: parallel, grid: {humans: [5, 10, 15, 20, 25, 30]}}
  - {scenario: perpendicular, grid: {humans: [5, 10, 15, 20, 25, 30]}}
  # Layout (H): humans per layout at its fixed occupancy
  - {scenario: corridor, params: {width: 5.6}, grid: {humans: [4, 12, 20, 28]}}
  - {scenario: intersection, params: {width: 4.8}, grid: {humans: [2, 10, 18, 26]}}
  - {scenario: doorway, params: {gap: 2.8}, grid: {humans: [2, 6, 10, 14]}}
  - {scenario: cluttered, params: {obstacles: 30}, grid: {humans: [10, 20, 30, 40]}}
  # Layout (O): width / gap / obstacles per layout at a fixed crowd
  - {scenario: corridor, params: {humans: 20}, grid: {width: [6.8, 6.2, 5.6, 5.0]}}
  - {scenario: intersection, params: {humans: 18}, grid: {width: [6.0, 5.4, 4.8, 4.2]}}
  - {scenario: doorway, params: {humans: 10}, grid: {gap: [3.4, 3.1, 2.8, 2.5]}}
  - {scenario: cluttered, params: {humans: 30}, grid: {obstacles: [10, 20, 30, 40]}}
  # Dynamic (F): back / side at 1.0-2.5 m, 20 humans
  - scenario: circular
    params: {humans: 20}
    follow: &F [{mode: back, distance: 1.0}, {mode: back, distance: 1.5}, {mode: back, distance: 2.0}, {mode: back, distance: 2.5},
             {mode: side, distance: 1.0}, {mode: side, distance: 1.5}, {mode: side, distance: 2.0}, {mode: side, distance: 2.5}]
  - scenario: random
    params: {humans: 20}
    follow: *F
  - scenario: parallel
    params: {humans: 20}
    follow: *F
  - scenario: perpendicular
    params: {humans: 20}
    follow: *F
  # Layout (F): back / side at 1.0-2.5 m in the four layouts at their fixed conditions
  - {scenario: corridor, params: {humans: 20, width: 5.6}, follow: *F}
  - {scenario: intersection, params: {humans: 18, width: 4.8}, follow: *F}
  - {scenario: doorway, params: {humans: 10, gap: 2.8}, follow: *F}
  - {scenario: cluttered, params: {humans: 30, obstacles: 30}, follow: *F}
