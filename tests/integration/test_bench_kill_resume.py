"""``fb bench`` killed with SIGKILL (and interrupted with Ctrl-C) mid-sweep, then rerun:
the store ends up row for row identical to an uninterrupted run.

Needs the real stack: the example planner ``myplanner`` and followbench-scenarios.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("followbench_scenarios")
pytest.importorskip("followbench_myplanner")

SUITE = """
name: kill-test
seeds: 8
follow:
  - {mode: back, distance: 1.5}
  - {mode: side, distance: 1.5}
scenarios:
  - scenario: two-triangle
  - {scenario: parallel, params: {humans: 5}}
  - {scenario: corridor, params: {humans: 4}}
"""
TOTAL = 8 * 2 * 3
TIMING_METRICS = ("plan_time_mean_ms", "plan_time_p95_ms", "plan_time_max_ms")


def fb(*args: str) -> list[str]:
    return [sys.executable, "-m", "followbench.cli.main", *args]


def bench_args(suite: Path, store: Path, *extra: str) -> list[str]:
    return fb("bench", str(suite), "--planners", "myplanner", "--store", str(store), "--max-steps", "120", *extra)


def stored(store: Path) -> int:
    if not store.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=1) as c:
            return int(c.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])
    except sqlite3.Error:
        return 0  # not created yet


def comparable(store: Path) -> dict[str, tuple[Any, ...]]:
    """key -> everything but wall-time columns and wall-time metrics."""
    with sqlite3.connect(store) as c:
        c.row_factory = sqlite3.Row
        rows = c.execute("SELECT * FROM episodes ORDER BY key").fetchall()
    out = {}
    for r in rows:
        m = {k: v for k, v in json.loads(r["metrics"]).items() if k not in TIMING_METRICS}
        out[r["key"]] = (
            r["planner"],
            r["planner_params"],
            r["scenario"],
            r["scenario_params"],
            r["seed"],
            r["profile"],
            r["termination"],
            r["success"],
            r["steps"],
            r["max_steps"],
            r["n_humans"],
            json.dumps(m, sort_keys=True),
        )
    return out


def run_until(args: list[str], store: Path, at_least: int, sig: int, timeout: float = 60.0) -> tuple[int, int, str]:
    """Start ``args`` in its own process group, send ``sig`` to the group once ``at_least``
    rows are stored; returns (exit code, rows stored at the signal, stdout + stderr)."""
    # a background job of a non-interactive shell (CI, nohup ... &) inherits SIGINT ignored, and Python
    # then keeps it ignored: give the sweep the default disposition, as a terminal's foreground job has
    proc = subprocess.Popen(
        args,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # noqa: PLW1509 - no threads here
    )
    deadline = time.monotonic() + timeout
    n = 0
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            n = stored(store)
            if n >= at_least:
                os.killpg(proc.pid, sig)
                break
            time.sleep(0.01)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, n, out + err


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("kill")
    suite = tmp / "suite.yaml"
    suite.write_text(SUITE)
    ref = tmp / "reference.sqlite"
    res = subprocess.run(
        bench_args(suite, ref, "--executor", "inline", "--json"), capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["done"] == TOTAL and summary["failed"] == 0
    return suite, ref


@pytest.mark.parametrize("executor", ["process", "inline"])
def test_sigkill_then_rerun_gives_the_same_store(reference: tuple[Path, Path], tmp_path: Path, executor: str) -> None:
    suite, ref = reference
    store = tmp_path / "killed.sqlite"
    args = bench_args(suite, store, "--executor", executor, "--workers", "2", "--chunksize", "1")
    code, _, _ = run_until(args, store, at_least=4, sig=signal.SIGKILL)
    assert code == -signal.SIGKILL, "the sweep finished before it could be killed"
    survived = stored(store)
    assert 4 <= survived < TOTAL
    with sqlite3.connect(store) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    res = subprocess.run([*args, "--json"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["skipped"] == survived and summary["done"] == TOTAL - survived and summary["remaining"] == 0
    assert comparable(store) == comparable(ref)  # row for row, no duplicate, no gap


def test_ctrl_c_stops_cleanly_and_resumes(reference: tuple[Path, Path], tmp_path: Path) -> None:
    suite, ref = reference
    store = tmp_path / "interrupted.sqlite"
    args = bench_args(suite, store, "--workers", "2", "--chunksize", "1")
    code, _, output = run_until(args, store, at_least=3, sig=signal.SIGINT)
    assert code == 130, output
    assert "interrupted:" in output and "rerun the same command to resume" in output
    kept = stored(store)
    res = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"{TOTAL - kept} run, {kept} skipped" in res.stdout
    assert comparable(store) == comparable(ref)


def test_missing_planner_fails_before_anything_runs(reference: tuple[Path, Path], tmp_path: Path) -> None:
    suite, _ = reference
    store = tmp_path / "none.sqlite"
    res = subprocess.run(
        fb("bench", str(suite), "--planners", "myplanner,myplaner", "--store", str(store)),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1] == (
        "error: --planners: unknown planner 'myplaner'; did you mean 'myplanner'?"
    )
    assert not store.exists()
