"""Class 9: two ``fb bench`` processes on one store share the work (claimed rows) instead
of both running everything; each returns when the whole sweep is stored."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from .conftest import fb_env

SUITE = "name: shared\nseeds: 16\nplanners: [mb-slow]\nfollow: [{mode: back}]\nscenarios: [mb-walk]\n"
TOTAL = 16


def test_two_drivers_split_one_sweep(tmp_path: Path) -> None:
    suite = tmp_path / "s.yaml"
    suite.write_text(SUITE)
    store = tmp_path / "r.sqlite"
    args = [sys.executable, "-m", "followbench.cli.main", "bench", str(suite), "--store", str(store)]
    args += ["--executor", "inline", "--json"]
    procs = [
        subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=fb_env())
        for _ in range(2)
    ]
    t0 = time.monotonic()
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err
    summaries = [json.loads(out) for out, _ in outs]
    done = [s["done"] for s in summaries]
    assert sum(done) == TOTAL, summaries  # no episode ran twice (each would count in its driver's "done")
    assert all(s["remaining"] == 0 for s in summaries)  # each waited for the other's share
    with sqlite3.connect(store) as c:
        assert c.execute("SELECT COUNT(*) FROM episodes").fetchone()[0] == TOTAL
        assert c.execute("SELECT COUNT(*) FROM claims").fetchone()[0] == 0  # released
        workers = {w for (w,) in c.execute("SELECT DISTINCT worker FROM episodes")}
    assert len(workers) == 2 and min(done) > 0, (done, time.monotonic() - t0)  # both did part of it
