"""Regenerate the tab:ciStats table of docs/fidelity.md (our defaults and ``--compat released``).

The paper's Table "ciStats" scenes (back following at 1.5 m, 100 trials each): Perpendicular
Crossing with 20 humans and Cluttered Space with 20 obstacles and 30 humans (the bundled suite
``cistats``). This runs, into one results store (resumable: rerun to continue)::

    fb bench cistats --planners sfm,dwa,dwa-traj --workers 2 --store STORE
    fb bench cistats --planners sfm,dwa,dwa-traj --workers 2 --store STORE --compat released

and prints the table (mean, 95 % percentile-bootstrap CI of the mean, and the failure breakdown)
as Markdown; ``--update`` replaces the table between the ``cistats`` markers of docs/fidelity.md.
The default rows use the ``paper`` profile, the released rows the release's ``followbench-v1``;
``--also-paper`` adds the released runs evaluated with the ``paper`` profile (a third sweep, since a
row's profile is part of its key).

    python docs/fidelity.py --store cistats.sqlite --workers 2 [--update] [--seeds 100]

``fb report STORE --out report/`` (and ``--profile followbench-v1`` for the released rows) makes the
full report of the same store.

    python docs/fidelity.py --nmin [--seeds 30]

prints the N_min measurements of docs/fidelity.md ("Protocol lengths"): Perpendicular Crossing
without humans (with and without the 1.0 m/s^2 acceleration limit), with 20 humans that walk their
routes back (default) or stop, and the humans' route lengths.

    python docs/fidelity.py --ab dwa perpendicular 20 [key=value ...]

runs one planner configuration (``scenario.key=value`` for the scene's parameters) on the first N
seeds of a tab:ciStats scene (``perpendicular`` or ``cluttered``, back 1.5 m, profile ``paper``) and
prints SR, ASR, SSR, TVR, TinTPerson, jerk, the mean executed speed (over the episode, and while the
target is not visible) and the first contacts by kind: the planner comparisons of docs/fidelity.md
("The reactive planners' failure modes").
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import zlib
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from followbench.bench.store import ResultStore
from followbench.metrics.aggregate import summarize

PLANNERS = ("sfm", "dwa", "dwa-traj")
SCENES = (
    ("perpendicular-v1", "Perpendicular Crossing, 20 humans"),
    ("cluttered-v1", "Cluttered Space, 20 obst., 30 humans"),
)
METRICS = (("sr", "SR %"), ("asr", "ASR %"), ("ssr", "SSR %"), ("tin_tperson", "TinTPerson %"), ("jerk", "Jerk m/s³"))
BEGIN, END = "<!-- cistats:begin -->", "<!-- cistats:end -->"
#: The paper's MPC rows of tab:ciStats (SR %, TinTPerson % mean +- std, Jerk m/s^3 mean +- std).
PAPER_ROWS = {
    "perpendicular-v1": (
        ("MPC", "47.0", "41.2 ± 34.9", "23.96 ± 11.03"),
        ("MPC w/ Traj.", "52.0", "45.7 ± 37.4", "28.96 ± 14.62"),
        ("MPC w/ DS.", "51.0", "44.1 ± 34.8", "23.66 ± 11.71"),
    ),
    "cluttered-v1": (
        ("MPC", "44.0", "36.0 ± 23.8", "19.63 ± 6.51"),
        ("MPC w/ Traj.", "52.0", "49.6 ± 31.1", "25.39 ± 10.49"),
        ("MPC w/ DS.", "45.0", "36.0 ± 24.1", "19.94 ± 7.16"),
    ),
}


def run_bench(store: str, workers: int, seeds: int | None, compat: str, profile: str | None) -> None:
    cmd = [sys.executable, "-m", "followbench.cli.main", "bench", "cistats", "--planners", ",".join(PLANNERS)]
    cmd += ["--workers", str(workers), "--store", store, "--compat", compat, "--json"]
    if seeds is not None:
        cmd += ["--seeds", str(seeds)]
    if profile is not None:
        cmd += ["--profile", profile]
    print(" ".join(cmd[1:]), file=sys.stderr, flush=True)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    print(json.dumps(json.loads(out)), file=sys.stderr)


def _cell(values: list[float], label: str, digits: int) -> str:
    rng = np.random.default_rng(zlib.crc32(label.encode()))
    s = summarize(values, rng, n_boot=2000, level=0.95)
    if s.mean is None:
        return "n/a"
    if s.ci_low is None:
        return f"{s.mean:.{digits}f}"
    return f"{s.mean:.{digits}f} [{s.ci_low:.{digits}f}, {s.ci_high:.{digits}f}]"


def _failures(rows: list[dict[str, Any]]) -> str:
    """How the unsuccessful episodes failed: first contact by kind, else a failed search."""
    c: dict[str, int] = defaultdict(int)
    for r in rows:
        m = r["metrics"]
        if r.get("success"):
            continue
        if r["termination"] == "collision":
            hits = [k for k in ("obstacle", "human", "target") if (m.get(f"collisions_{k}") or 0) > 0]
            c[f"coll. {hits[0] if hits else 'obstacle'}"] += 1
        elif m.get("ssr") == 0.0:
            c["search"] += 1
        else:
            c[str(r["termination"])] += 1
    order = ("coll. obstacle", "coll. human", "coll. target", "search")
    keys = [k for k in order if c.get(k)] + sorted(k for k in c if k not in order)
    return ", ".join(f"{c[k]} {k}" for k in keys) or "none"


def table(store: str) -> str:
    with ResultStore(store, create=False) as st:
        rows = st.rows()
    groups: dict[tuple[str, str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["scenario"], r["planner"], r.get("compat") or "followbench", r["profile"])].append(r)
    head = ["scene", "planner", "mode (profile)", "n", *(lab for _, lab in METRICS), "N_min", "failures"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for scene, title in SCENES:
        for planner in PLANNERS:
            for compat, profile in (("followbench", "paper"), ("released", "followbench-v1"), ("released", "paper")):
                rs = groups.get((scene, planner, compat, profile))
                if not rs:
                    continue
                cells = []
                for m, _ in METRICS:
                    vals = [float(r["metrics"][m]) for r in rs if isinstance(r["metrics"].get(m), (int, float))]
                    cells.append(_cell(vals, f"{scene}|{planner}|{compat}|{profile}|{m}", 2 if m == "jerk" else 1))
                nmin = [int(r["max_steps"]) // 2 for r in rs if r.get("max_steps")]
                if not nmin:
                    nm = "?"
                elif min(nmin) == max(nmin):
                    nm = f"{nmin[0]}"
                else:
                    nm = f"{int(np.median(nmin))} ({min(nmin)}-{max(nmin)})"
                mode = "defaults" if compat == "followbench" else "--compat released"
                lines.append(
                    "| "
                    + " | ".join([title, planner, f"{mode} ({profile})", str(len(rs)), *cells, nm, _failures(rs)])
                    + " |"
                )
        for name, sr, tint, jerk in PAPER_ROWS[scene]:
            lines.append(
                f"| {title} | paper: {name} | (released code) | 100 | {sr} | | | {tint} (± std) | {jerk} (± std) | | |"
            )
    return "\n".join(lines) + "\n"


def nmin_study(seeds: int) -> None:
    from dataclasses import replace

    from followbench.nmin import simulate_n_min
    from followbench.runner import make_world

    def stat(xs: list[float]) -> str:
        a = np.asarray(xs, float)
        return (
            f"median {np.median(a):.0f}, p75 {np.percentile(a, 75):.0f}, range {a.min():.0f}-{a.max():.0f} (n={a.size})"
        )

    def unlimited(w: Any) -> Any:
        return replace(
            w,
            target=replace(w.target, a_max_mps2=1e6),
            humans=tuple(replace(h, a_max_mps2=1e6) for h in w.humans),
        )

    w0 = make_world("perpendicular", {"humans": 0}, 0).obj
    print(f"route floor: 18 m at 1.5 m/s = {18 / 1.5 / 0.1:.0f} steps")
    print(f"no humans: {simulate_n_min(w0, 0)} steps; accelerations unlimited: {simulate_n_min(unlimited(w0), 0)}")
    for label, params, mod in (
        ("20 humans, after_last=reverse", {"humans": 20}, None),
        ("20 humans, after_last=stop", {"humans": 20, "after_last": "stop"}, None),
        ("20 humans, accelerations unlimited", {"humans": 20}, unlimited),
    ):
        ns = []
        for seed in range(seeds):
            w = make_world("perpendicular", params, seed).obj
            ns.append(simulate_n_min(mod(w) if mod else w, seed, limit_steps=3000))
        print(f"{label}: {stat(ns)}")
    lengths = [
        float(np.hypot(h.waypoints[-1][0] - h.start[0], h.waypoints[-1][1] - h.start[1]))
        for seed in range(seeds)
        for h in make_world("perpendicular", {"humans": 20}, seed).obj.humans
    ]
    print(f"human route lengths, m: {stat(lengths)}")


def ab_study(planner: str, scene: str, n_seeds: int, assignments: list[str]) -> None:
    from followbench.metrics import compute_metrics
    from followbench.params import parse_assignments
    from followbench.runner import make_planner, make_world, run_episode

    given = parse_assignments(assignments)
    params = {k: v for k, v in given.items() if not k.startswith("scenario.")}
    sp: dict[str, Any] = {"humans": 20} if scene == "perpendicular" else {"obstacles": 20, "humans": 30}
    sp.update({k[len("scenario.") :]: v for k, v in given.items() if k.startswith("scenario.")})
    rows = []
    for seed in range(n_seeds):
        log = run_episode(make_planner(planner, params).obj, make_world(scene, sp, seed).obj, seed)
        m = compute_metrics(log, "paper")
        v, vis = log.robot_vel[1:, 0], np.asarray(log.target_visible[1:], bool)
        hits = m["collisions"].detail["hits"]
        row = {k: m[k].value for k in ("sr", "asr", "ssr", "tvr", "tin_tperson", "jerk")}
        row.update(v=float(v.mean()), v_search=float(v[~vis].mean()) if (~vis).any() else None)
        row["hit"] = hits[0]["kind"] if hits else None
        rows.append(row)

    def mean(k: str) -> str:
        xs = [r[k] for r in rows if r[k] is not None]
        return f"{np.mean(xs):.1f}" if xs else "n/a"

    hit = {k: sum(r["hit"] == k for r in rows) for k in ("obstacle", "human", "target")}
    cells = " ".join(f"{k} {mean(k)}" for k in ("sr", "asr", "ssr", "tvr", "tin_tperson", "jerk"))
    print(f"{planner} {scene} {given or '(defaults)'} seeds 0-{n_seeds - 1}: {cells} speed {mean('v')} m/s")
    print(f"  speed while searching {mean('v_search')} m/s; first contacts {hit}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", default="cistats.sqlite")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=None, help="only the first N seeds (default: the suite's 100)")
    ap.add_argument("--no-run", action="store_true", help="only print the table of what the store holds")
    ap.add_argument("--also-paper", action="store_true", help="also evaluate the released runs with the paper profile")
    ap.add_argument("--update", action="store_true", help="write the table into docs/fidelity.md")
    ap.add_argument("--nmin", action="store_true", help="print the N_min measurements instead")
    ap.add_argument("--ab", nargs="+", metavar="ARG", help="PLANNER SCENE SEEDS [key=value ...]: one configuration")
    a = ap.parse_args()
    if a.nmin:
        nmin_study(a.seeds or 30)
        return
    if a.ab:
        if len(a.ab) < 3:
            ap.error("--ab needs PLANNER SCENE SEEDS [key=value ...]")
        ab_study(a.ab[0], a.ab[1], int(a.ab[2]), a.ab[3:])
        return
    if not a.no_run:
        run_bench(a.store, a.workers, a.seeds, "followbench", None)
        run_bench(a.store, a.workers, a.seeds, "released", None)
        if a.also_paper:
            run_bench(a.store, a.workers, a.seeds, "released", "paper")
    text = table(a.store)
    print(text)
    if a.update:
        doc = Path(__file__).with_name("fidelity.md")
        s = doc.read_text(encoding="utf-8")
        i, j = s.index(BEGIN) + len(BEGIN), s.index(END)
        doc.write_text(s[:i] + "\n" + text + s[j:], encoding="utf-8")
        print(f"updated {doc}", file=sys.stderr)


if __name__ == "__main__":
    main()
