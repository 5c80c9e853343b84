"""Inputs of the results machinery: results stores and their compact CSV exports, read into
one list of rows; which rows belong to a suite (and at which level of its grid).

A compact export (:func:`export_compact`, ``fb export --compact``) keeps only what the results
page and the claims need (:data:`COMPACT_COLUMNS` and the ``metric.*`` columns of
:data:`COMPACT_METRICS`), gzip-compressed when the name ends in ``.gz``: the tab:ciStats runs of
six planners in both modes are about 100 kB. Floats are written with ``repr``, so a report
from the export equals the report from the store, byte for byte.
"""

from __future__ import annotations

import csv
import functools
import gzip
import io
import json
import math
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

from followbench.bench.store import ResultStore
from followbench.errors import FollowbenchError

__all__ = [
    "COMPACT_COLUMNS",
    "COMPACT_METRICS",
    "Member",
    "base_scenario",
    "export_compact",
    "identity",
    "load_inputs",
    "members",
    "merge_compact",
    "scene_params",
    "suite_cells",
]

#: Row columns a compact export keeps (``scenario_params`` as JSON).
COMPACT_COLUMNS: tuple[str, ...] = (
    "key",
    "planner",
    "compat",
    "profile",
    "simulator",
    "scenario",
    "family",
    "seed",
    "follow",
    "distance",
    "side",
    "n_humans",
    "scenario_params",
    "termination",
    "success",
    "steps",
    "max_steps",
    "cpu_s",
)
#: Metrics a compact export keeps (``metric.<name>`` columns).
COMPACT_METRICS: tuple[str, ...] = (
    "sr",
    "asr",
    "ssr",
    "tvr",
    "tin_tperson",
    "tin_private",
    "path_length",
    "avg_velocity",
    "avg_acceleration",
    "jerk",
    "plan_time_mean_ms",
    "collisions",
    "losses",
)
_INT_COLUMNS = ("seed", "n_humans", "success", "steps", "max_steps")
_FLOAT_COLUMNS = ("distance", "cpu_s")
_FOLLOW_KEYS = ("follow", "distance", "side")


def _csv_text(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, dict):
        return json.dumps(v, sort_keys=True, separators=(",", ":"))
    return str(v)


def _compact_header() -> list[str]:
    return [*COMPACT_COLUMNS, *(f"metric.{m}" for m in COMPACT_METRICS)]


#: Columns of a compact export that differ between two runs of one episode: measured times, and the
#: scene parameters (a row stored after a late parameter existed records it at its default).
_RUN_DEPENDENT = ("cpu_s", "metric.plan_time_mean_ms", "scenario_params")
#: Positions of the cells of a compact line that two runs of one episode must share.
_OUTCOME_CELLS = tuple(i for i, c in enumerate(_compact_header()) if c not in _RUN_DEPENDENT)


def _compact_records(rows: Iterable[dict[str, Any]]) -> Iterator[list[str]]:
    """Each row of a store as the cells of its compact export line."""
    for r in rows:
        compat = r.get("compat") or "followbench"
        cells = [_csv_text(compat if c == "compat" else r.get(c)) for c in COMPACT_COLUMNS]
        metrics = r.get("metrics") or {}
        for m in COMPACT_METRICS:
            v = metrics.get(m)
            cells.append(_csv_text(float(v)) if isinstance(v, (int, float)) and not isinstance(v, bool) else "")
        yield cells


