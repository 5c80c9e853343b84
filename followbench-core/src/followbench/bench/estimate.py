"""Time estimates of a sweep from measured episode costs (``fb bench --dry-run``).

An episode's cost is the mean ``cpu_s`` (the worker's CPU time, robust to a loaded machine) of
finished episodes of the same planner and compat mode, looked up from the most specific
measurement there is:

1. the target store's own rows (the sweep being resumed): same scene and human number, then same
   scene;
2. the committed table ``episode_costs.csv`` beside this module (measured on the 2-core
   development machine; regenerate it with ``python benchmarks/episode_costs.py STORE...``): same
   scene and human number, then same scene, then same scenario family;
3. otherwise nothing: a planner without a measurement gets no estimate (never a guess).

Wall time = CPU time / workers: the process pool scales linearly to 2 workers on the development
machine (docs/sweeps.md, "Performance"), and a loaded machine stretches wall time, not CPU time.
"""

from __future__ import annotations

import csv
import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from followbench.bench.inputs import base_scenario

__all__ = ["COSTS_FILE", "CostTable", "PlannerEstimate", "SweepEstimate", "estimate_sweep", "measure_costs"]

COSTS_FILE = Path(__file__).with_name("episode_costs.csv")
COST_COLUMNS = ("planner", "compat", "scenario", "family", "humans", "episodes", "cpu_s_mean", "source")
_NOT_FINISHED = ("error", "scenario_error")


def _humans(params: dict[str, Any]) -> int | None:
    h = params.get("humans")
    return int(h) if isinstance(h, (int, float)) and not isinstance(h, bool) else None


def measure_costs(rows: Iterable[dict[str, Any]], source: str = "") -> list[dict[str, Any]]:
    """Mean ``cpu_s`` per (planner, compat, scene, family, humans) of finished rows."""
    acc: dict[tuple[Any, ...], list[float]] = defaultdict(list)
    for r in rows:
        cpu = r.get("cpu_s")
        if cpu is None or r.get("termination") in _NOT_FINISHED or not math.isfinite(float(cpu)):
            continue
        key = (
            r["planner"],
            r.get("compat") or "followbench",
            base_scenario(r["scenario"]),
            r.get("family") or "",
            _humans(r.get("scenario_params") or {}),
        )
        acc[key].append(float(cpu))
    return [
        {
            "planner": k[0],
            "compat": k[1],
            "scenario": k[2],
            "family": k[3],
            "humans": k[4],
            "episodes": len(v),
            "cpu_s_mean": sum(v) / len(v),
            "source": source,
        }
        for k, v in sorted(acc.items(), key=lambda kv: tuple(str(x) for x in kv[0]))
    ]


class CostTable:
    """Measured costs, looked up from the most to the least specific key."""

    def __init__(self, records: Iterable[dict[str, Any]], origin: str) -> None:
        self.origin = origin
        sums: dict[tuple[Any, ...], list[float]] = defaultdict(lambda: [0.0, 0.0])
        for rec in records:
            n = float(rec["episodes"])
            total = float(rec["cpu_s_mean"]) * n
            p, c, s, f, h = rec["planner"], rec["compat"], rec["scenario"], rec.get("family") or "", rec.get("humans")
            for key in (("sh", p, c, s, h), ("s", p, c, s), ("f", p, c, f)):
                sums[key][0] += total
                sums[key][1] += n
        self.mean = {k: v[0] / v[1] for k, v in sums.items() if v[1] > 0}

    @classmethod
    def load(cls, path: str | Path = COSTS_FILE) -> CostTable:
        p = Path(path)
        if not p.is_file():
            return cls([], str(p))
        with open(p, newline="", encoding="utf-8") as fh:
            recs = [
                {**r, "humans": int(r["humans"]) if r.get("humans") else None}
                for r in csv.DictReader(line for line in fh if not line.startswith("#"))
            ]
        return cls(recs, p.name)

    def lookup(
        self, planner: str, compat: str, scenario: str, family: str, humans: int | None
    ) -> tuple[float, str] | None:
        for key, how in (
            (("sh", planner, compat, scenario, humans), "scene and humans"),
            (("s", planner, compat, scenario), "scene"),
            (("f", planner, compat, family), "family"),
        ):
            if key in self.mean:
                return self.mean[key], how
        return None


@dataclass(slots=True)
class PlannerEstimate:
    """One planner's share of a sweep: ``cpu_s`` over the ``estimated`` of its ``to_run`` episodes."""

    planner: str
    to_run: int = 0
    estimated: int = 0
    cpu_s: float = 0.0
    sources: Counter[str] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, Any]:
        return {
            "planner": self.planner,
            "to_run": self.to_run,
            "estimated": self.estimated,
            "cpu_s": round(self.cpu_s, 1) if self.estimated else None,
            "sources": dict(sorted(self.sources.items())),
        }


@dataclass(slots=True)
class SweepEstimate:
    planners: list[PlannerEstimate]
    workers: int

    @property
    def cpu_s(self) -> float:
        return sum(p.cpu_s for p in self.planners)

    @property
    def complete(self) -> bool:
        return all(p.estimated == p.to_run for p in self.planners)

    @property
    def wall_s(self) -> float:
        return self.cpu_s / max(1, self.workers)

    def as_dict(self) -> dict[str, Any]:
        return {
            "cpu_s": round(self.cpu_s, 1),
            "wall_s": round(self.wall_s, 1),
            "workers": self.workers,
            "complete": self.complete,
            "planners": [p.as_dict() for p in self.planners],
        }


def estimate_sweep(
    jobs: Sequence[Any], store_rows: Iterable[dict[str, Any]], workers: int, table: CostTable | None = None
) -> SweepEstimate:
    """Estimate the CPU and wall time of ``jobs`` (those not yet stored) on ``workers`` workers."""
    store = CostTable(measure_costs(store_rows), "store")
    table = table if table is not None else CostTable.load()
    per: dict[str, PlannerEstimate] = {}
    for j in jobs:
        pe = per.setdefault(j.planner, PlannerEstimate(j.planner))
        pe.to_run += 1
        params = dict(j.scenario_params)
        args = (j.planner, j.compat, base_scenario(j.scenario), j.family or "", _humans(params))
        hit = store.lookup(*args)
        where = "store"
        if hit is None or hit[1] == "family":  # the store's family mean is cruder than the table's scene
            t = table.lookup(*args)
            if t is not None:
                hit, where = t, f"table ({table.origin})"
        if hit is None:
            pe.sources["no measurement"] += 1
            continue
        pe.estimated += 1
        pe.cpu_s += hit[0]
        pe.sources[f"{where}: {hit[1]}"] += 1
    return SweepEstimate(list(per.values()), workers)


def fmt_duration(s: float) -> str:
    """``1.8 h``, ``12 min``, ``40 s``."""
    if s >= 5400:
        return f"{s / 3600:.1f} h"
    if s >= 90:
        return f"{s / 60:.0f} min"
    return f"{s:.0f} s"


def write_costs(records: Sequence[dict[str, Any]], path: str | Path, header: Sequence[str] = ()) -> None:
    """Write cost records (:func:`measure_costs`) as the committed CSV, ``header`` lines as ``#`` comments."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        for line in header:
            fh.write(f"# {line}\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COST_COLUMNS)
        for r in records:
            w.writerow(
                [
                    r["planner"],
                    r["compat"],
                    r["scenario"],
                    r["family"],
                    "" if r["humans"] is None else r["humans"],
                    r["episodes"],
                    f"{r['cpu_s_mean']:.3f}",
                    r["source"],
                ]
            )
