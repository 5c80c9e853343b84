"""The results store: one SQLite file (stdlib ``sqlite3``), one row per episode.

Schema version 1::

    meta(key TEXT PRIMARY KEY, value TEXT)        -- format=followbench.results, schema_version=1,
                                                  -- created_at, created_by
    episodes(key TEXT PRIMARY KEY, planner, planner_version, planner_params (JSON), scenario,
             scenario_version, scenario_params (JSON), family, seed, follow, distance, side,
             n_humans, profile, realtime, simulator, termination, success, error, steps,
             max_steps, wall_s, cpu_s, plan_time_mean_ms, metrics (JSON), not_available (JSON),
             versions (JSON), log_path, worker, finished_at, compat)

``compat`` (``followbench`` / ``released``, :mod:`followbench.compat`) was added after the first
stores were written: opening a store without it adds the column (its rows read as ``NULL``,
i.e. ``followbench``, the only mode there was).

Durability: WAL journal, ``synchronous=NORMAL`` (a committed transaction survives the
process being killed; only a power loss can lose the last ones). Rows are written with
``INSERT OR IGNORE`` in one transaction per batch, so a ``kill -9`` loses at most the rows
not yet handed to :meth:`ResultStore.insert`, and rerunning never duplicates a key.

Errors are :class:`StoreError` (a :class:`~followbench.errors.FollowbenchError`) with the
path first: a file that is not SQLite, a SQLite file that is not a followbench store, a
store written by a newer followbench, a damaged file. A full disk raises
:class:`StoreFullError`; the failed transaction is rolled back (the store is intact), the
rows that could not be written stay in memory and are appended to ``<store>.unsaved.jsonl``,
which the next :class:`ResultStore` opening that store imports first.
"""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from followbench import __version__
from followbench.errors import FollowbenchError

__all__ = ["COLUMNS", "JSON_COLUMNS", "SCHEMA_VERSION", "STORE_FORMAT", "ResultStore", "StoreError", "StoreFullError"]

STORE_FORMAT = "followbench.results"
SCHEMA_VERSION = 1
_SQLITE_MAGIC = b"SQLite format 3\x00"

#: (column, SQL type) of the ``episodes`` table, in order.
COLUMNS: tuple[tuple[str, str], ...] = (
    ("key", "TEXT PRIMARY KEY NOT NULL"),
    ("planner", "TEXT NOT NULL"),
    ("planner_version", "TEXT"),
    ("planner_params", "TEXT"),
    ("scenario", "TEXT NOT NULL"),
    ("scenario_version", "INTEGER"),
    ("scenario_params", "TEXT"),
    ("family", "TEXT"),
    ("seed", "INTEGER NOT NULL"),
    ("follow", "TEXT"),
    ("distance", "REAL"),
    ("side", "TEXT"),
    ("n_humans", "INTEGER"),
    ("profile", "TEXT"),
    ("realtime", "INTEGER"),
    ("simulator", "TEXT"),
    ("termination", "TEXT"),
    ("success", "INTEGER"),
    ("error", "TEXT"),
    ("steps", "INTEGER"),
    ("max_steps", "INTEGER"),
    ("wall_s", "REAL"),
    ("cpu_s", "REAL"),
    ("plan_time_mean_ms", "REAL"),
    ("metrics", "TEXT"),
    ("not_available", "TEXT"),
    ("versions", "TEXT"),
    ("log_path", "TEXT"),
    ("worker", "TEXT"),
    ("finished_at", "TEXT"),
    ("compat", "TEXT"),
)
COLUMN_NAMES: tuple[str, ...] = tuple(c for c, _ in COLUMNS)
#: Columns holding JSON text (decoded by :meth:`ResultStore.rows`).
JSON_COLUMNS: tuple[str, ...] = ("planner_params", "scenario_params", "metrics", "not_available", "versions")

_FULL_MARKERS = ("database or disk is full", "disk i/o error", "no space left")


class StoreError(FollowbenchError):
    """The results store cannot be opened, read or written; the message starts with its path."""


class StoreFullError(StoreError):
    """The disk (or the store's size limit) is full; unsaved rows were kept (see the message)."""


