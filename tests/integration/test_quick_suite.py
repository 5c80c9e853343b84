"""The bundled ``quick`` suite, run to the end by every built-in planner (issue 7, "Done when").

``fb bench quick --planners sfm,dwa,dwa-traj,bso-hfc,mpc --workers 2`` (and, under ``-m slow``,
mpc-traj, mpc-ds, adap-rpf and rl): all 16 paper scenario types,
small crowds, 2 seeds, back and side following at 1.5 m, 64 episodes per planner (about a
minute on 2 cores for the reactive planners, bso-hfc at a few ms per plan adds the most; the MPC
family's 64 episodes took 163-223 s of CPU each on a busy machine, rl's 251 s of CPU, 6 minutes
of wall time with 2 workers on a busy machine). Every episode must run to its end or to a
collision (no planner error, no crash, no timeout), and the per-planner outcome must match
``MEASURED``: how many episodes ended in a collision (by kind) and the mean ASR and TVR. The crowd
and layout scenes do make the planners collide sometimes (the benchmark's point); a change in those
counts beyond the tolerance is a regression, or an improvement (then update the table).
"""

from __future__ import annotations

import collections
import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("followbench_scenarios")

from followbench.bench.store import ResultStore  # noqa: E402

PLANNERS = ("sfm", "dwa", "dwa-traj", "bso-hfc", "mpc")
#: Planners whose 64 episodes take minutes on 2 cores: checked by ``nox -s slow`` (``-m slow``) only.
#: (mpc-traj and mpc-ds are here to keep CI's default run under its time budget: about 6 minutes of
#: CPU between them.)
SLOW_PLANNERS = ("mpc-traj", "mpc-ds") + (("adap-rpf", "rl") if importlib.util.find_spec("torch") is not None else ())

#: planner -> (episodes ended by a collision with an obstacle, a human, the target;
#: mean ASR %, mean TVR %), profile ``paper`` (TVR over N_max), this version
MEASURED: dict[str, tuple[int, int, int, float, float]] = {
    "sfm": (3, 1, 0, 93.8, 93.6),
    "dwa": (0, 3, 0, 95.3, 87.6),
    "dwa-traj": (0, 0, 1, 98.4, 89.3),
    "bso-hfc": (0, 0, 1, 98.4, 96.6),
    "mpc": (0, 0, 0, 100.0, 96.5),
    "mpc-traj": (0, 0, 0, 100.0, 97.6),
    "mpc-ds": (0, 0, 0, 100.0, 98.6),
    "adap-rpf": (0, 0, 0, 100.0, 99.3),
    "rl": (0, 0, 0, 100.0, 77.0),
}
COUNT_TOL = 2  # episodes, per kind
PCT_TOL = 3.0  # percentage points


@pytest.fixture(scope="module")
def quick_rows(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[dict[str, Any]]]:
    return _quick(tmp_path_factory, PLANNERS)


@pytest.fixture(scope="module")
def slow_quick_rows(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[dict[str, Any]]]:
    return _quick(tmp_path_factory, SLOW_PLANNERS)


def _quick(tmp_path_factory: pytest.TempPathFactory, planners: tuple[str, ...]) -> dict[str, list[dict[str, Any]]]:
    store = tmp_path_factory.mktemp("quick") / "quick.sqlite"
    cmd = [sys.executable, "-m", "followbench.cli.main", "bench", "quick", "--planners", ",".join(planners)]
    proc = subprocess.run(
        [*cmd, "--workers", "2", "--store", str(store), "--json"], capture_output=True, text=True, timeout=3600
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary["failed"] == 0, summary
    with ResultStore(Path(store), create=False) as st:
        rows = st.rows()
    by: dict[str, list[dict[str, Any]]] = collections.defaultdict(list)
    for r in rows:
        by[r["planner"]].append(r)
    return dict(by)


def _outcome(rows: list[dict[str, Any]]) -> tuple[int, int, int, float, float]:
    def ended_by(kind: str) -> int:
        return sum(1 for r in rows if r["termination"] == "collision" and r["metrics"][f"collisions_{kind}"] > 0)

    def mean(metric: str) -> float:
        return sum(float(r["metrics"][metric]) for r in rows) / len(rows)

    return ended_by("obstacle"), ended_by("human"), ended_by("target"), mean("asr"), mean("tvr")


@pytest.mark.parametrize("planner", PLANNERS)
def test_quick_suite_runs_every_episode_to_its_end(quick_rows: dict[str, list[dict[str, Any]]], planner: str) -> None:
    rows = quick_rows[planner]
    assert len(rows) == 64
    bad = [(r["scenario"], r["follow"], r["seed"], r["termination"], r["error"]) for r in rows]
    bad = [b for b in bad if b[3] not in ("completed", "collision")]
    assert not bad, bad
    assert {r["scenario"] for r in rows} >= {"corridor-v1", "cluttered-v1", "doorway-v1", "figure-eight-v1"}


@pytest.mark.parametrize("planner", PLANNERS)
def test_quick_suite_outcome_matches_the_measured_table(
    quick_rows: dict[str, list[dict[str, Any]]], planner: str
) -> None:
    got = _outcome(quick_rows[planner])
    want = MEASURED[planner]
    collided = [(r["scenario"], r["follow"], r["seed"]) for r in quick_rows[planner] if r["termination"] == "collision"]
    for g, w in zip(got[:3], want[:3], strict=True):
        assert abs(g - w) <= COUNT_TOL, (planner, got, want, collided)
    for g, w in zip(got[3:], want[3:], strict=True):
        assert abs(g - w) <= PCT_TOL, (planner, got, want, collided)


@pytest.mark.slow
@pytest.mark.parametrize("planner", SLOW_PLANNERS)
def test_quick_suite_slow_planners(slow_quick_rows: dict[str, list[dict[str, Any]]], planner: str) -> None:
    test_quick_suite_runs_every_episode_to_its_end(slow_quick_rows, planner)
    test_quick_suite_outcome_matches_the_measured_table(slow_quick_rows, planner)
