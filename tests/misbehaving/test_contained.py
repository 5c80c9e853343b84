"""Class 1: whatever a planner raises or returns is contained in its episode.

Every ``BaseException`` from ``reset``/``plan``/the constructor, and every malformed
``Command`` (``debug`` included), ends that episode as ``planner_error`` with the error
text, counted in SR (``sr`` = 0, ``success`` = 0); the episodes around it, in the same chunk
of the same worker, are stored untouched.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from followbench.bench.executors import InlineExecutor, ProcessExecutor
from followbench.bench.jobs import JobFactory, make_job, run_job
from followbench.bench.store import ResultStore
from followbench.bench.sweep import run_sweep

# how -> the planner_error text (a prefix, or the whole text with a trailing "$")
ERRORS = {
    "raise": "plan() raised RuntimeError: planner gave up at ",
    "base_exception": "plan() raised Boom: a BaseException from plan() at ",
    "system_exit": "plan() raised SystemExit: 4 at ",
    "keyboard_interrupt": "plan() raised KeyboardInterrupt at ",
    "generator_exit": "plan() raised GeneratorExit at ",
    "reset_system_exit": "reset() raised SystemExit: 6 at ",
    "init_system_exit": "planner 'mb': constructor failed (SystemExit: 5 at ",
    "debug_not_plandebug": "plan() returned Command.debug of type str, expected PlanDebug or None$",
    "path_object": "plan() returned PlanDebug.path that is not numeric (TypeError: ",
    "path_shape": "plan() returned PlanDebug.path that has shape (3, 3), expected (K, 2)$",
    "path_nan": "plan() returned PlanDebug.path that is not finite$",
    "mode_int": "plan() returned PlanDebug.mode of type int, expected str$",
    "info_text": "plan() returned PlanDebug.info['cost'] = 'high', expected str -> float$",
    "goal_bad": "plan() returned PlanDebug.goal of shape (1,), expected (2,)$",
    "obstacles_bad": "plan() returned PlanDebug.obstacles[0] that has shape (3,), expected (K, 2)$",
    "v_text": "plan() returned a command with non-numeric v/w ('fast', 0.0)$",
    "float_raises": "plan() returned a command with non-numeric v/w (<",
    "tuple": "plan() returned tuple, expected followbench.types.Command$",
}


def _check(row: dict, how: str) -> None:  # type: ignore[type-arg]
    assert row["termination"] == "planner_error", (how, row["termination"], row["error"])
    expected = ERRORS[how]
    if expected.endswith("$"):
        assert row["error"] == expected[:-1]
    else:
        assert row["error"].startswith(expected), row["error"]
    metrics = row["metrics"] if isinstance(row["metrics"], dict) else json.loads(row["metrics"])
    assert metrics["sr"] == 0.0 and row["success"] == 0  # counted in SR, not left out as an infrastructure error


@pytest.mark.parametrize("how", sorted(ERRORS))
def test_each_misbehaviour_is_a_planner_error_in_this_process(mb: Path, cli_signals: None, how: str) -> None:
    row = run_job(make_job("mb", "mb-walk", 0, planner_params={"how": how}))
    _check(row, how)
    if not how.startswith(("reset_", "init_")):
        assert row["steps"] == 2  # the two calls before the misbehaving third one were recorded


def test_a_misbehaving_planner_costs_only_its_own_episodes(mb: Path, tmp_path: Path) -> None:
    """One worker, one chunk: SystemExit, a BaseException, KeyboardInterrupt, os._exit and a
    malformed debug field between well-behaved episodes. Every row reaches the store, the
    neighbours' untouched, none run twice."""
    mark = tmp_path / "runs.txt"
    f = JobFactory()
    hows = ("system_exit", "base_exception", "keyboard_interrupt", "exit_process", "path_object")
    steady = [f.make("mb-steady", "mb-walk", 0, planner_params={"tag": i, "mark": str(mark)}) for i in range(6)]
    bad = [f.make("mb", "mb-walk", 0, planner_params={"how": h, "mark": str(mark)}) for h in hows]
    jobs = [steady[0]]
    for b, s in zip(bad, steady[1:], strict=True):
        jobs += [b, s]
    with ResultStore(tmp_path / "r.sqlite") as store:
        summary = run_sweep(jobs, store, ProcessExecutor(1, chunksize=len(jobs)))
        rows = {r["key"]: r for r in store.rows()}
    assert summary.done == len(jobs) == len(rows) and not summary.interrupted
    for s in steady:
        assert rows[s.key]["termination"] == "completed" and rows[s.key]["error"] is None
    for how, b in zip(hows, bad, strict=True):
        row = rows[b.key]
        if how == "exit_process":
            assert row["termination"] == "planner_error"
            assert row["error"] == "the worker process died during plan() (exit code 7)"
            assert row["metrics"] == {"sr": 0.0, "termination": "planner_error"}
        else:
            _check(row, how)
    runs = mark.read_text().split("\n")[:-1]
    assert len(runs) == len(jobs)  # every episode ran exactly once: nothing was rerun
    assert len({line.split()[0] for line in runs}) == 2  # the first worker, and its replacement after os._exit


def test_inline_sweep_goes_on_after_base_exceptions(mb: Path, cli_signals: None, tmp_path: Path) -> None:
    f = JobFactory()
    jobs = [f.make("mb", "mb-walk", 0, planner_params={"how": h}) for h in ("system_exit", "generator_exit", "none")]
    with ResultStore(tmp_path / "r.sqlite") as store:
        summary = run_sweep(jobs, store, InlineExecutor())
        terms = sorted(r["termination"] for r in store.rows())
    assert summary.done == 3 and not summary.interrupted
    assert terms == ["completed", "planner_error", "planner_error"]