def _is_full(exc: BaseException) -> bool:
    text = str(exc).lower()
    return any(m in text for m in _FULL_MARKERS)


class ResultStore:
    """A followbench results store at ``path`` (created when missing unless ``create=False``).

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str], *, create: bool = True) -> None:
        self.path = Path(path)
        self.label = str(path)
        self.pending: list[dict[str, Any]] = []  # rows computed but not yet stored (full disk)
        self._side_written = 0  # how many of `pending` are already in the side file
        self.recovered = 0  # rows imported from a side file at opening
        self._missing: set[str] = set()  # columns a read-only older store lacks (read as NULL)
        if not self.path.exists():
            if not create:
                raise StoreError(f"{self.label}: no such results store")
            if self.path.parent and not self.path.parent.exists():
                self.path.parent.mkdir(parents=True, exist_ok=True)
        elif self.path.is_dir():
            raise StoreError(f"{self.label}: is a directory, not a results store")
        else:
            self._check_magic()
        try:
            self._conn: Any = sqlite3.connect(str(self.path), timeout=60.0, isolation_level=None)
        except sqlite3.Error as exc:
            raise StoreError(f"{self.label}: cannot open ({exc})") from None
        try:
            self._setup(create)
        except BaseException:
            self._conn.close()
            raise
        self._import_side_file()

    # ------------------------------------------------------------------ opening
    def _check_magic(self) -> None:
        try:
            with open(self.path, "rb") as fh:
                head = fh.read(len(_SQLITE_MAGIC))
        except OSError as exc:
            raise StoreError(f"{self.label}: cannot read ({exc.strerror or exc})") from None
        if head and head != _SQLITE_MAGIC:
            raise StoreError(f"{self.label}: not a SQLite database")

    def _setup(self, create: bool) -> None:
        c = self._conn
        try:
            tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.label}: not a SQLite database ({exc})") from None
        if not tables:
            if not create:
                raise StoreError(f"{self.label}: empty file, not a followbench results store")
            self._create_schema()
            return
        if "meta" not in tables:
            raise StoreError(f"{self.label}: not a followbench results store (no followbench meta table)")
        try:
            meta = dict(c.execute("SELECT key, value FROM meta").fetchall())
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.label}: not a followbench results store (unreadable meta table: {exc})") from None
        if meta.get("format") != STORE_FORMAT:
            raise StoreError(f"{self.label}: not a followbench results store (no followbench meta table)")
        try:
            version = int(meta.get("schema_version", "0"))
        except ValueError:
            raise StoreError(f"{self.label}: bad schema_version {meta.get('schema_version')!r} in meta") from None
        if version > SCHEMA_VERSION:
            raise StoreError(
                f"{self.label}: results store schema version {version} is newer than this followbench "
                f"reads ({SCHEMA_VERSION}); upgrade followbench-core"
            )
        if version < 1 or "episodes" not in tables:
            raise StoreError(f"{self.label}: damaged results store (schema version {version}, tables {sorted(tables)})")
        self._pragmas()
        self._add_missing_columns()
        self.meta = meta

    def _add_missing_columns(self) -> None:
        """Columns added to schema 1 after a store was created (``compat``): added, ``NULL``."""
        try:
            have = {r[1] for r in self._conn.execute("PRAGMA table_info(episodes)").fetchall()}
            for name, kind in COLUMNS:
                if name not in have:
                    self._conn.execute(f"ALTER TABLE episodes ADD COLUMN {name} {kind}")
        except sqlite3.OperationalError as exc:  # a read-only store: reading still works (missing -> NULL)
            if "readonly" not in str(exc).lower() and "read-only" not in str(exc).lower():
                raise StoreError(f"{self.label}: cannot upgrade the results store ({exc})") from None
            self._missing = {n for n, _ in COLUMNS} - have

    def _pragmas(self) -> None:
        try:
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=NORMAL")
        except sqlite3.OperationalError as exc:  # a read-only directory: reading still works
            if "readonly" not in str(exc).lower() and "read-only" not in str(exc).lower():
                raise StoreError(f"{self.label}: cannot open ({exc})") from None

    def _create_schema(self) -> None:
        self._pragmas()
        cols = ", ".join(f"{name} {kind}" for name, kind in COLUMNS)
        meta = {
            "format": STORE_FORMAT,
            "schema_version": str(SCHEMA_VERSION),
            "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
            "created_by": f"followbench-core {__version__}",
        }
        try:
            with self._transaction():
                self._conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY NOT NULL, value TEXT)")
                self._conn.execute(f"CREATE TABLE episodes ({cols})")
                self._conn.execute("CREATE INDEX episodes_group ON episodes (planner, scenario, profile)")
                self._conn.executemany("INSERT INTO meta (key, value) VALUES (?, ?)", sorted(meta.items()))
        except sqlite3.Error as exc:
            if _is_full(exc):
                raise StoreFullError(f"{self.label}: database or disk is full (cannot create the store)") from None
            raise StoreError(f"{self.label}: cannot create the results store ({exc})") from None
        self.meta = meta

    # ------------------------------------------------------------------ transactions
    def _transaction(self) -> _Transaction:
        return _Transaction(self._conn)

    def close(self) -> None:
        """Close the connection (pending rows stay in the side file if there are any)."""
        if self._conn is not None:
            try:
                self._conn.close()
            finally:
                self._conn = None

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ writing
    @property
    def side_file(self) -> Path:
        """Where rows that could not be written are kept: ``<store>.unsaved.jsonl``."""
        return self.path.with_name(self.path.name + ".unsaved.jsonl")

    def insert(self, rows: Iterable[Mapping[str, Any]]) -> int:
        """Store ``rows`` (and any earlier unsaved ones) in one transaction; returns how many
        were new. Existing keys are left as they are (``INSERT OR IGNORE``).

        On a full disk: rollback, keep the rows (in memory and in :attr:`side_file`), raise
        :class:`StoreFullError`; the next call retries them first.
        """
        new = [dict(r) for r in rows]
        batch = self.pending + new
        if not batch:
            return 0
        try:
            n = self._write(batch)
        except sqlite3.Error as exc:
            self.pending = batch
            if _is_full(exc):
                raise StoreFullError(self._full_message()) from None
            if isinstance(exc, sqlite3.DatabaseError) and "malformed" in str(exc).lower():
                raise StoreError(f"{self.label}: damaged results store ({exc}); {self._save_side()}") from None
            raise StoreError(f"{self.label}: cannot write ({exc}); {self._save_side()}") from None
        if self._side_written and self.side_file.exists():
            self.side_file.unlink()  # everything it held is stored now
        self.pending = []
        self._side_written = 0
        return n

    def _write(self, rows: Sequence[Mapping[str, Any]]) -> int:
        placeholders = ", ".join("?" for _ in COLUMN_NAMES)
        sql = f"INSERT OR IGNORE INTO episodes ({', '.join(COLUMN_NAMES)}) VALUES ({placeholders})"
        values = [tuple(_sql_value(r.get(c)) for c in COLUMN_NAMES) for r in rows]
        with self._transaction():
            before = self._conn.total_changes
            self._conn.executemany(sql, values)
            return int(self._conn.total_changes - before)

    def _save_side(self) -> str:
        todo = self.pending[self._side_written :]
        if not todo:
            return f"{len(self.pending)} unsaved row(s) kept in {self.side_file}"
        try:
            with open(self.side_file, "a", encoding="utf-8") as fh:
                for r in todo:
                    fh.write(json.dumps(r, sort_keys=True, default=str) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            return (
                f"{len(self.pending)} computed row(s) kept in memory only (cannot write {self.side_file}: "
                f"{exc.strerror or exc})"
            )
        self._side_written = len(self.pending)
        return f"{len(self.pending)} computed row(s) kept in {self.side_file} (imported when the store is next opened)"

    def _full_message(self) -> str:
        return (
            f"{self.label}: database or disk is full; the store is intact; {self._save_side()}; "
            "free some space and rerun the same command to resume"
        )

    def _import_side_file(self) -> None:
        side = self.side_file
        if not side.exists():
            return
        rows = []
        try:
            with open(side, encoding="utf-8") as fh:
                for line in fh:
                    line = line.strip()
                    if line:
                        try:
                            rows.append(json.loads(line))
                        except json.JSONDecodeError:
                            continue  # a line cut by the full disk
        except OSError as exc:
            raise StoreError(f"{side}: cannot read unsaved rows ({exc.strerror or exc})") from None
        rows = [r for r in rows if isinstance(r, dict) and r.get("key")]
        try:
            self.recovered = self._write(rows) if rows else 0
        except sqlite3.Error as exc:
            if _is_full(exc):
                raise StoreFullError(
                    f"{self.label}: database or disk is full; {len(rows)} unsaved row(s) remain "
                    f"in {side}; free some space and rerun"
                ) from None
            raise StoreError(f"{self.label}: cannot import {side} ({exc})") from None
        side.unlink()

    def delete(self, keys: Iterable[str]) -> int:
        """Delete rows by key (e.g. to rerun failed episodes); returns how many."""
        ks = [(k,) for k in keys]
        if not ks:
            return 0
        with self._transaction():
            before = self._conn.total_changes
            self._conn.executemany("DELETE FROM episodes WHERE key = ?", ks)
            return int(self._conn.total_changes - before)

    # ------------------------------------------------------------------ reading
    def done_keys(self) -> set[str]:
        """Keys of every stored episode."""
        return {r[0] for r in self._query("SELECT key FROM episodes")}

    def count(self) -> int:
        return int(self._query("SELECT COUNT(*) FROM episodes")[0][0])

    def keys_where(self, column: str, values: Sequence[Any]) -> set[str]:
        if column not in COLUMN_NAMES:
            raise StoreError(f"{self.label}: unknown column {column!r}")
        marks = ", ".join("?" for _ in values)
        return {r[0] for r in self._query(f"SELECT key FROM episodes WHERE {column} IN ({marks})", tuple(values))}

    def iter_rows(self, *, decode: bool = True, where: str = "", args: Sequence[Any] = ()) -> Iterator[dict[str, Any]]:
        """Rows as dicts (JSON columns decoded with ``decode``), ordered by key."""
        names = [c for c in COLUMN_NAMES if c not in self._missing]
        sql = f"SELECT {', '.join(names)} FROM episodes {where} ORDER BY key"
        for tup in self._query(sql, tuple(args)):
            row: dict[str, Any] = dict.fromkeys(self._missing)
            row.update(zip(names, tup, strict=True))
            if decode:
                for c in JSON_COLUMNS:
                    row[c] = json.loads(row[c]) if row[c] else {}
            yield row

    def rows(self, **kw: Any) -> list[dict[str, Any]]:
        return list(self.iter_rows(**kw))

    def profiles(self) -> list[str]:
        return sorted(str(r[0]) for r in self._query("SELECT DISTINCT profile FROM episodes") if r[0] is not None)

    def _query(self, sql: str, args: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
        try:
            return self._conn.execute(sql, args).fetchall()  # type: ignore[no-any-return]
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.label}: cannot read ({exc})") from None


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on any error, including KeyboardInterrupt)."""

    def __init__(self, conn: Any) -> None:
        self.conn = conn

    def __enter__(self) -> None:
        self.conn.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            try:
                self.conn.execute("COMMIT")
                return
            except BaseException:
                self._rollback()
                raise
        self._rollback()

    def _rollback(self) -> None:
        with contextlib.suppress(sqlite3.Error):  # no transaction left to roll back
            self.conn.execute("ROLLBACK")


def _sql_value(v: Any) -> Any:
    if v is None or isinstance(v, (str, int, float, bytes)):
        return v
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, (dict, list, tuple)):
        from followbench.bench.jobs import dumps

        return dumps(v)
    if hasattr(v, "item"):
        return v.item()
    return str(v)


def open_store(path: str | os.PathLike[str], *, create: bool = True) -> ResultStore:
    """Open (or create) a results store; :class:`StoreError` on anything that is not one."""
    return ResultStore(path, create=create)


if __name__ == "__main__":  # pragma: no cover - debugging helper: python -m followbench.bench.store FILE
    with ResultStore(sys.argv[1], create=False) as s:
        print(s.count(), "rows", s.meta)
