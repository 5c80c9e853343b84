# Beyond the paper: the three "extra" scenes at their defaults, back and side at 1.5 m,
# 20 seeds: 3 x 2 x 20 = 120 episodes.
name: extras
description: "Beyond the paper: rotate-then-walk, join-leave-crowd, elevator"
seeds: 20
scenarios:
  - scenario: rotate-then-walk
  - scenario: join-leave-crowd
  - scenario: elevator
