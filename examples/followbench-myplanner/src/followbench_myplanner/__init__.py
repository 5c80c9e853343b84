"""followbench-myplanner: an example followbench planner plugin."""

__version__ = "0.1.0"
