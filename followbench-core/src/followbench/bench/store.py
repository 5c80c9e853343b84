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
``INSERT ... ON CONFLICT(key) DO NOTHING`` in one transaction per batch, so a ``kill -9`` loses at most the rows
not yet handed to :meth:`ResultStore.insert`, and rerunning never duplicates a key.

Errors are :class:`StoreError` (a :class:`~followbench.errors.FollowbenchError`) with the
path first: a file that is not SQLite, a SQLite file that is not a followbench store, a
store written by a newer followbench, a damaged file. A full disk raises
:class:`StoreFullError`; the failed transaction is rolled back (the store is intact), the
rows that could not be written stay in memory and are appended to ``<store>.unsaved.jsonl``,
which the next :class:`ResultStore` opening that store imports first (and if even that file
cannot be written, a file of the same name in the system's temporary folder). Whatever
goes wrong while a batch is written (an exception, Ctrl-C, SIGTERM), its rows end up in
the store or in the side file.

Sharing: two drivers (``fb bench`` processes) on one store *claim* the jobs they are about
to run (table ``claims``, one row per key and owner; table ``owners``, one heartbeat per
driver every 10 s): a job claimed by a live driver is left to it, so two drivers share a
sweep instead of both running all of it. A claim whose owner stopped beating for 60 s, or
whose process is gone (same host), is taken over. Both tables are optional: stores without
them (older ones, read-only ones) read as before.

Reading: ``ResultStore(path, readonly=True)`` opens the file read-only (``mode=ro``, and
``immutable=1`` when its folder is read-only too), so a store on read-only media reports.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sqlite3
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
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
#: Columns added to schema 1 after the first stores were written (an older store gets them, ``NULL``).
ADDED_COLUMNS: frozenset[str] = frozenset({"compat"})
#: Columns holding JSON text (decoded by :meth:`ResultStore.rows`).
JSON_COLUMNS: tuple[str, ...] = ("planner_params", "scenario_params", "metrics", "not_available", "versions")

_FULL_MARKERS = ("database or disk is full", "disk i/o error", "no space left")
#: A driver's claims are taken over when it has not beaten for this long (s).
CLAIM_STALE_S = 60.0
#: How often (s) a driver holding claims refreshes its heartbeat.
CLAIM_HEARTBEAT_S = 10.0
_SQL_BATCH = 500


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

    def __init__(self, path: str | os.PathLike[str], *, create: bool = True, readonly: bool = False) -> None:
        self.path = Path(path)
        self.label = str(path)
        self.readonly = readonly
        self.pending: list[dict[str, Any]] = []  # rows computed but not yet stored (full disk)
        self._side_written = 0  # how many of `pending` are already in the side file
        self.recovered = 0  # rows imported from a side file at opening
        self.owner = f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
        self._claiming = False
        self._beat_stop: threading.Event | None = None
        self._conn: Any = None
        self._missing: set[str] = set()  # added columns a read-only older store lacks (read as NULL)
        if not self.path.exists():
            if not create or readonly:
                raise StoreError(f"{self.label}: no such results store")
            if self.path.parent and not self.path.parent.exists():
                try:
                    self.path.parent.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise StoreError(f"{self.label}: cannot create its folder ({exc.strerror or exc})") from None
        elif self.path.is_dir():
            raise StoreError(f"{self.label}: is a directory, not a results store")
        else:
            self._check_magic()
        if not readonly:
            self._check_writable()
        self._conn = self._connect()
        try:
            self._setup(create and not readonly)
        except BaseException:
            self._conn.close()
            raise
        if not readonly:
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

    def _check_writable(self) -> None:
        """Up front: a store that cannot take results is refused before anything runs."""
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if self.path.exists() and not os.access(self.path, os.W_OK):
            raise StoreError(f"{self.label}: is read-only, results cannot be stored in it")
        if not os.access(folder, os.W_OK):
            raise StoreError(f"{self.label}: its folder {folder} is read-only, results cannot be stored there")

    def _connect(self) -> Any:
        try:
            if not self.readonly:
                return sqlite3.connect(str(self.path), timeout=60.0, isolation_level=None)
            uri = f"file:{self.path.absolute().as_posix()}?mode=ro"
            conn = sqlite3.connect(uri, uri=True, timeout=60.0, isolation_level=None)
            try:
                conn.execute("SELECT name FROM sqlite_master LIMIT 1").fetchall()
                return conn
            except sqlite3.OperationalError:  # a WAL store in a read-only folder: no -shm can be made
                conn.close()
                return sqlite3.connect(uri + "&immutable=1", uri=True, timeout=60.0, isolation_level=None)
        except sqlite3.Error as exc:
            raise StoreError(f"{self.label}: cannot open ({exc})") from None

    def _setup(self, create: bool) -> None:
        c = self._conn
        try:
            tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        except sqlite3.DatabaseError as exc:
            if "not a database" in str(exc).lower() or "malformed" in str(exc).lower():
                raise StoreError(f"{self.label}: not a SQLite database ({exc})") from None
            raise StoreError(f"{self.label}: cannot open ({exc})") from None
        if not tables:
            if not create:
                raise StoreError(f"{self.label}: empty file, not a followbench results store")
            self._create_schema()
            return
        if "meta" not in tables:
            raise StoreError(f"{self.label}: not a followbench results store (no followbench meta table)")
        try:
            meta = {str(k): str(v) for k, v in c.execute("SELECT key, value FROM meta").fetchall()}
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
        try:
            have = {str(r[1]) for r in c.execute("PRAGMA table_info(episodes)").fetchall()}
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.label}: damaged results store (unreadable episodes table: {exc})") from None
        missing = [name for name in COLUMN_NAMES if name not in have and name not in ADDED_COLUMNS]
        if missing:
            raise StoreError(
                f"{self.label}: damaged results store (table episodes lacks column(s) {', '.join(missing)})"
            )
        self._claiming = "claims" in tables and "owners" in tables
        if not self.readonly:
            self._pragmas()
        self._add_missing_columns(have)
        self.meta = meta

    def _add_missing_columns(self, have: set[str]) -> None:
        """Columns added to schema 1 after a store was created (:data:`ADDED_COLUMNS`): added as
        ``NULL``; a read-only store is read with them ``NULL``."""
        absent = {n for n in ADDED_COLUMNS if n not in have}
        if not absent:
            return
        if self.readonly:
            self._missing = absent
            return
        try:
            for name, kind in COLUMNS:
                if name in absent:
                    try:
                        self._conn.execute(f"ALTER TABLE episodes ADD COLUMN {name} {kind}")
                    except sqlite3.OperationalError as exc:  # another driver added it first
                        if "duplicate column" not in str(exc).lower():
                            raise
        except sqlite3.OperationalError as exc:  # a read-only file opened for writing: reading still works
            if "readonly" not in str(exc).lower() and "read-only" not in str(exc).lower():
                raise StoreError(f"{self.label}: cannot upgrade the results store ({exc})") from None
            self._missing = absent

    def _pragmas(self) -> None:
        try:
            # switching the journal mode takes the lock without SQLite's busy handler: another
            # driver opening the same new store at that moment gives "database is locked" at once
            _when_unlocked(lambda: self._conn.execute("PRAGMA journal_mode=WAL"))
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
                # another driver may have created it between our look and this lock: then keep its
                if self._conn.execute("SELECT COUNT(*) FROM sqlite_master WHERE type='table'").fetchone()[0]:
                    created = False
                else:
                    created = True
                    self._conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY NOT NULL, value TEXT)")
                    self._conn.execute(f"CREATE TABLE episodes ({cols})")
                    self._conn.execute("CREATE INDEX episodes_group ON episodes (planner, scenario, profile)")
                    self._conn.executemany("INSERT INTO meta (key, value) VALUES (?, ?)", sorted(meta.items()))
        except sqlite3.Error as exc:
            if _is_full(exc):
                raise StoreFullError(f"{self.label}: database or disk is full (cannot create the store)") from None
            raise StoreError(f"{self.label}: cannot create the results store ({exc})") from None
        if not created:
            self._setup(create=False)
            return
        self.meta = meta

    # ------------------------------------------------------------------ transactions
    def _transaction(self) -> _Transaction:
        return _Transaction(self._conn)

    def close(self) -> None:
        """Release this driver's claims and close the connection (pending rows stay in the
        side file if there are any)."""
        if self._beat_stop is not None:
            self._beat_stop.set()
            self._beat_stop = None
        if self._conn is not None:
            try:
                if self._claiming and not self.readonly:
                    with contextlib.suppress(sqlite3.Error), self._transaction():
                        self._conn.execute("DELETE FROM claims WHERE owner = ?", (self.owner,))
                        self._conn.execute("DELETE FROM owners WHERE owner = ?", (self.owner,))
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
        were new. Existing keys are left as they are (``ON CONFLICT DO NOTHING``); their claims
        are released.

        On a full disk: rollback, keep the rows (in memory and in :attr:`side_file`), raise
        :class:`StoreFullError`; the next call retries them first. Any other failure, an
        interrupt included, also keeps them in the side file before it propagates.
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
        except Exception as exc:
            self.pending = batch
            raise StoreError(f"{self.label}: cannot write ({type(exc).__name__}: {exc}); {self._save_side()}") from None
        except BaseException:  # Ctrl-C / SIGTERM during the transaction: rolled back, rows kept
            self.pending = batch
            self._save_side()
            raise
        if self._side_written and self.side_file.exists():
            with contextlib.suppress(OSError):
                self.side_file.unlink()  # everything it held is stored now
        self.pending = []
        self._side_written = 0
        return n

    def _write(self, rows: Sequence[Mapping[str, Any]]) -> int:
        placeholders = ", ".join("?" for _ in COLUMN_NAMES)
        # ON CONFLICT(key) DO NOTHING, not INSERT OR IGNORE: a stored key is skipped, but a
        # row that breaks another constraint (a NOT NULL column) fails loudly, never vanishes
        sql = f"INSERT INTO episodes ({', '.join(COLUMN_NAMES)}) VALUES ({placeholders}) ON CONFLICT(key) DO NOTHING"
        values = [tuple(_sql_value(r.get(c)) for c in COLUMN_NAMES) for r in rows]
        with self._transaction():
            before = self._conn.total_changes
            self._conn.executemany(sql, values)
            n = int(self._conn.total_changes - before)
            if self._claiming:
                self._conn.executemany("DELETE FROM claims WHERE key = ?", [(v[0],) for v in values])
            return n

    def _save_side(self) -> str:
        todo = self.pending[self._side_written :]
        if not todo:
            return f"{len(self.pending)} unsaved row(s) kept in {self.side_file}"
        text = "".join(json.dumps(r, sort_keys=True, default=str) + "\n" for r in todo)
        try:
            _append_synced(self.side_file, text)
        except OSError as exc:
            spare = Path(tempfile.gettempdir()) / self.side_file.name
            try:
                _append_synced(spare, text)
            except OSError:
                return (
                    f"{len(self.pending)} computed row(s) kept in memory only (cannot write {self.side_file}: "
                    f"{exc.strerror or exc})"
                )
            self._side_written = len(self.pending)
            return (
                f"{len(self.pending)} computed row(s) kept in {spare} (cannot write {self.side_file}: "
                f"{exc.strerror or exc}; move it beside the store to import them)"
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

    # ------------------------------------------------------------------ sharing a store
    def claim(self, keys: Sequence[str]) -> set[str]:
        """Claim for this driver those of ``keys`` that are neither stored nor claimed by
        another live driver; returns them. Stale claims (see the module docstring) are
        taken over."""
        keys = list(dict.fromkeys(keys))
        if not keys:
            return set()
        now = time.time()
        mine: list[str] = []
        try:
            with self._transaction():
                if not self._claiming:
                    self._conn.execute(
                        "CREATE TABLE IF NOT EXISTS claims (key TEXT PRIMARY KEY NOT NULL, owner TEXT NOT NULL, "
                        "claimed_at REAL NOT NULL)"
                    )
                    self._conn.execute(
                        "CREATE TABLE IF NOT EXISTS owners (owner TEXT PRIMARY KEY NOT NULL, host TEXT, pid INTEGER, "
                        "heartbeat_at REAL NOT NULL)"
                    )
                    self._claiming = True
                self._conn.execute(
                    "INSERT OR REPLACE INTO owners (owner, host, pid, heartbeat_at) VALUES (?, ?, ?, ?)",
                    (self.owner, socket.gethostname(), os.getpid(), now),
                )
                self._expire_claims(now)
                for i in range(0, len(keys), _SQL_BATCH):
                    part = keys[i : i + _SQL_BATCH]
                    marks = ", ".join("?" for _ in part)
                    taken = {r[0] for r in self._conn.execute(f"SELECT key FROM episodes WHERE key IN ({marks})", part)}
                    taken |= {
                        r[0]
                        for r in self._conn.execute(
                            f"SELECT key FROM claims WHERE key IN ({marks}) AND owner != ?", (*part, self.owner)
                        )
                    }
                    mine += [k for k in part if k not in taken]
                self._conn.executemany(
                    "INSERT OR REPLACE INTO claims (key, owner, claimed_at) VALUES (?, ?, ?)",
                    [(k, self.owner, now) for k in mine],
                )
        except sqlite3.Error as exc:
            if _is_full(exc):
                raise StoreFullError(f"{self.label}: database or disk is full (cannot claim episodes)") from None
            raise StoreError(f"{self.label}: cannot claim episodes ({exc})") from None
        self._start_heartbeat()
        return set(mine)

    def _expire_claims(self, now: float) -> None:
        host = socket.gethostname()
        dead = []
        for owner, o_host, pid, beat in self._conn.execute(
            "SELECT owner, host, pid, heartbeat_at FROM owners WHERE owner != ?", (self.owner,)
        ).fetchall():
            if beat is None or beat < now - CLAIM_STALE_S or (o_host == host and not _pid_alive(pid)):
                dead.append((owner,))
        self._conn.executemany("DELETE FROM claims WHERE owner = ?", dead)
        self._conn.executemany("DELETE FROM owners WHERE owner = ?", dead)
        self._conn.execute("DELETE FROM claims WHERE owner NOT IN (SELECT owner FROM owners)")

    def _start_heartbeat(self) -> None:
        if self._beat_stop is not None:
            return
        stop = self._beat_stop = threading.Event()
        path, owner = str(self.path), self.owner

        def beat() -> None:
            try:
                conn = sqlite3.connect(path, timeout=30.0, isolation_level=None)
            except sqlite3.Error:
                return
            try:
                while not stop.wait(CLAIM_HEARTBEAT_S):
                    with contextlib.suppress(sqlite3.Error):
                        conn.execute("UPDATE owners SET heartbeat_at = ? WHERE owner = ?", (time.time(), owner))
            finally:
                conn.close()

        threading.Thread(target=beat, name="followbench-store-heartbeat", daemon=True).start()

    def stored(self, keys: Iterable[str]) -> set[str]:
        """Those of ``keys`` that are stored."""
        keys = list(keys)
        out: set[str] = set()
        for i in range(0, len(keys), _SQL_BATCH):
            part = keys[i : i + _SQL_BATCH]
            marks = ", ".join("?" for _ in part)
            out |= {r[0] for r in self._query(f"SELECT key FROM episodes WHERE key IN ({marks})", tuple(part))}
        return out

    # ------------------------------------------------------------------ reading
    def done_keys(self) -> set[str]:
        """Keys of every stored episode."""
        return {r[0] for r in self._query("SELECT key FROM episodes")}

    def outcomes(self, keys: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """``key``, ``planner``, ``termination`` and ``success`` of the stored rows (of ``keys``
        only, when given): what an outcome summary counts, without decoding the metrics."""
        sql = "SELECT key, planner, termination, success FROM episodes"
        names = ("key", "planner", "termination", "success")
        if keys is None:
            return [dict(zip(names, r, strict=True)) for r in self._query(sql)]
        keys = list(dict.fromkeys(keys))
        out: list[dict[str, Any]] = []
        for i in range(0, len(keys), _SQL_BATCH):
            part = keys[i : i + _SQL_BATCH]
            marks = ", ".join("?" for _ in part)
            rows = self._query(f"{sql} WHERE key IN ({marks})", tuple(part))
            out.extend(dict(zip(names, r, strict=True)) for r in rows)
        return out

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
                    row[c] = self._decode(row, c)
            yield row

    def _decode(self, row: dict[str, Any], column: str) -> Any:
        cell = row[column]
        if not cell:
            return {}
        try:
            value = json.loads(cell)
        except (TypeError, ValueError, RecursionError):
            raise StoreError(
                f"{self.label}: row {row.get('key')!r}: column {column} is not valid JSON ({str(cell)[:40]!r})"
            ) from None
        if not isinstance(value, dict):
            raise StoreError(
                f"{self.label}: row {row.get('key')!r}: column {column} holds {type(value).__name__}, "
                "expected an object"
            )
        return value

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


_INT64 = (-(2**63), 2**63 - 1)


def _when_unlocked(fn: Callable[[], Any], timeout_s: float = 60.0) -> Any:
    """``fn()``, retried while SQLite says the database is locked or busy (up to ``timeout_s``,
    as the connection's own busy timeout), for statements its busy handler does not cover."""
    deadline = time.monotonic() + timeout_s
    delay = 0.005
    while True:
        try:
            return fn()
        except sqlite3.OperationalError as exc:
            text = str(exc).lower()
            if ("locked" not in text and "busy" not in text) or time.monotonic() > deadline:
                raise
            time.sleep(delay)
            delay = min(0.2, 2 * delay)


def _sql_value(v: Any) -> Any:
    """A column value SQLite can hold, whatever the row carries (never raises)."""
    if v is None or isinstance(v, (str, float, bytes)):
        return v
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int):
        return v if _INT64[0] <= v <= _INT64[1] else str(v)
    if isinstance(v, (dict, list, tuple)):
        from followbench.bench.jobs import dumps

        try:
            return dumps(v)
        except (TypeError, ValueError, RecursionError):
            return json.dumps(v, default=str, sort_keys=True)
    if hasattr(v, "item"):
        with contextlib.suppress(Exception):
            return _sql_value(v.item())
    try:
        return str(v)
    except Exception:  # noqa: BLE001
        return repr(type(v))


def _append_synced(path: Path, text: str) -> None:
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())


def _pid_alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, TypeError, ValueError):
        return True
    return True


def open_store(path: str | os.PathLike[str], *, create: bool = True, readonly: bool = False) -> ResultStore:
    """Open (or create) a results store; :class:`StoreError` on anything that is not one."""
    return ResultStore(path, create=create, readonly=readonly)


if __name__ == "__main__":  # pragma: no cover - debugging helper: python -m followbench.bench.store FILE
    with ResultStore(sys.argv[1], create=False) as s:
        print(s.count(), "rows", s.meta)
