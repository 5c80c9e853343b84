"""Shared RPF modules every built-in planner is built on (and third-party planners may use).

* :mod:`~followbench_planners.common.tracking`: per-id constant-velocity Kalman tracks (batched)
  and 2 s predictions with covariance and NIS;
* :mod:`~followbench_planners.common.perception`: LiDAR obstacle extraction (people removed,
  exact fast DBSCAN, minimum-area rectangles);
* :mod:`~followbench_planners.common.following`: back / side / adaptive following pose;
* :mod:`~followbench_planners.common.search`: search goal from the target's prediction;
* :mod:`~followbench_planners.common.base`: ``FollowingPlanner``, the glue.
"""
