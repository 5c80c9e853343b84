"""followbench-planners: built-in RPF planners and the shared modules they are built on.

* :mod:`~followbench_planners.tracking`: per-id constant-velocity Kalman tracks (batched)
  and 2 s predictions with covariance and NIS;
* :mod:`~followbench_planners.perception`: LiDAR obstacle extraction (people removed,
  exact fast DBSCAN, minimum-area rectangles);
* :mod:`~followbench_planners.following`: back / side / adaptive following pose;
* :mod:`~followbench_planners.search`: search goal from the target's prediction;
* :mod:`~followbench_planners.base`: ``FollowingPlanner``, the glue;
* planners: :class:`~followbench_planners.sfm.SFMPlanner` (``sfm``),
  :class:`~followbench_planners.dwa.DWAPlanner` (``dwa``),
  :class:`~followbench_planners.dwa_traj.DWATrajPlanner` (``dwa-traj``).

Importing this package imports no planner module (the plugin registers lazy references).
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
