"""The SQLite results store: schema, resume semantics, and clear errors for files that are
not stores, newer schemas and a full disk (the store is left intact, rows are not lost)."""

from __future__ import annotations

import csv
import importlib.util
import json
import sqlite3
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from followbench.bench.store import SCHEMA_VERSION, ResultStore, StoreError, StoreFullError
from followbench.cli.main import cli


def row(i: int, **kw: Any) -> dict[str, Any]:
    r = {
        "key": f"k{i:04d}",
        "planner": "p",
        "planner_version": "1",
        "planner_params": {"a": 1},
        "scenario": "s-v1",
        "scenario_version": 1,
        "scenario_params": {"humans": i % 3, "follow": "back"},
        "family": "crowd",
        "seed": i,
        "follow": "back",
        "distance": 1.5,
        "side": "left",
        "n_humans": i % 3,
        "profile": "paper",
        "realtime": 0,
        "simulator": "reference",
        "termination": "completed",
        "success": 1,
        "error": None,
        "steps": 10 + i,
        "max_steps": 100,
        "wall_s": 0.1,
        "plan_time_mean_ms": 1.0,
        "metrics": {"sr": 100.0, "tvr": 50.0 + i, "termination": "completed"},
        "not_available": {},
        "versions": {"followbench-core": "0.1.0"},
        "log_path": None,
        "worker": "h:1",
        "finished_at": "now",
        "padding": None,
    }
    r.update(kw)
    return r


def integrity(path: Path) -> str:
    with sqlite3.connect(path) as c:
        return str(c.execute("PRAGMA integrity_check").fetchone()[0])


def test_create_insert_resume_no_duplicates(tmp_path: Path) -> None:
    p = tmp_path / "results.sqlite"
    with ResultStore(p) as s:
        assert s.insert([row(i) for i in range(5)]) == 5
        assert s.insert([row(3), row(4), row(5)]) == 1  # existing keys are ignored
        assert s.count() == 6 and s.done_keys() == {f"k{i:04d}" for i in range(6)}
    with ResultStore(p, create=False) as s:
        rows = s.rows()
        assert [r["key"] for r in rows] == sorted(f"k{i:04d}" for i in range(6))
        assert rows[1]["metrics"]["tvr"] == 51.0 and rows[1]["scenario_params"]["humans"] == 1
        assert s.meta["format"] == "followbench.results" and s.meta["schema_version"] == str(SCHEMA_VERSION)
        assert s.keys_where("seed", [1, 2]) == {"k0001", "k0002"}
        assert s.delete(["k0001"]) == 1 and s.count() == 5
    with sqlite3.connect(p) as c:
        assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_not_a_sqlite_file(tmp_path: Path) -> None:
    p = tmp_path / "results.sqlite"
    p.write_bytes(b"this is certainly not a database\n" * 10)
    with pytest.raises(StoreError, match=r"results.sqlite: not a SQLite database$"):
        ResultStore(p)
    assert p.read_bytes().startswith(b"this is certainly")  # untouched


def test_damaged_sqlite_file(tmp_path: Path) -> None:
    p = tmp_path / "results.sqlite"
    with ResultStore(p) as s:
        s.insert([row(0)])
    data = bytearray(p.read_bytes())
    data[16:100] = b"\xff" * 84  # header fields after the magic string
    p.write_bytes(bytes(data))
    with pytest.raises(StoreError, match=r"results.sqlite: "):
        ResultStore(p)


def test_foreign_sqlite_file(tmp_path: Path) -> None:
    p = tmp_path / "results.sqlite"
    with sqlite3.connect(p) as c:
        c.execute("CREATE TABLE songs (title TEXT)")
        c.execute("INSERT INTO songs VALUES ('x')")
    with pytest.raises(StoreError, match=r"results.sqlite: not a followbench results store \(no followbench meta "):
        ResultStore(p)
    with sqlite3.connect(p) as c:  # a meta table of someone else's
        c.execute("CREATE TABLE meta (key TEXT, value TEXT)")
        c.execute("INSERT INTO meta VALUES ('format', 'other')")
    with pytest.raises(StoreError, match="not a followbench results store"):
        ResultStore(p)
    with sqlite3.connect(p) as c:
        assert c.execute("SELECT COUNT(*) FROM songs").fetchone()[0] == 1


def test_newer_schema(tmp_path: Path) -> None:
    p = tmp_path / "results.sqlite"
    ResultStore(p).close()
    with sqlite3.connect(p) as c:
        c.execute("UPDATE meta SET value='99' WHERE key='schema_version'")
    with pytest.raises(StoreError, match=r"schema version 99 is newer than this followbench reads \(1\); upgrade"):
        ResultStore(p)


def test_missing_store_for_reading(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="no such results store"):
        ResultStore(tmp_path / "nope.sqlite", create=False)


