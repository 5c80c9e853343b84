"""docs/scenarios.md documents every scenario of followbench-scenarios with every parameter
it declares (the common ones included), and nothing it does not declare."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from followbench.plugins import get_registry

DOC = Path(__file__).resolve().parents[2] / "docs" / "scenarios.md"


def _documented() -> dict[str, list[str]]:
    """scenario name -> the parameter names of its table, from the `#### `name` (family)` sections."""
    text = DOC.read_text(encoding="utf-8")
    out = {}
    for section in re.split(r"\n#{3,4} `", text)[1:]:
        name = section.split("`", 1)[0]
        table = re.search(r"^\| parameter \|.*\n\|[-|]+\|\n((?:\|.*\|\n?)*)", section, re.M)
        rows = table.group(1).splitlines() if table else []
        out[name] = [m.group(1) for r in rows if (m := re.match(r"\| `([^`]+)` \|", r))]
        # a row has exactly the header's five cells (a "|" inside a cell is written "\|")
        bad = [r for r in rows if len(re.split(r"(?<!\\)\|", r)) != 7]
        assert not bad, f"docs/scenarios.md, {name}: rows without exactly 5 cells: {bad}"
    return out


def _ours() -> list[str]:
    return sorted(e.name for e in get_registry().entries["scenario"] if e.dist == "followbench-scenarios")


def test_every_scenario_has_a_section() -> None:
    documented = _documented()
    missing = [n for n in _ours() if n not in documented]
    assert not missing, f"docs/scenarios.md has no section for {missing}"


@pytest.mark.parametrize("name", _ours())
def test_parameter_table_matches_the_declared_parameters(name: str) -> None:
    declared = [s.name for s in get_registry().load("scenario", name).params_spec]
    table = _documented().get(name, [])
    assert table == declared, f"{name}: docs/scenarios.md lists {table}, the scenario declares {declared}"
