# Table V, the full protocol of the paper (tab:benchScenarios), for a Ray cluster: the union of
# the bundled trajectories, dynamic-h, layout-h, layout-o, dynamic-f and layout-f suites, 100 seeds
# (trajectories: 1, deterministic scenes). 17,616 episodes per planner as the paper counts them;
# 15,216 distinct ones (the fixed conditions at back/side 1.5 m appear in two or three dimensions,
# and a store runs each once).
# Measured estimate (fb bench paper-table5 --dry-run, 2-core development machine, CPU time per
# planner; 2026-12-17): sfm 5.0 h, dwa 4.7 h, dwa-traj 7.6 h, adap-rpf 12.2 h, bso-hfc 10.6 h, rl 22 h,
# mpc 25 h, mpc-traj 28.7 h, mpc-ds 23.3 h (MPC: the 16 trajectory episodes unmeasured). On a Ray
# cluster: fb bench paper-table5 --executor ray --address ray://HEAD:10001 --planners ... --store S
name: paper-table5
description: "Table V, the full protocol: trajectories + Dynamic (H) + Layout (H) + Layout (O) + Dynamic (F) + Layout (F), 100 seeds"
seeds: 100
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
