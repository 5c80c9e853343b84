"""followbench.suite: the format, the bundled suites and their expansion."""

from __future__ import annotations

from pathlib import Path

import pytest

from followbench.suite import EpisodeSpec, SuiteError, bundled_suites, load_suite, parse_suite
from followbench.types import FollowConfig

PAPER = {
    "trajectories": 8 * 2 * 1,
    "dynamic-h": 4 * 6 * 2 * 100,
    "layout-h": 4 * 4 * 2 * 100,
    "layout-o": 4 * 4 * 2 * 100,
    "dynamic-f": 4 * 8 * 100,
    "layout-f": 4 * 8 * 100,
    "quick": 16 * 2 * 2,
    "cistats": 2 * 100,
}


def test_bundled_suites_and_counts() -> None:
    assert set(bundled_suites()) >= set(PAPER) | {"extras"}
    for name, n in PAPER.items():
        s = load_suite(name)
        assert s.name == name and s.description
        assert len(s) == n == sum(1 for _ in s.episodes()), name


def test_dynamic_h_expansion() -> None:
    s = load_suite("dynamic-h")
    eps = list(s.episodes())
    assert len(eps) == 4 * 6 * 2 * 100
    assert {e.scenario for e in eps} == {"circular", "random", "parallel", "perpendicular"}
    assert {e.param_dict()["humans"] for e in eps} == {5, 10, 15, 20, 25, 30}
    assert {e.follow for e in eps} == {FollowConfig(mode="back"), FollowConfig(mode="side")}
    assert {e.seed for e in eps} == set(range(100))
    assert eps[0] == EpisodeSpec("circular", (("humans", 5),), FollowConfig(mode="back"), 0)
    assert eps[0].scenario_params() == {"humans": 5, "follow": "back", "distance": 1.5, "side": "left"}
    # back and side of one seed are adjacent (they share the crowd)
    assert eps[1].follow.mode == "side" and eps[1].seed == 0 and eps[2].seed == 1
    assert eps[0].label() == "circular humans=5 back@1.5 seed=0"


def test_table_v_values_in_suites() -> None:
    lo = {(e.scenario, tuple(sorted(e.params))) for e in load_suite("layout-o").episodes()}
    assert ("corridor", (("humans", 20), ("width", 5.0))) in lo
    assert ("doorway", (("gap", 2.5), ("humans", 10))) in lo
    assert ("cluttered", (("humans", 30), ("obstacles", 40))) in lo
    f = {e.follow for e in load_suite("layout-f").episodes()}
    assert {(c.mode, c.distance_m) for c in f} == {(m, d) for m in ("back", "side") for d in (1.0, 1.5, 2.0, 2.5)}


def test_bundled_suites_validate_against_registered_scenarios() -> None:
    for name in bundled_suites():
        load_suite(name).validate()


