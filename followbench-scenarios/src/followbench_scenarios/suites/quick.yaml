# Smoke run: all 16 scenario types of the paper, small crowds, 2 seeds, back and side at
# 1.5 m: 16 x 2 x 2 = 64 episodes.
name: quick
description: "Smoke run: all 16 paper scenario types, small crowds, 2 seeds, back/side at 1.5 m"
seeds: 2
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
  - {scenario: parallel, params: {humans: 5}}
  - {scenario: perpendicular, params: {humans: 5}}
  - {scenario: circular, params: {humans: 5}}
  - {scenario: random, params: {humans: 5}}
  - {scenario: corridor, params: {humans: 4}}
  - {scenario: doorway, params: {humans: 2}}
  - {scenario: intersection, params: {humans: 2}}
  - {scenario: cluttered, params: {humans: 10, obstacles: 10}}
