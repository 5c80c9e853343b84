"""The MPC family computes what it computed before its speed work: every command and planned
horizon of ``mpc``, ``mpc-traj`` and ``mpc-ds`` on a fixed problem set equals the recorded one
(tests/integration/data/mpc_equivalence.npz) within 1e-6 (m, m/s, rad/s).

The problem set: ``mpc`` driven closed loop on two scenes of the paper's Table tab:ciStats
(Cluttered Space with 20 obstacles and 30 humans, Perpendicular Crossing with 20 humans; back
following at 1.5 m, ``robot=followbench``) for ``STEPS`` steps, the target hidden in the second
for steps ``HIDDEN`` (the search path of every planner); the other two planners replay the
observations ``mpc`` was given (as ``benchmarks/bench_mpc.py`` does). The commands of the closed
loop are compared too, so a change of ``mpc`` shows at its first step. Everything upstream of the
solver (perception, tracking, obstacles) is in the loop.

The recording was made with the code before the speed work (commit fdb2c9f of branch main);
regenerate it only for a deliberate change of behaviour:
``python tests/integration/test_mpc_equivalence.py`` (writes the .npz).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from followbench.runner import RunOptions, make_planner, make_world, run_episode

DATA = Path(__file__).parent / "data" / "mpc_equivalence.npz"
SCENES = (("cluttered", {"obstacles": 20, "humans": 30}, 0), ("perpendicular", {"humans": 20}, 1))
STEPS = 36
HIDDEN = (16, 30)
PLANNERS = ("mpc", "mpc-traj", "mpc-ds")
#: parameters of behaviour fixes made after the recording, held at the recorded behaviour (the
#: recording checks the speed work; the fixes have tests of their own)
PARAMS: dict[str, dict[str, Any]] = {"mpc-traj": {"prediction_heading": "differences"}}
TOL = 1e-6
#: planned horizons are padded to this many points (mpc-traj: 21) with NaN
_PATH_ROWS = 21


class _Recorder:
    def __init__(self, inner: Any, hide: tuple[int, int] | None) -> None:
        self.inner = inner
        self.hide = hide
        self.observations: list[Any] = []
        self.commands: list[tuple[float, float]] = []
        self.context: Any = None

    def reset(self, context: Any, rng: np.random.Generator) -> None:
        self.context = context
        self.inner.reset(context, rng)

    def plan(self, obs: Any) -> Any:
        k = len(self.observations)
        if self.hide is not None and self.hide[0] <= k < self.hide[1]:
            obs = dataclasses.replace(obs, target=None)
        self.observations.append(obs)
        cmd = self.inner.plan(obs)
        self.commands.append((cmd.v, cmd.w))
        return cmd


def _row(cmd: Any) -> tuple[np.ndarray, np.ndarray]:
    path = np.full((_PATH_ROWS, 2), np.nan)
    if cmd.debug is not None and cmd.debug.path is not None:
        p = np.asarray(cmd.debug.path, float)
        path[: p.shape[0]] = p
    return np.array([cmd.v, cmd.w]), path


def compute() -> dict[str, np.ndarray]:
    """The commands (N, 2) and planned horizons (N, 21, 2) of every planner on the problem set."""
    out: dict[str, np.ndarray] = {}
    episodes = []
    loop_cmd = []
    for e, (scene, params, seed) in enumerate(SCENES):
        rec = _Recorder(make_planner("mpc", {}).obj, HIDDEN if e == 1 else None)
        world = make_world(scene, params, seed).obj
        run_episode(rec, world, seed, options=RunOptions(max_steps=STEPS))
        loop_cmd.append(np.array(rec.commands, float).reshape(-1, 2))
        episodes.append((rec.context, rec.observations))
    out["loop/cmd"] = np.concatenate(loop_cmd)
    for name in PLANNERS:
        cmds, paths = [], []
        for ctx, observations in episodes:
            planner = make_planner(name, PARAMS.get(name, {})).obj
            planner.reset(ctx, np.random.default_rng(0))
            for obs in observations:
                c, p = _row(planner.plan(obs))
                cmds.append(c)
                paths.append(p)
        out[f"{name}/cmd"] = np.array(cmds)
        out[f"{name}/path"] = np.array(paths)
    return out


@pytest.fixture(scope="module")
def computed() -> dict[str, np.ndarray]:
    return compute()


@pytest.mark.parametrize("key", ["loop/cmd", *(f"{n}/{k}" for n in PLANNERS for k in ("cmd", "path"))])
def test_plans_equal_the_recorded_ones(computed: dict[str, np.ndarray], key: str) -> None:
    ref = np.load(DATA)[key]
    got = computed[key]
    assert got.shape == ref.shape
    assert np.array_equal(np.isnan(got), np.isnan(ref)), f"{key}: a planned horizon appeared or vanished"
    diff = np.where(np.isnan(ref), 0.0, np.abs(got - ref)).reshape(ref.shape[0], -1).max(axis=1)
    bad = np.flatnonzero(diff > TOL)
    assert bad.size == 0, f"{key}: {bad.size} calls differ by more than {TOL}, first {bad[0]}: {diff[bad[0]]:.3e}"


def test_the_problem_set_exercises_obstacles_people_and_the_search(computed: dict[str, np.ndarray]) -> None:
    # the hidden window makes every planner search (mpc-ds's search field included): its commands there
    # differ from mpc's, which tracks the searcher's goal
    n0 = STEPS
    k0, k1 = n0 + HIDDEN[0], n0 + HIDDEN[1]
    assert not np.allclose(computed["mpc-ds/cmd"][k0:k1], computed["mpc/cmd"][k0:k1])
    # and the robot moves in both episodes
    assert np.abs(computed["loop/cmd"][:n0, 0]).max() > 0.3
    assert np.abs(computed["loop/cmd"][n0:, 0]).max() > 0.3


if __name__ == "__main__":
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **compute())
    print(f"wrote {DATA}", file=sys.stderr)
