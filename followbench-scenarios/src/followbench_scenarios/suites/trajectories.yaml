# Table V, "Target Trajectory": the eight target-trajectory scenes, back and side at 1.5 m.
# The scenes are deterministic (no crowd, fixed waypoints) and the released code ran one
# trial each, so one seed: more seeds would repeat the same episode (only a planner's own
# rng stream would change). Use `seeds: 100` in a copy to measure planner randomness.
name: trajectories
description: "Table V Target Trajectory: 8 target-trajectory scenes, back/side at 1.5 m"
seeds: 1
follow:
  - {mode: back, distance: 1.5}
  - {mode: side, distance: 1.5}
scenarios:
  - scenario: two-triangle
  - scenario: two-square
  - scenario: u-turn
  - scenario: figure-eight
  - scenario: l-turn-30
  - scenario: l-turn-45
  - scenario: l-turn-60
  - scenario: back-and-forth
