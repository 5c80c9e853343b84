"""Reactive planners: SFM (``sfm``), DWA (``dwa``) and DWA w/ Traj. (``dwa-traj``)."""