def _write_compact(records: Iterable[Sequence[str]], out_path: str | Path) -> None:
    """The header and ``records`` as CSV, gzip when the name ends in ``.gz`` (no timestamp in the
    gzip header), written to a temporary file and renamed (so an input may be the output)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(_compact_header())
    w.writerows(records)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    data = buf.getvalue().encode("utf-8")
    tmp = out.with_name(f".{out.name}.tmp")
    if out.name.endswith(".gz"):
        with open(tmp, "wb") as fh, gzip.GzipFile(filename="", mode="wb", fileobj=fh, mtime=0) as gz:
            gz.write(data)
    else:
        tmp.write_bytes(data)
    tmp.replace(out)


def export_compact(store_path: str | Path, out_path: str | Path) -> int:
    """Write the rows of a store as a compact CSV (gzip when ``out_path`` ends in ``.gz``,
    written reproducibly: no timestamp in the gzip header); returns the number of rows."""
    with ResultStore(store_path, create=False, readonly=True) as store:
        rows = store.rows()
    _write_compact(_compact_records(rows), out_path)
    return len(rows)


def _compact_csv_records(path: Path) -> list[list[str]]:
    """The records of a compact export, checked to have this version's columns in order."""
    try:
        raw = path.read_bytes()
        text = (gzip.decompress(raw) if path.name.endswith(".gz") else raw).decode("utf-8")
    except (OSError, EOFError, gzip.BadGzipFile, UnicodeDecodeError) as exc:
        raise FollowbenchError(f"{path}: cannot read ({exc})") from None
    reader = csv.reader(io.StringIO(text))
    head = next(reader, None)
    want = _compact_header()
    if head != want:
        got = head or []
        diff = [f"no column(s) {', '.join(c for c in want if c not in got)}"] if set(want) - set(got) else []
        diff += [f"other column(s) {', '.join(c for c in got if c not in want)}"] if set(got) - set(want) else []
        raise FollowbenchError(
            f"{path}: not a compact export of this version ({'; '.join(diff) or 'columns in another order'}); "
            "export its store again (fb export STORE --compact)"
        )
    records = list(reader)
    if any(len(r) != len(head) for r in records):
        raise FollowbenchError(f"{path}: a line has the wrong number of cells")
    return records


_T = TypeVar("_T")


def _each_input(
    paths: Sequence[str | Path],
    read_csv: Callable[[Path], list[_T]],
    from_store: Callable[[list[dict[str, Any]]], list[_T]],
) -> Iterator[tuple[str, list[_T]]]:
    """Each input (a results store, or a ``.csv`` / ``.csv.gz`` export) and what it holds, read by
    ``read_csv`` or from the store's rows by ``from_store``; one-line errors for none or a missing file."""
    if not paths:
        raise FollowbenchError("no input: give one or more results stores or .csv(.gz) exports")
    for p in paths:
        path = Path(p)
        if not path.is_file():
            raise FollowbenchError(f"{p}: no such file")
        if path.name.endswith((".csv", ".csv.gz")):
            yield str(p), read_csv(path)
        else:
            with ResultStore(path, create=False, readonly=True) as store:
                rows = store.rows()
            yield str(p), from_store(rows)


def merge_compact(inputs: Sequence[str | Path], out_path: str | Path) -> int:
    """One compact export of several inputs (results stores and/or compact exports, e.g. the
    shards ``--seeds 0:8`` and ``--seeds 8:20`` of one sweep, run into separate stores): every
    episode once, ordered by key as a store's own export is, so the shards' merge has the bytes
    of the export of one store that ran them all. An episode in two inputs is written as the
    first input holding it has it (as :func:`load_inputs` reads it); its outcome (termination,
    steps, every metric but the timing ones) must be the same in both, else the error names the
    key, the inputs and what differs. Returns the number of rows."""
    header = _compact_header()
    by_key: dict[str, tuple[list[str], str]] = {}
    for p, records in _each_input(inputs, _compact_csv_records, lambda rows: list(_compact_records(rows))):
        for rec in records:
            held = by_key.setdefault(rec[0], (rec, str(p)))
            if held[0] is not rec:
                bad = [c for c in _OUTCOME_CELLS if held[0][c] != rec[c]]
                if bad:
                    names = ", ".join(header[c] for c in bad)
                    raise FollowbenchError(
                        f"episode {rec[0]} has another outcome in {p} than in {held[1]} ({names}); "
                        "the planner or scene changed without changing the key: keep one of them"
                    )
    _write_compact((by_key[k][0] for k in sorted(by_key)), out_path)
    return len(by_key)


def _read_csv(path: Path) -> list[dict[str, Any]]:
    try:
        if path.name.endswith(".gz"):
            text = gzip.decompress(path.read_bytes()).decode("utf-8")
        else:
            text = path.read_text(encoding="utf-8")
    except (OSError, EOFError, gzip.BadGzipFile, UnicodeDecodeError) as exc:
        raise FollowbenchError(f"{path}: cannot read ({exc})") from None
    reader = csv.DictReader(io.StringIO(text))
    need = {"key", "planner", "scenario", "seed", "profile"}
    if reader.fieldnames is None or not need <= set(reader.fieldnames):
        missing = sorted(need - set(reader.fieldnames or ()))
        raise FollowbenchError(f"{path}: not a followbench export (no column(s) {', '.join(missing)})")
    out = []
    for i, rec in enumerate(reader):
        row: dict[str, Any] = {}
        metrics: dict[str, Any] = {}
        try:
            for k, v in rec.items():
                if k is None:
                    continue
                if k.startswith("metric."):
                    metrics[k[7:]] = float(v) if v not in ("", None) else None
                elif k in _INT_COLUMNS:
                    row[k] = int(v) if v not in ("", None) else None
                elif k in _FLOAT_COLUMNS:
                    row[k] = float(v) if v not in ("", None) else None
                elif k in ("scenario_params", "planner_params"):
                    row[k] = json.loads(v) if v else {}
                else:
                    row[k] = v if v != "" else None
        except ValueError as exc:
            raise FollowbenchError(f"{path}: line {i + 2}: bad value ({exc})") from None
        row["metrics"] = metrics
        out.append(row)
    return out