def test_full_disk_real_sqlite_full(tmp_path: Path) -> None:
    """A genuine SQLITE_FULL (page limit): rollback, store intact, rows kept and recovered."""
    p = tmp_path / "results.sqlite"
    s = ResultStore(p)
    s.insert([row(i) for i in range(3)])
    pages = s._conn.execute("PRAGMA page_count").fetchone()[0]
    s._conn.execute(f"PRAGMA max_page_count = {pages + 1}")
    big = [row(100 + i, error="x" * 20000) for i in range(5)]
    with pytest.raises(
        StoreFullError,
        match=r"results.sqlite: database or disk is full; the store is intact; "
        r"5 computed row\(s\) kept in .*unsaved.jsonl",
    ):
        s.insert(big)
    assert s.count() == 3 and len(s.pending) == 5
    with pytest.raises(StoreFullError):  # retried first, fails again, not duplicated in the side file
        s.insert([row(200)])
    assert len(s.pending) == 6
    s.close()
    assert integrity(p) == "ok"
    side = p.with_name(p.name + ".unsaved.jsonl")
    assert len(side.read_text().splitlines()) == 6
    with ResultStore(p) as again:  # space is back (the limit was per connection): imported once
        assert again.recovered == 6 and again.count() == 9 and not side.exists()
        assert again.rows(where="WHERE key = ?", args=("k0100",))[0]["error"] == "x" * 20000


class _FullConnection:
    """A connection whose writes fail as on a full disk."""

    def __init__(self, conn: sqlite3.Connection) -> None:
        self._conn = conn

    def executemany(self, *a: Any, **k: Any) -> Any:
        raise sqlite3.OperationalError("database or disk is full")

    def __getattr__(self, name: str) -> Any:
        return getattr(self._conn, name)


def test_full_disk_simulated_then_space_comes_back(tmp_path: Path) -> None:
    p = tmp_path / "results.sqlite"
    s = ResultStore(p)
    s.insert([row(0)])
    real = s._conn
    s._conn = _FullConnection(real)
    with pytest.raises(StoreFullError, match="database or disk is full"):
        s.insert([row(1), row(2)])
    assert s.pending and s.side_file.exists()
    s._conn = real  # space freed: the next insert writes the kept rows first
    assert s.insert([row(3)]) == 3 and not s.pending and not s.side_file.exists()
    assert s.count() == 4
    s.close()


def test_cli_errors_are_one_line(tmp_path: Path) -> None:
    p = tmp_path / "results.sqlite"
    p.write_text("garbage")
    runner = CliRunner()
    for args in (["report", str(p), "--out", str(tmp_path / "r")], ["export", str(p)]):
        res = runner.invoke(cli, args)
        assert res.exit_code == 2, res.output
        assert res.output.strip().splitlines()[-1] == f"error: {p}: not a SQLite database"


def test_export_csv_and_parquet(tmp_path: Path) -> None:
    p = tmp_path / "results.sqlite"
    with ResultStore(p) as s:
        s.insert([row(i) for i in range(4)])
    res = CliRunner().invoke(cli, ["export", str(p), "--format", "csv", "--out", str(tmp_path / "out.csv")])
    assert res.exit_code == 0, res.output
    with open(tmp_path / "out.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 4 and table[2]["metric.tvr"] == "52.0" and table[2]["metric.termination"] == "completed"
    assert json.loads(table[0]["scenario_params"]) == {"follow": "back", "humans": 0}
    res = CliRunner().invoke(cli, ["export", str(p), "--format", "parquet", "--out", str(tmp_path / "o.parquet")])
    if importlib.util.find_spec("pyarrow") is None:
        assert res.exit_code == 2
        assert "Parquet export needs pyarrow: pip install 'followbench-core[parquet]'" in res.output
    else:
        import pyarrow.parquet as pq

        assert res.exit_code == 0, res.output
        t = pq.read_table(tmp_path / "o.parquet")
        assert t.num_rows == 4 and t.column("metric.tvr").to_pylist() == [50.0, 51.0, 52.0, 53.0]


def test_a_locked_database_is_waited_for_where_sqlite_does_not_wait() -> None:
    """PRAGMA journal_mode=WAL gets "database is locked" at once while another driver opens the
    same new store; it is retried. Other errors are not."""
    import sqlite3

    from followbench.bench.store import _when_unlocked

    calls = []

    def locked_twice() -> str:
        calls.append(1)
        if len(calls) < 3:
            raise sqlite3.OperationalError("database is locked")
        return "wal"

    assert _when_unlocked(locked_twice) == "wal" and len(calls) == 3

    def broken() -> None:
        raise sqlite3.OperationalError("no such table: x")

    with pytest.raises(sqlite3.OperationalError, match="no such table"):
        _when_unlocked(broken)
    with pytest.raises(sqlite3.OperationalError, match="locked"):
        _when_unlocked(lambda: (_ for _ in ()).throw(sqlite3.OperationalError("database is locked")), timeout_s=0.05)
