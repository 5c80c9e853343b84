"""docs/fidelity.py builds the tab:ciStats table of docs/fidelity.md from a results store."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from followbench.bench.jobs import JobFactory, run_job
from followbench.bench.store import ResultStore

pytest.importorskip("followbench_scenarios")
pytest.importorskip("followbench_planners")

DOC = Path(__file__).resolve().parents[2] / "docs" / "fidelity.py"


def _module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("fidelity_doc", DOC)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_table_from_a_store(tmp_path: Path) -> None:
    f = JobFactory()
    jobs = [
        f.make("sfm", "perpendicular", seed, scenario_params={"humans": 20}, max_steps=5, compat=compat)
        for seed in (0, 1)
        for compat in ("followbench", "released")
    ]
    with ResultStore(tmp_path / "s.sqlite") as st:
        st.insert(run_job(j) for j in jobs)
    text = _module().table(str(tmp_path / "s.sqlite"))
    rows = [line for line in text.splitlines() if line.startswith("| Perpendicular") and "| sfm |" in line]
    assert len(rows) == 2
    assert "defaults (paper)" in rows[0] and "--compat released (followbench-v1)" in rows[1]
    assert all("| 2 |" in r for r in rows)  # two seeds each
    assert "paper: MPC w/ Traj." in text  # the paper's rows for reference


def test_fidelity_md_has_the_table_markers() -> None:
    doc = DOC.with_suffix(".md").read_text(encoding="utf-8")
    mod = _module()
    assert doc.index(mod.BEGIN) < doc.index(mod.END)
