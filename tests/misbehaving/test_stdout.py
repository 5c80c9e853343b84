"""Class 8: stdout belongs to the CLI. Whatever a planner prints (Python ``print``, a raw
write to file descriptor 1, C ``printf``) goes to stderr, so ``--json`` always parses."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from .conftest import fb

PRINTS = ("MB-PRINT", "MB-FD1", "MB-PRINTF")


def _only_on_stderr(res: object) -> None:
    for text in PRINTS:
        assert text in res.stderr and text not in res.stdout  # type: ignore[attr-defined]


@pytest.mark.parametrize("inline", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_fb_run_json_parses_whatever_the_planner_prints(tmp_path: Path, inline: bool) -> None:
    args = ["run", "--planner", "mb", "--scenario", "mb-walk", "-p", "how=print", "--out", str(tmp_path), "--json"]
    res = fb(*args, *(["--inline"] if inline else []))
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["episode"]["termination"] == "completed"
    _only_on_stderr(res)


@pytest.mark.parametrize("executor", [pytest.param("inline", marks=pytest.mark.slow), "process"])
def test_fb_bench_json_parses_whatever_the_planner_prints(tmp_path: Path, executor: str) -> None:
    suite = tmp_path / "s.yaml"
    suite.write_text("name: prints\nseeds: 2\nplanners: [mb-printer]\nfollow: [{mode: back}]\nscenarios: [mb-walk]\n")
    store = str(tmp_path / "r.sqlite")
    res = fb("bench", str(suite), "--store", store, "--executor", executor, "--workers", "1", "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["done"] == 2 and summary["failed"] == 0
    _only_on_stderr(res)
    res = fb("bench", str(suite), "--store", store, "--dry-run", "--json")
    assert json.loads(res.stdout)["to_run"] == 0  # the constructor printed at job building too