def load_inputs(paths: Sequence[str | Path]) -> list[dict[str, Any]]:
    """Rows of every input (a results store, or a ``.csv`` / ``.csv.gz`` export), each key once
    (the first input holding it wins), ``compat`` filled in (``followbench`` for older rows)."""
    rows: list[dict[str, Any]] = []
    seen: set[str] = set()
    for p, got in _each_input(paths, _read_csv, lambda rows: rows):
        path = Path(p)
        for r in got:
            if r["key"] in seen:
                continue
            seen.add(r["key"])
            r["compat"] = r.get("compat") or "followbench"
            r["source"] = path.name
            rows.append(r)
    return rows


@functools.cache
def family_of(scenario: str) -> str | None:
    """The family (``trajectory``, ``crowd``, ``layout``, ``extra``) a registered scenario declares
    (``ScenarioBase.family``); ``None`` for a scene that is not installed or does not load."""
    from followbench.plugins import get_registry

    try:
        return getattr(get_registry().load("scenario", base_scenario(scenario)), "family", None)
    except Exception:  # noqa: BLE001 - an uninstalled or broken plugin has no family here
        return None


def base_scenario(name: str) -> str:
    """``corridor-v1`` -> ``corridor``."""
    return re.sub(r"-v\d+$", "", str(name))


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return abs(float(a) - float(b)) < 1e-9
    return bool(a == b)


@functools.lru_cache(maxsize=256)
def _late_scenario_defaults(scenario: str) -> tuple[tuple[str, Any], ...]:
    """The parameters of the installed scenario ``scenario`` declared ``keyed_at_default=False``
    (added after episodes of it were stored, :class:`followbench.params.ParamSpec`), with their
    defaults; none for a scenario that is not installed."""
    from followbench.plugins import get_registry

    try:
        cls = get_registry().load("scenario", scenario)
    except FollowbenchError:
        return ()
    return tuple((s.name, s.default) for s in (getattr(cls, "params_spec", ()) or ()) if not s.keyed_at_default)


def scene_params(row: dict[str, Any]) -> dict[str, Any]:
    """A row's scene parameters less the following ones (follow, distance, side) and, as in the
    episode key, less those declared ``keyed_at_default=False`` that hold their default: the rows
    stored before such a parameter existed do not record it, and a planner run again later does."""
    late = dict(_late_scenario_defaults(str(row["scenario"])))
    return {
        k: v
        for k, v in (row.get("scenario_params") or {}).items()
        if k not in _FOLLOW_KEYS and not (k in late and _same(v, late[k]))
    }


def identity(row: dict[str, Any], drop: Iterable[str] = ()) -> tuple[Any, ...]:
    """What makes two rows the same episode (for pairing planners, or back with side):
    planner, scene, scene parameters (:func:`scene_params`), seed, following mode, distance and
    side, less the fields in ``drop`` (``follow`` drops ``side`` too)."""
    drop = set(drop)
    if "follow" in drop:
        drop.add("side")
    params = scene_params(row)
    fields = {
        "planner": row["planner"],
        "scenario": base_scenario(row["scenario"]),
        "params": json.dumps(params, sort_keys=True, default=str),
        "seed": row["seed"],
        "follow": row.get("follow"),
        "distance": None if row.get("distance") is None else round(float(row["distance"]), 6),
        "side": row.get("side") if row.get("follow") != "back" else None,
    }
    return tuple(v for k, v in fields.items() if k not in drop)


@dataclass(frozen=True, slots=True)
class Member:
    """A row of a suite: which entry it matched, and where on that entry's varied axis:
    ``var`` (the grid key, or ``distance`` for an entry with several following distances),
    its value ``x`` and ``level`` (1-based position among the axis' values, in the suite's order)."""

    row: dict[str, Any]
    entry: int
    var: str | None
    x: float | None
    level: int | None
    #: The suite cell (entry, parameter combination, following configuration) the row belongs to.
    cell: tuple[Any, ...] = ()
    #: Every cell of the suite the row belongs to, ``cell`` first: a pooled suite (``paper-table5``) repeats
    #: the fixed conditions (back / side at 1.5 m) in two or three of its dimensions, and one episode fills
    #: the cell in each (the row itself counts once: ``entry``, ``var``, ``x`` and ``level`` are the first's).
    cells: tuple[tuple[Any, ...], ...] = ()