def test_suite_file_and_overrides(tmp_path: Path) -> None:
    p = tmp_path / "mine.yaml"
    p.write_text(
        "name: mine\nseeds: [3, 5]\nplanners: [mpc]\nscenarios:\n"
        "  - corridor\n"
        "  - {scenario: doorway, grid: {humans: [2, 4]}, follow: [{mode: side, distance: 2.0}],"
        " seeds: {start: 10, count: 3}}\n"
    )
    s = load_suite(p)
    assert s.planners == ("mpc",) and s.source == "mine.yaml"
    eps = list(s.episodes())
    assert len(s) == len(eps) == 2 * 2 + 2 * 1 * 3
    assert [e.seed for e in eps[:4]] == [3, 3, 5, 5]  # seed-major: back and side of a seed adjacent
    assert {e.seed for e in eps[4:]} == {10, 11, 12}
    assert {e.follow for e in eps[4:]} == {FollowConfig(mode="side", distance_m=2.0)}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[1, 2]", "suite bad.yaml: expected a mapping at the top level, got a list"),
        (
            "name: x\nseeds: 2\nscenario: []",
            "suite bad.yaml: scenario: unknown key; did you mean 'scenarios'? "
            "(known: name, description, planners, seeds, follow, scenarios, timeouts, compat)",
        ),
        ("seeds: 2\nscenarios: [corridor]", "suite bad.yaml: name: expected a non-empty string, got None"),
        (
            "name: x\nscenarios: [corridor]",
            "suite bad.yaml: seeds: missing (a seed count, a list of seeds or {start, count})",
        ),
        ("name: x\nseeds: 0\nscenarios: [corridor]", "suite bad.yaml: seeds: seed count must be >= 1, got 0"),
        (
            "name: x\nseeds: [1, -2]\nscenarios: [corridor]",
            "suite bad.yaml: seeds[1]: expected a non-negative integer seed, got -2",
        ),
        ("name: x\nseeds: 1\nscenarios: []", "suite bad.yaml: scenarios: expected a non-empty list, got a list"),
        (
            "name: x\nseeds: 1\nscenarios: [corridor, doorway, cluttered, {scenario: random, grid: {humans: 5}}]",
            "suite bad.yaml: scenarios[3].grid.humans: expected a list, got 5",
        ),
        (
            "name: x\nseeds: 1\nscenarios: [{scenario: random, grid: {humans: []}}]",
            "suite bad.yaml: scenarios[0].grid.humans: expected a non-empty list",
        ),
        (
            "name: x\nseeds: 1\nscenarios: [{scenario: random, param: {humans: 5}}]",
            "suite bad.yaml: scenarios[0].param: unknown key; did you mean 'params'? "
            "(known: scenario, params, grid, follow, seeds)",
        ),
        (
            "name: x\nseeds: 1\nscenarios: [{params: {humans: 5}}]",
            "suite bad.yaml: scenarios[0].scenario: expected a scenario name, got None",
        ),
        (
            "name: x\nseeds: 1\nscenarios: [{scenario: random, params: {distance: 2.0}}]",
            "suite bad.yaml: scenarios[0].params.distance: set the following mode, distance and side with 'follow'",
        ),
        (
            "name: x\nseeds: 1\nscenarios: [{scenario: random, params: {humans: 5}, grid: {humans: [1]}}]",
            "suite bad.yaml: scenarios[0].grid.humans: is also set in params",
        ),
        (
            "name: x\nseeds: 1\nfollow: [{mode: front2}]\nscenarios: [random]",
            "suite bad.yaml: follow[0].mode: must be one of back, side, front, got 'front2'",
        ),
        (
            "name: x\nseeds: 1\nfollow: [{mode: back, distance: -1}]\nscenarios: [random]",
            "suite bad.yaml: follow[0].distance: must be a number in (0, 10] m, got -1",
        ),
        (
            "name: x\nseeds: 1\nfollow: {mode: back}\nscenarios: [random]",
            "suite bad.yaml: follow: expected a non-empty list of {mode, distance}, got a mapping",
        ),
        (
            "name: x\nseeds: 1\nscenarios: [{scenario: random, params: {humans: [1, 2]}}]",
            "suite bad.yaml: scenarios[0].params.humans: expected a scalar, got a list",
        ),
        (
            "name: x\nseeds: [1\n",
            "suite bad.yaml: invalid YAML at line 3, column 1: expected ',' or ']', but got '<stream end>'",
        ),
    ],
)
def test_malformed_suites(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(SuiteError) as e:
        load_suite(p)
    assert str(e.value) == message


def test_validate_names_the_entry() -> None:
    s = parse_suite(
        {"name": "x", "seeds": 1, "scenarios": ["corridor", {"scenario": "doorway", "grid": {"gap": [2.8, 9.0]}}]},
        "x.yaml",
    )
    with pytest.raises(SuiteError) as e:
        s.validate()
    assert str(e.value) == (
        "suite x.yaml: scenarios[1]: scenario 'doorway-v1': parameter 'gap' must be a number in [2.5, 3.4], got 9.0"
    )
    s = parse_suite({"name": "x", "seeds": 1, "scenarios": ["corridorr"]}, "x.yaml")
    with pytest.raises(SuiteError, match=r"^suite x.yaml: scenarios\[0\].scenario: unknown scenario 'corridorr'"):
        s.validate()


def test_unknown_suite_name_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SuiteError, match=r"^unknown suite 'quik'; did you mean 'quick'\? \(bundled: "):
        load_suite("quik")
    with pytest.raises(SuiteError, match="no such file"):
        load_suite(tmp_path / "nope.yaml")


def test_suite_path_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "local.yaml").write_text("name: local\nseeds: 1\nscenarios: [corridor]\n")
    monkeypatch.setenv("FB_SUITE_PATH", str(tmp_path))
    assert "local" in bundled_suites()
    assert len(load_suite("local")) == 2


def test_suite_compat_key() -> None:
    base = {"name": "x", "seeds": 1, "scenarios": ["perpendicular"]}
    assert parse_suite(base).compat is None
    assert parse_suite({**base, "compat": "released"}).compat == "released"
    with pytest.raises(SuiteError, match=r"compat: must be one of followbench, released, got 'paper'"):
        parse_suite({**base, "compat": "paper"})
