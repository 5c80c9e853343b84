"""No ``plan()`` compiles a numba kernel: a first compilation takes seconds (beyond plan()'s 5 s
call limit under load), so every kernel is compiled, or loaded from numba's cache, when a planner
is built or reset. Checked in a fresh interpreter (in this one earlier tests have compiled the
kernels already) for every planner that uses compiled kernels, on a crowded scene with walls
(read-only perceived obstacles, people in and out of view, the target lost)."""

from __future__ import annotations

import subprocess
import sys

import pytest

_SCRIPT = r"""
import sys
import numpy as np
from followbench.runner import RunOptions, make_planner, make_world, run_episode
from followbench_planners.common import _kernels as common_kernels
from followbench_planners.mpc import _kernels as mpc_kernels

def signatures():
    return {(m.__name__, n): tuple(getattr(m, n).signatures) for m in (common_kernels, mpc_kernels) for n in dir(m)
            if hasattr(getattr(m, n), "signatures")}

class Watch:
    def __init__(self, inner):
        self.inner, self.before, self.changed = inner, None, []
    def reset(self, context, rng):
        self.inner.reset(context, rng)
        self.before = signatures()
    def plan(self, obs):
        cmd = self.inner.plan(obs)
        now = signatures()
        if now != self.before:
            self.changed.append({k: v for k, v in now.items() if self.before.get(k) != v})
            self.before = now
        return cmd

planner = Watch(make_planner(sys.argv[1], {}).obj)
for scene, params, seed in (("cluttered", {"obstacles": 20, "humans": 30}, 3), ("perpendicular", {"humans": 20}, 1)):
    run_episode(planner, make_world(scene, params, seed).obj, seed, options=RunOptions(max_steps=60))
assert not planner.changed, planner.changed
print("ok")
"""


@pytest.mark.parametrize("planner", ["mpc", "mpc-ds", "sfm"])
def test_no_plan_compiles_a_kernel(planner: str) -> None:
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, planner], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]
