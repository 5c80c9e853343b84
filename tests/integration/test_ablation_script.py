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


def _baseline(tmp_path: Path, planners: str, compat: str = "followbench") -> tuple[Path, Path]:
    """The tiny suite written out and ``fb bench`` run on it into a baseline store: (suite, store)."""
    suite = tmp_path / "tiny.yaml"
    suite.write_text(SUITE, encoding="utf-8")
    base = tmp_path / f"base-{compat}.sqlite"
    cmd = ["bench", str(suite), "--planners", planners, "--workers", "1", "--compat", compat, "--store", str(base)]
    r = CliRunner().invoke(cli, cmd)
    assert r.exit_code == 0, r.output
    return suite, base


def test_variant_is_run_and_paired_with_the_baseline(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    suite, base = _baseline(tmp_path, "sfm,dwa")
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


def test_an_ablation_on_top_of_an_earlier_variant(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--baseline-set: the first variant's store is the baseline of the second, whose jobs carry both
    parameters; the plain-defaults store pairs with nothing then (other keys)."""
    suite, base = _baseline(tmp_path, "sfm")
    ablation = _script()
    first, second = tmp_path / "first.sqlite", tmp_path / "second.sqlite"
    common = [str(suite), "--planner", "sfm", "--workers", "1"]
    variant = ["--set", "goal_variant=released", "--baseline", str(base), "--store", str(first)]
    assert ablation.main([*common, *variant]) == 0
    capsys.readouterr()
    on_top = [*common, "--baseline-set", "goal_variant=released", "--set", "avoid_target=false"]
    assert ablation.main([*on_top, "--baseline", str(first), "--store", str(second)]) == 0
    out = capsys.readouterr().out
    assert "{'baseline': {'goal_variant': 'released'}, 'avoid_target': 'false'}" in out and "all (2 pairs)" in out
    with sqlite3.connect(second) as v:
        stored = [json.loads(p) for (p,) in v.execute("SELECT planner_params FROM episodes")]
    assert len(stored) == 2 and all(p["goal_variant"] == "released" and p["avoid_target"] is False for p in stored)
    assert ablation.main([*on_top, "--baseline", str(base), "--store", str(second), "--no-run"]) == 0
    assert "all (0 pairs)" in capsys.readouterr().out


def test_scene_profile_and_simulator_variants(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A world variant: --scene sets a scenario parameter of every variant job (on top of the suite's),
    --profile its metric profile; a variant that is the baseline is refused before anything runs."""
    suite, base = _baseline(tmp_path, "sfm")
    ablation = _script()
    var = tmp_path / "var.sqlite"
    args = [str(suite), "--planner", "sfm", "--baseline", str(base), "--store", str(var), "--workers", "1"]
    assert ablation.main([*args, "--scene", "robot=released", "--profile", "followbench-v1"]) == 0
    out = capsys.readouterr().out
    assert "{'scene.robot': 'released', 'profile': 'followbench-v1'}" in out and "all (2 pairs)" in out
    with sqlite3.connect(var) as v:
        rows = v.execute("SELECT scenario_params, profile FROM episodes").fetchall()
    assert len(rows) == 2
    for params, profile in rows:
        got = json.loads(params)
        assert got["robot"] == "released" and got["humans"] == 5 and profile == "followbench-v1"
    assert ablation.main([*args, "--scene", "humans=5"]) == 2  # the suite's own value: the baseline
    assert "is the baseline" in capsys.readouterr().err
    assert ablation.main(args) == 2
    assert "no variant: give --set, --scene, --profile, --simulator or --planner-mode" in capsys.readouterr().err
    assert ablation.main([*args, "--scene", "robbot=released"]) == 2
    assert "robbot" in capsys.readouterr().err


def test_planner_mode_variants(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--planner-mode released: our world with every released value of the planner; with --compat released,
    --planner-mode followbench: the released world with the planner's own defaults (and --set wins)."""
    from followbench.plugins import get_registry
    from followbench.runner import planner_params_spec

    specs = [s for s in planner_params_spec(get_registry().get("planner", "sfm").load()) if s.has_released]
    assert len(specs) >= 2
    ablation = _script()
    for compat, mode, want in (("followbench", "released", "released"), ("released", "followbench", "default")):
        suite, base = _baseline(tmp_path, "sfm", compat)
        var = tmp_path / f"var-{compat}.sqlite"
        args = [str(suite), "--planner", "sfm", "--compat", compat, "--planner-mode", mode, "--baseline", str(base)]
        first = specs[0]
        override = first.default if want == "released" else first.released
        args += ["--set", f"{first.name}={override}", "--store", str(var), "--workers", "1"]
        assert ablation.main(args) == 0
        assert "all (2 pairs)" in capsys.readouterr().out
        with sqlite3.connect(var) as v:
            stored = [json.loads(p) for (p,) in v.execute("SELECT planner_params FROM episodes")]
        assert len(stored) == 2
        for params in stored:
            assert params[first.name] == override  # --set wins over the mode
            for spec in specs[1:]:
                assert params[spec.name] == (spec.released if want == "released" else spec.default), spec.name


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


def _bench_script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_compact_baseline_shards_and_the_paired_scripts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The ablation against a compact export (the committed results) and a seed shard; paired.py's
    shares are the stored successes; collision_kinds.py and reproduce_rows.py find the stored rows
    again by running them here (portable numerics: the same process kind, so they must match)."""
    suite, base = _baseline(tmp_path, "sfm,dwa")
    export = tmp_path / "base.csv.gz"
    assert CliRunner().invoke(cli, ["export", str(base), "--compact", "--out", str(export)]).exit_code == 0
    ablation = _script()
    args = [str(suite), "--planner", "sfm", "--set", "goal_variant=released", "--baseline", str(export)]
    assert ablation.main([*args, "--store", str(tmp_path / "v.sqlite"), "--workers", "1", "--seeds", "1:2"]) == 0
    out = capsys.readouterr().out
    assert "(1 jobs, where all)" in out and "all (1 pairs)" in out and "collisions_target -" in out

    with sqlite3.connect(base) as c:
        wins = dict(c.execute("SELECT planner, SUM(success) FROM episodes GROUP BY planner").fetchall())
    assert _bench_script("paired").main([str(export), "--planners", "sfm,dwa", "--by", "seed"]) == 0
    out = capsys.readouterr().out
    want = f"SR = 100 %: sfm {50.0 * wins['sfm']:.1f}, dwa {50.0 * wins['dwa']:.1f}; sfm vs dwa p "
    assert "all (2 episodes)" in out and want in out and "0 (1 episodes)" in out
    # --suite/--seeds keep the rows of those seed positions (the first one here): one episode
    assert (
        _bench_script("paired").main([str(export), "--planners", "sfm,dwa", "--suite", str(suite), "--seeds", "1"]) == 0
    )
    out = capsys.readouterr().out
    assert "all (1 episodes)" in out and "all (2 episodes)" not in out
    assert _bench_script("paired").main([str(export), "--planners", "sfm", "--seeds", "1"]) == 2
    assert "--seeds needs --suite" in capsys.readouterr().err

    kinds = _bench_script("collision_kinds")
    assert kinds.main([str(export), "--suite", str(suite), "--planners", "sfm,dwa"]) == 0
    assert "collision episodes reproduced their stored row" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:  # argparse's exit 2, with the selection's own message
        kinds.main([str(export), "--suite", str(suite), "--planners", "sfm", "--seeds", "5:5"])
    assert exc.value.code == 2
    assert "argument --seeds: seed selection 5:5: expected 0 <= A < B" in capsys.readouterr().err
    again = _bench_script("reproduce_rows")
    assert again.main([str(export), "--suite", str(suite), "--min-steps", "1", "--per-planner", "2"]) == 0
    assert "4 of 4 episodes gave the stored row" in capsys.readouterr().out