def members(suite: Any, rows: Iterable[dict[str, Any]]) -> list[Member]:
    """The rows that are episodes of ``suite`` (scene, parameters, following configuration and
    seed all match one of its entries; any scene version), in input order."""
    by_base: dict[str, list[tuple[int, Any]]] = {}
    for i, e in enumerate(suite.scenarios):
        by_base.setdefault(base_scenario(e.scenario), []).append((i, e))
    out: list[Member] = []
    for r in rows:
        cands = by_base.get(base_scenario(r["scenario"]))
        if not cands:
            continue
        found = list(_matches(suite, cands, r))
        if found:
            out.append(replace(found[0], cells=tuple(m.cell for m in found)))
    return out


def _matches(suite: Any, cands: list[tuple[int, Any]], r: dict[str, Any]) -> Iterator[Member]:
    """The row as a member of each entry of ``cands`` it matches, in entry order."""
    params = r.get("scenario_params") or {}
    for i, e in cands:
        seeds = e.seeds if e.seeds is not None else suite.seeds
        if r["seed"] not in seeds:
            continue
        follows = e.follow if e.follow is not None else suite.follow
        fol = next(
            (
                f
                for f in follows
                if f.mode == r.get("follow")
                and r.get("distance") is not None
                and _same(f.distance_m, r["distance"])
                and (f.mode == "back" or f.side == r.get("side"))
            ),
            None,
        )
        if fol is None:
            continue
        if not all(k in params and _same(params[k], v) for k, v in e.params):
            continue
        grid_hit = True
        var = x = level = None
        for k, values in e.grid:
            pos = next((j for j, v in enumerate(values) if k in params and _same(params[k], v)), None)
            if pos is None:
                grid_hit = False
                break
            if len(e.grid) == 1:
                var, x, level = k, float(values[pos]), pos + 1
        if not grid_hit:
            continue
        dists = sorted({f.distance_m for f in follows})
        if var is None and len(dists) > 1:
            var, x, level = "distance", float(r["distance"]), dists.index(fol.distance_m) + 1
        combo = tuple(sorted((k, params[k]) for k, _ in e.grid))
        yield Member(r, i, var, x, level, _cell_key(i, combo, fol))


def _cell_key(entry: int, combo: tuple[tuple[str, Any], ...], f: Any) -> tuple[Any, ...]:
    vals = tuple((k, round(float(v), 6) if isinstance(v, (int, float)) else v) for k, v in combo)
    return (entry, vals, f.mode, round(float(f.distance_m), 6), f.side if f.mode != "back" else None)


def suite_cells(suite: Any) -> dict[tuple[Any, ...], dict[str, Any]]:
    """Every cell of a suite (entry x grid combination x following configuration) -> its fields
    (``scenario``, ``follow``, ``distance``, ``humans`` when set, ``level``, ``x``)."""
    out: dict[tuple[Any, ...], dict[str, Any]] = {}
    for i, e in enumerate(suite.scenarios):
        follows = e.follow if e.follow is not None else suite.follow
        dists = sorted({f.distance_m for f in follows})
        for combo in e.combinations():
            d = dict(combo)
            gk = tuple(sorted((k, d[k]) for k, _ in e.grid))
            var = x = level = None
            if len(e.grid) == 1:
                k, values = e.grid[0]
                var, x, level = k, float(d[k]), list(values).index(d[k]) + 1
            for f in follows:
                lv, xx = level, x
                if var is None and len(dists) > 1:
                    lv, xx = dists.index(f.distance_m) + 1, float(f.distance_m)
                out[_cell_key(i, gk, f)] = {
                    "scenario": base_scenario(e.scenario),
                    "family": family_of(e.scenario),
                    "follow": f.mode,
                    "distance": f.distance_m,
                    "humans": d.get("humans"),
                    "level": lv,
                    "x": xx,
                }
    return out


def iter_values(rows: Iterable[dict[str, Any]], metric: str) -> Iterator[float | None]:
    """The metric of each row as a float (``None`` when missing or not finite)."""
    for r in rows:
        v = (r.get("metrics") or {}).get(metric)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            yield None
        else:
            yield float(v)
