"""Regression tests of issue 11's classes 3 (validate before computing), 4 (every computed
row reaches the store or its side file), 5 (no traceback: one-line errors, FB_TRACEBACK)
and 9 (clear messages). Classes 1, 2, 6, 7 and 8 are in tests/misbehaving; the fuzz tests
of class 5 in test_fuzz_inputs.py."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from followbench.bench.executors import InlineExecutor
from followbench.bench.jobs import make_job, run_job
from followbench.bench.store import ResultStore, StoreError
from followbench.bench.sweep import jobs_from_suite, run_sweep
from followbench.cli.main import cli
from followbench.errors import LogFormatError, ParamError
from followbench.metrics.realrobot import load_real_log
from followbench.plugins import registry as registry_mod
from followbench.runner import RunOptions, run_episode
from followbench.suite import SuiteError, parse_suite

from .doubles import FakeSimulator, tiny_world
from .test_sweep import TOY_SUITE, install_toy


@pytest.fixture
def toy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    yield install_toy(tmp_path / "site", monkeypatch)
    registry_mod.reset_registry()
    sys.modules.pop("fb_bench_toy", None)


def fb(*args: str, env: dict[str, str] | None = None) -> Any:
    return CliRunner(env=env).invoke(cli, list(args))


def one_line_error(res: Any, code: int = 2) -> str:
    assert res.exit_code == code, (res.exit_code, res.output)
    assert "Traceback" not in res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    return str(lines[0])


def toy_suite(tmp_path: Path, **changes: Any) -> Path:
    import yaml

    path = tmp_path / "toy.yaml"
    path.write_text(yaml.safe_dump({**TOY_SUITE, **changes}))
    return path


# ---------------------------------------------------------------------- class 3: validate before computing


def test_seeds_a_store_cannot_hold_are_refused_up_front(toy: Path, tmp_path: Path) -> None:
    base = {"name": "s", "scenarios": ["toy"]}
    with pytest.raises(SuiteError, match=r"seeds: the last seed 9223372036854775809 is above 2\^63 - 1"):
        parse_suite({**base, "seeds": {"start": 2**63 - 2, "count": 4}}, "s.yaml")
    with pytest.raises(SuiteError, match=r"seeds\[0\]: seed above 2\^63 - 1"):
        parse_suite({**base, "seeds": [2**64]}, "s.yaml")
    with pytest.raises(ParamError, match=r"seed must be an integer in \[0, 2\^63 - 1\]"):
        make_job("chaser", "toy", 2**63)
    err = one_line_error(fb("run", "--planner", "chaser", "--scenario", "toy", "--seed", str(2**63)))
    assert "seed must be an integer in [0, 2^63 - 1]" in err


def test_output_folders_are_checked_before_anything_runs(toy: Path, tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    suite = toy_suite(tmp_path)
    store = tmp_path / "r.sqlite"
    err = one_line_error(fb("bench", str(suite), "--store", str(store), "--logs", str(blocker / "logs")))
    assert err.startswith(f"error: --logs {blocker / 'logs'}: cannot create the folder (")
    assert not store.exists()
    err = one_line_error(fb("run", "--planner", "chaser", "--scenario", "toy", "--out", str(blocker / "out")))
    assert err.startswith(f"error: --out {blocker / 'out'}: cannot create the folder (")
    err = one_line_error(fb("bench", str(suite), "--store", str(blocker / "r.sqlite")))
    assert err == f"error: --store {blocker / 'r.sqlite'}: {blocker} is a file, not a folder"


def test_a_store_without_its_columns_is_refused_at_opening(tmp_path: Path) -> None:
    path = tmp_path / "r.sqlite"
    ResultStore(path).close()
    with sqlite3.connect(path) as c:
        c.execute("ALTER TABLE episodes DROP COLUMN metrics")
    with pytest.raises(StoreError, match=r"damaged results store \(table episodes lacks column\(s\) metrics\)"):
        ResultStore(path)


def test_a_failed_log_write_does_not_overwrite_the_outcome(toy: Path, tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    row = run_job(make_job("chaser", "toy", 0), log_path=blocker / "log.npz")
    assert row["termination"] in ("completed", "collision") and row["steps"] > 0
    assert row["log_path"] is None and "sr" in json.loads(row["metrics"])
    assert row["error"].startswith(f"episode log not written to {blocker / 'log.npz'}: ")


def test_max_steps_is_bounded_and_costs_only_the_steps_run() -> None:
    log = run_episode(
        _Straight(), tiny_world(collide_at=12), 0, simulator=FakeSimulator(), options=RunOptions(max_steps=1_000_000)
    )
    assert log.termination == "collision" and log.n_samples == 13 and log.header["max_steps"] == 1_000_000
    with pytest.raises(ParamError, match=r"max_steps must be in \[1, 1000000\], got 1000001"):
        run_episode(_Straight(), tiny_world(), 0, simulator=FakeSimulator(), options=RunOptions(max_steps=1_000_001))
    with pytest.raises(ParamError, match=r"max_steps must be an integer in \[1, 1000000\]"):
        make_job("x", "y", 0, max_steps=10**12)


class _Straight:
    def reset(self, context: Any, rng: Any) -> None:
        pass

    def plan(self, obs: Any) -> Any:
        from followbench.types import Command

        return Command(v=0.5, w=0.0)


def test_an_episode_log_header_field_of_the_wrong_type_is_a_one_line_error(tmp_path: Path) -> None:
    """Found by the fuzz test: a header whose dt_s is null crashed the metrics."""
    log = run_episode(_Straight(), tiny_world(steps=5), 0, simulator=FakeSimulator())
    for value, shown in ((None, "None"), ("0.1", "'0.1'"), (-1, "-1")):
        log.header["dt_s"] = value
        path = log.save(tmp_path / "log.npz")
        err = one_line_error(fb("evaluate", str(path)))
        assert err == f"error: {path}: header dt_s is {shown}, expected a positive number"


@pytest.mark.parametrize(
    ("robot", "follow", "message"),
    [
        ({"length_m": 0.0, "width_m": 0.5}, None, r"robot.length_m must be in \(0, 10\] m, got 0"),
        ({"length_m": 0.7, "width_m": -1}, None, r"robot.width_m must be in \(0, 10\] m, got -1"),
        (None, {"mode": "back", "distance_m": None}, r"follow.distance_m is not a number \(None\)"),
        (None, {"mode": "back", "distance_m": 0}, r"follow.distance_m must be in \(0, 10\] m, got 0"),
        (None, {"mode": 3}, r"follow.mode must be one of back, side, front, got 3"),
        (None, {"mode": "side", "side": ["left"]}, r"follow.side must be one of left, right, adaptive"),
        (None, {"mode": "back", "angle": 1}, r"follow has unknown key\(s\) \['angle'\]"),
    ],
)
def test_real_robot_logs_need_a_real_robot_and_following_config(
    tmp_path: Path, robot: Any, follow: Any, message: str
) -> None:
    doc: dict[str, Any] = {"samples": [_sample(0.0), _sample(0.1)]}
    if robot is not None:
        doc["robot"] = robot
    if follow is not None:
        doc["follow"] = follow
    path = tmp_path / "log.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(LogFormatError, match=message):
        load_real_log(path)


def _sample(t: float) -> dict[str, float]:
    return {"t": t, "x": t, "y": 0.0, "theta": 0.0, "v": 1.0, "w": 0.0, "target_x": 1.5 + t, "target_y": 0.0}


def test_real_robot_logs_with_a_byte_order_mark_read(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    path.write_text(
        "t,x,y,theta,v,w,target_x,target_y\n0,0,0,0,0,0,1.5,0\n0.1,0.1,0,0,1,0,1.6,0\n", encoding="utf-8-sig"
    )
    assert load_real_log(path).n_steps == 1
    path = tmp_path / "log.json"
    path.write_text(json.dumps({"samples": [_sample(0.0), _sample(0.1)]}), encoding="utf-8-sig")
    assert load_real_log(path).n_steps == 1


# ---------------------------------------------------------------------- class 4: rows reach the store or the side file


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError, MemoryError])
def test_rows_survive_any_exception_while_they_are_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, exc: type[BaseException]
) -> None:
    path = tmp_path / "r.sqlite"
    rows = [{"key": f"k{i}", "planner": "p", "scenario": "s", "termination": "completed", "seed": i} for i in range(3)]
    store = ResultStore(path)

    def boom(batch: Any) -> int:
        raise exc("while writing")

    monkeypatch.setattr(store, "_write", boom)
    with pytest.raises(KeyboardInterrupt if exc is KeyboardInterrupt else StoreError):
        store.insert(rows)
    store.close()
    assert len(store.side_file.read_text().splitlines()) == 3
    monkeypatch.undo()
    with ResultStore(path) as again:
        assert again.recovered == 3 and again.count() == 3 and not again.side_file.exists()


def test_a_value_sqlite_cannot_hold_does_not_lose_the_row(tmp_path: Path) -> None:
    with ResultStore(tmp_path / "r.sqlite") as store:
        row = {"key": "k", "planner": "p", "scenario": "s", "seed": 2**70, "steps": float("nan"), "metrics": {"x": 1}}
        assert store.insert([row]) == 1
        got = store.rows()[0]
    # (SQLite's INTEGER affinity makes the text a REAL: kept, if not exactly)
    assert float(got["seed"]) == float(2**70) and got["metrics"] == {"x": 1} and got["steps"] is None


def test_a_row_that_breaks_a_constraint_is_kept_not_dropped(tmp_path: Path) -> None:
    with ResultStore(tmp_path / "r.sqlite") as store:
        with pytest.raises(
            StoreError, match=r"NOT NULL constraint failed: episodes.planner.*1 computed row\(s\) kept in"
        ):
            store.insert([{"key": "k", "scenario": "s", "seed": 0}])
        assert store.count() == 0 and len(store.side_file.read_text().splitlines()) == 1


def test_ctrl_c_while_a_batch_is_stored_keeps_the_batch(
    toy: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    jobs = jobs_from_suite(parse_suite(TOY_SUITE, "toy.yaml"), seeds=1)
    path = tmp_path / "r.sqlite"
    store = ResultStore(path)
    real = store._write
    calls = []

    def interrupted_second_time(batch: Any) -> int:
        calls.append(len(batch))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(batch)

    monkeypatch.setattr(store, "_write", interrupted_second_time)
    summary = run_sweep(jobs, store, InlineExecutor(), share=False)
    store.close()
    assert summary.interrupted and summary.signal == "SIGINT"
    with ResultStore(path) as again:
        assert again.count() == 2 and again.recovered == 1  # the batch in the failed transaction came back


# ---------------------------------------------------------------------- class 5: no traceback


def test_an_internal_error_is_one_line_and_fb_traceback_shows_it(toy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import followbench.cli.commands as commands

    def bug(profile: str) -> str:
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(commands, "_check_profile", bug)
    args = ("run", "--planner", "chaser", "--scenario", "toy", "--profile", "paper")
    err = one_line_error(fb(*args), code=3)
    assert err == (
        "error: internal error: ZeroDivisionError: a bug (a bug in followbench or a plugin; run with "
        "FB_TRACEBACK=1 (or fb --traceback) for the traceback)"
    )
    for res in (fb(*args, env={"FB_TRACEBACK": "1"}), fb("--traceback", *args)):
        assert res.exit_code == 3
        assert "Traceback (most recent call last)" in res.stderr and "ZeroDivisionError: a bug" in res.stderr
        assert res.stderr.strip().splitlines()[-1].startswith("error: internal error: ZeroDivisionError: a bug")
    res = fb("--traceback", "run", "--planner", "chasr", "--scenario", "toy")  # a user error: traceback on request
    assert res.exit_code == 2 and "Traceback" in res.stderr
    assert res.stderr.strip().splitlines()[-1] == "error: unknown planner 'chasr'; did you mean 'chaser'?"


def test_an_undecodable_store_cell_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as store:
        store.insert([{"key": "abc", "planner": "p", "scenario": "s", "seed": 0, "profile": "paper", "metrics": "{"}])
        with pytest.raises(StoreError, match=r"row 'abc': column metrics is not valid JSON \('\{'\)"):
            store.rows()
    err = one_line_error(fb("export", str(path), "--out", str(tmp_path / "x.csv")))
    assert err == f"error: {path}: row 'abc': column metrics is not valid JSON ('{{')"


def test_output_paths_errors_are_one_line(tmp_path: Path) -> None:
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as store:
        store.insert([{"key": "abc", "planner": "p", "scenario": "s", "seed": 0, "profile": "paper", "metrics": "{}"}])
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    err = one_line_error(fb("export", str(path), "--out", str(blocker / "x.csv")))
    assert err == f"error: --out {blocker / 'x.csv'}: {blocker} is a file, not a folder"
    err = one_line_error(fb("report", str(path), "--out", str(blocker / "report")))
    assert err.startswith(f"error: --out {blocker / 'report'}: cannot create the folder (")


def test_huge_seed_counts_are_refused_or_streamed(toy: Path, tmp_path: Path) -> None:
    suite = toy_suite(tmp_path, seeds=10**15)
    err = one_line_error(fb("bench", str(suite), "--dry-run", "--store", str(tmp_path / "r.sqlite")))
    assert "episodes (1 planner(s)) are more than one sweep holds (2,000,000); use --seeds N" in err
    res = fb("bench", str(suite), "--seeds", "2", "--dry-run", "--json", "--store", str(tmp_path / "r.sqlite"))
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["episodes"] == 2 * 2 * 2  # humans x follow x the first 2 of 10^15 seeds


# ---------------------------------------------------------------------- class 9: clear messages


def test_an_empty_planner_list_and_conflicting_flags_are_errors(toy: Path, tmp_path: Path) -> None:
    suite = toy_suite(tmp_path)
    err = one_line_error(fb("bench", str(suite), "--planners", "", "--dry-run"))
    assert err == "error: --planners: expected a comma-separated list of planner names, got none"
    err = one_line_error(fb("bench", str(suite), "--planners", " , ", "--dry-run"))
    assert err == "error: --planners: expected a comma-separated list of planner names, got none"
    run = ("run", "--planner", "chaser", "--scenario", "toy", "--out", str(tmp_path))
    err = one_line_error(fb(*run, "--follow", "side", "-p", "follow=back"))
    assert err == "error: --follow side conflicts with -p follow=back; give the follow once"
    err = one_line_error(fb(*run, "--distance", "2", "-p", "distance=1.5"))
    assert err == "error: --distance 2 conflicts with -p distance=1.5; give the distance once"
    assert fb(*run, "--follow", "side", "-p", "follow=side", "--max-steps", "5").exit_code == 0


def test_fb_run_exits_1_on_a_planner_error_and_prints_it_in_one_line(toy: Path, tmp_path: Path) -> None:
    res = fb("run", "--planner", "chaser", "--scenario", "toy", "-p", "fail_at=3", "--out", str(tmp_path), "--json")
    assert res.exit_code == 1, res.output
    assert json.loads(res.stdout)["episode"]["termination"] == "planner_error"
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("planner error: plan() raised RuntimeError: chaser gave up at ") and "\n" not in last


def test_not_a_sqlite_database_only_when_it_is_not_one(tmp_path: Path) -> None:
    bad = tmp_path / "bad.sqlite"
    bad.write_text("hello, I am text")
    with pytest.raises(StoreError, match=r"bad.sqlite: not a SQLite database$"):
        ResultStore(bad, readonly=True)
    with pytest.raises(StoreError, match=r"no such results store"):
        ResultStore(tmp_path / "missing.sqlite", readonly=True)


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to run a reader as another user")
def test_a_read_only_store_in_a_read_only_folder_is_readable(tmp_path: Path) -> None:
    """Written here in WAL mode, then read by an unprivileged user who cannot write the folder
    (no -shm file can be made): the reader opens it read-only instead of calling it "not a
    SQLite database"."""
    import pwd
    import tempfile

    try:
        nobody = pwd.getpwnam("nobody")
    except KeyError:
        pytest.skip("no user 'nobody'")
    folder = Path(tempfile.mkdtemp(prefix="fb-ro-"))
    try:
        folder.chmod(0o755)
        path = folder / "r.sqlite"
        with ResultStore(path) as store:
            store.insert([{"key": "abc", "planner": "p", "scenario": "s", "seed": 0, "metrics": "{}"}])
        path.chmod(0o644)
        code = (
            "import sys; from followbench.bench.store import ResultStore\n"
            f"with ResultStore({str(path)!r}, readonly=True) as s: print(s.count())"
        )
        import followbench

        # the store module needs the standard library only: any Python 3.11 the user can run will do
        env = {**os.environ, "PYTHONPATH": str(Path(followbench.__file__).parents[1])}
        res = None
        for python in (sys.executable, "/usr/bin/python3"):
            try:
                res = subprocess.run(
                    [python, "-c", code],
                    capture_output=True,
                    text=True,
                    user=nobody.pw_uid,
                    timeout=120,
                    env=env,
                    cwd="/",
                )
            except (PermissionError, FileNotFoundError):
                continue
            if "Permission denied" not in res.stderr and "No module named" not in res.stderr:
                break
        else:
            pytest.skip("user 'nobody' cannot run a Python that imports followbench here")
        assert res is not None
        assert res.returncode == 0, res.stderr
        assert res.stdout.strip() == "1"
    finally:
        for p in folder.iterdir():
            p.unlink()
        folder.rmdir()


def test_drivers_creating_one_store_at_once_all_get_it(tmp_path: Path) -> None:
    """Two ``fb bench`` started together on a new store: one creates it, the others use it."""
    path = tmp_path / "new.sqlite"
    code = (
        "import sys; from followbench.bench.store import ResultStore\n"
        "with ResultStore(sys.argv[1]) as s:\n"
        "    s.insert([{'key': sys.argv[2], 'planner': 'p', 'scenario': 's', 'seed': 0}])\n"
    )
    procs = [
        subprocess.Popen([sys.executable, "-c", code, str(path), f"k{i}"], stderr=subprocess.PIPE, text=True)
        for i in range(4)
    ]
    errors = [p.communicate(timeout=120)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0, 0], errors
    with ResultStore(path) as store:
        assert store.count() == 4
