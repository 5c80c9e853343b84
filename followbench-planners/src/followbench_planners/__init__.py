"""followbench-planners: built-in RPF planners and the shared modules they are built on.

One subpackage per concern, each planner's parameters and docs beside its code:

* :mod:`~followbench_planners.common`: the shared RPF modules, ``tracking`` (per-id
  constant-velocity Kalman tracks, batched, with 2 s predictions, covariance and NIS),
  ``perception`` (LiDAR obstacle extraction: people removed, exact fast DBSCAN,
  minimum-area rectangles), ``following`` (back / side / adaptive following pose),
  ``search`` (search goal from the target's prediction) and ``base``
  (``FollowingPlanner``, the glue);
* :mod:`~followbench_planners.reactive`: :class:`~followbench_planners.reactive.sfm.SFMPlanner`
  (``sfm``), :class:`~followbench_planners.reactive.dwa.DWAPlanner` (``dwa``),
  :class:`~followbench_planners.reactive.dwa_traj.DWATrajPlanner` (``dwa-traj``).

The pre-layout paths (``followbench_planners.tracking``, ``.base``, ``.sfm``, ...) remain
as aliases of the moved modules. Importing this package imports no planner module (the
plugin registers lazy references).
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
