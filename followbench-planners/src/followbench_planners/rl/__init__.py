"""The RL-based planner (MCTS, value networks, human-action prior); see docs/planners-rl.md."""
