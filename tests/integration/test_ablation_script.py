"""benchmarks/ablation.py end to end: a baseline from ``fb bench``, a variant run into its own store,
every episode paired with the baseline's (the measurements of docs/results-why.md are made with it)."""

from __future__ import annotations

import importlib.util
import json
import sqlite3
from pathlib import Path
from types import ModuleType

import pytest
from click.testing import CliRunner

from followbench.cli.main import cli

ROOT = Path(__file__).resolve().parents[2]

SUITE = """
name: tiny
seeds: 2
follow:
  - {mode: back, distance: 1.5}
scenarios:
  - {scenario: perpendicular, params: {humans: 5}}
"""


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("ablation", ROOT / "benchmarks" / "ablation.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_variant_is_run_and_paired_with_the_baseline(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    suite = tmp_path / "tiny.yaml"
    suite.write_text(SUITE, encoding="utf-8")
    base = tmp_path / "base.sqlite"
    r = CliRunner().invoke(cli, ["bench", str(suite), "--planners", "sfm,dwa", "--workers", "1", "--store", str(base)])
    assert r.exit_code == 0, r.output
    ablation = _script()
    var = tmp_path / "var.sqlite"
    args = [str(suite), "--planner", "sfm", "--set", "goal_variant=released", "--baseline", str(base)]
    assert ablation.main([*args, "--store", str(var), "--workers", "1", "--by", "seed"]) == 0
    out = capsys.readouterr().out
    assert "all (2 pairs)" in out and "0 (1 pairs)" in out and "1 (1 pairs)" in out
    with sqlite3.connect(base) as b, sqlite3.connect(var) as v:
        base_keys = {k for (k,) in b.execute("SELECT key FROM episodes")}
        rows = v.execute("SELECT key, planner_params FROM episodes").fetchall()
    assert len(rows) == 2 and not {k for k, _ in rows} & base_keys
    assert all(json.loads(p)["goal_variant"] == "released" for _, p in rows)
    # a rerun resumes (nothing new to run) and pairs the same episodes; --others summarises the baseline
    # store's rows of another planner on the same episodes
    assert ablation.main([*args, "--store", str(var), "--no-run", "--others", "dwa"]) == 0
    out = capsys.readouterr().out
    assert "all (2 pairs)" in out and "dwa all (2 episodes) | sr " in out


def test_bad_input_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    suite = tmp_path / "tiny.yaml"
    suite.write_text(SUITE, encoding="utf-8")
    ablation = _script()
    common = [str(suite), "--planner", "sfm", "--baseline", str(tmp_path / "b.sqlite"), "--store", str(tmp_path / "v")]
    assert ablation.main([*common, "--set", "gaol_variant=released"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "gaol_variant" in err and err.count("\n") == 1
    assert ablation.main([*common, "--set", "goal_variant=released", "--where", "follow=front"]) == 2
    assert "keeps no job" in capsys.readouterr().err
    assert ablation.main([*common, "--set", "goal_variant"]) == 2
    assert "--set: expected KEY=VALUE, got 'goal_variant'" in capsys.readouterr().err
