"""``compat=released`` reaches every registered planner and scenario (docs/fidelity.md, "One switch").

A component joins the switch by declaring ``released=`` on its ``ParamSpec``s; these tests enumerate
whatever is registered (planners and scenarios written later included), so a released value that does
not resolve, a planner that ignores it, or a scenario whose released instance cannot be built fails here.
"""

from __future__ import annotations

import json

import pytest

from followbench.bench.jobs import JobFactory
from followbench.compat import apply_compat, compat_profile
from followbench.params import compat_values, resolve_params
from followbench.plugins import get_registry
from followbench.runner import make_planner, make_world, planner_params_spec
from followbench.scenario import ROBOT_PROFILES

pytest.importorskip("followbench_scenarios")
pytest.importorskip("followbench_planners")


def _available(kind: str) -> list[str]:
    reg = get_registry()
    return [e.name for e in reg.entries_of(kind) if e.unavailable_reason() is None]


PLANNERS = _available("planner")
SCENARIOS = _available("scenario")


def test_the_builtin_components_declare_released_values() -> None:
    reg = get_registry()
    for name in ("sfm", "dwa", "dwa-traj"):
        tagged = {s.name for s in planner_params_spec(reg.load("planner", name)) if s.has_released}
        assert {"goal_variant", "avoid_target", "give_way_horizon_s", "track_drop_s"} <= tagged, name
    assert "split_clusters" in {s.name for s in planner_params_spec(reg.load("planner", "sfm")) if s.has_released}
    assert compat_values(planner_params_spec(reg.load("planner", "dwa")), "released")["velocity_cost"] == "max"
    assert compat_values(planner_params_spec(reg.load("planner", "dwa-traj")), "released")["exclude_colliding"] is False
    spec = reg.load("scenario", "perpendicular").params_spec
    assert compat_values(spec, "released") == {
        "after_last": "stop",
        "routes": "released",
        "robot": "released",
        "n_min": "released",
        "people_accel": "instant",
        "robot_avoidance": "released",
    }
    assert compat_values(reg.load("scenario", "cluttered").params_spec, "released")["layout"] == "released"


@pytest.mark.parametrize("name", PLANNERS)
def test_released_planner_parameters_resolve_and_reach_the_instance(name: str) -> None:
    cls = get_registry().load("planner", name)
    specs = planner_params_spec(cls)
    cp = apply_compat("released", planner_cls=cls)
    resolved = resolve_params(specs, cp.planner_params, owner=name)  # every released value is valid
    built = make_planner(name, cp.planner_params)
    assert built.info["params"] == resolved
    for s in specs:
        if s.has_released:
            assert built.info["params"][s.name] == s.released, s.name
            inner = getattr(built.obj, "p", None)  # FollowingPlanner keeps its resolved parameters
            if isinstance(inner, dict):
                assert inner[s.name] == s.released, s.name
    # explicit values win over the compat values
    for s in specs:
        if s.has_released and s.type == "bool":
            cp = apply_compat("released", planner_cls=cls, planner_params={s.name: str(not s.released)})
            assert make_planner(name, cp.planner_params).info["params"][s.name] is (not s.released)
            break


@pytest.mark.parametrize("name", SCENARIOS)
def test_released_scenario_parameters_build_an_instance(name: str) -> None:
    cls = get_registry().load("scenario", name)
    cp = apply_compat("released", scenario_cls=cls)
    world = make_world(name, cp.scenario_params, 0).obj
    names = {s.name for s in cls.params_spec}
    if "robot" in names:
        assert world.robot == ROBOT_PROFILES["released"]
    if "n_min" in names:
        released = cls().released_n_min(resolve_params(cls.params_spec, cp.scenario_params))
        assert world.n_min_steps == released
        assert world.meta_dict()["n_min_source"] == (
            "released" if released is not None else "measured (no released value)"
        )


def test_released_n_min_of_the_papers_scenes() -> None:
    cases = {
        ("perpendicular", (("humans", 20),)): 99,
        ("circular", (("humans", 5),)): 80,
        ("cluttered", (("obstacles", 20), ("humans", 30))): 265,
        ("corridor", (("width", 5.6), ("humans", 20))): 218,
        ("doorway", (("gap", 2.8), ("humans", 10))): 162,
        ("intersection", (("width", 4.8), ("humans", 18))): 211,
        ("two-square", ()): 830,
    }
    for (name, params), n in cases.items():
        world = make_world(name, {**dict(params), "n_min": "released"}, 3).obj
        assert world.n_min_steps == n, name
    assert make_world("perpendicular", {"humans": 7, "n_min": "released"}, 0).obj.n_min_steps is None
    assert make_world("perpendicular", {"crowd": "sfm", "n_min": "released"}, 0).obj.n_min_steps == 116


def test_compat_is_part_of_the_job_key_and_selects_the_release_profile() -> None:
    f = JobFactory()
    a = f.make("sfm", "perpendicular", 0)
    b = f.make("sfm", "perpendicular", 0, compat="released")
    assert a.compat == "followbench" and b.compat == "released"
    assert a.profile == "paper" and b.profile == compat_profile("released") == "followbench-v1"
    assert a.key != b.key
    assert dict(b.planner_params)["released_normalisation"] is True
    assert dict(b.scenario_params)["robot"] == "released"
    # every parameter given explicitly: the key still differs by the mode alone
    c = f.make(
        "sfm",
        "perpendicular",
        0,
        planner_params=dict(b.planner_params),
        scenario_params=dict(b.scenario_params),
        profile=b.profile,
    )
    assert dict(c.planner_params) == dict(b.planner_params) and c.key != b.key
    # an explicit profile wins
    assert f.make("sfm", "perpendicular", 0, compat="released", profile="paper").profile == "paper"


def test_compat_selects_the_simulator_and_an_explicit_one_wins() -> None:
    f = JobFactory()
    assert f.make("sfm", "perpendicular", 0).simulator == "reference"
    rel = f.make("sfm", "perpendicular", 0, compat="released")
    assert rel.simulator == "released-sim"
    ref = f.make("sfm", "perpendicular", 0, compat="released", simulator="reference")
    assert ref.simulator == "reference" and ref.key != rel.key  # the simulator is part of the key
    assert f.make("sfm", "perpendicular", 0, simulator="released-contact").simulator == "released-contact"


def test_fb_run_compat_released_records_the_mode(tmp_path) -> None:
    from click.testing import CliRunner

    from followbench.cli.main import cli
    from followbench.episode import EpisodeLog

    res = CliRunner().invoke(
        cli,
        [
            "run",
            "--planner",
            "sfm",
            "--scenario",
            "perpendicular",
            "-p",
            "humans=5",
            "--compat",
            "released",
            "--max-steps",
            "5",
            "--out",
            str(tmp_path),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["episode"]["compat"] == "released" and out["profile"] == "followbench-v1"
    assert out["episode"]["simulator"] == "released-sim"
    log = EpisodeLog.load(out["episode"]["log"])
    assert log.header["compat"] == "released"
    assert log.header["planner"]["params"]["goal_variant"] == "released"
    assert log.header["robot"]["limit_rule"] == "released"
    assert log.header["n_min_steps"] == 76  # released Perpendicular H5


def test_every_released_option_of_the_builtin_components_is_named_in_fidelity_md() -> None:
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "fidelity.md").read_text(encoding="utf-8")
    reg = get_registry()
    named = []
    planners = ("sfm", "dwa", "dwa-traj") + (("rl",) if "rl" in PLANNERS else ())  # rl needs torch
    for kind, names in (("planner", planners), ("scenario", ("perpendicular", "cluttered"))):
        for name in names:
            cls = reg.load(kind, name)
            specs = planner_params_spec(cls) if kind == "planner" else cls.params_spec
            named += [s.name for s in specs if s.has_released]
    missing = sorted({n for n in named if f"`{n}=" not in doc and f"`{n}`" not in doc and f"({n}" not in doc})
    assert not missing, missing


def test_suite_compat_key_and_the_cli_flag(tmp_path) -> None:
    from click.testing import CliRunner

    from followbench.bench.sweep import jobs_from_suite
    from followbench.cli.main import cli
    from followbench.suite import parse_suite

    data = {"name": "t", "seeds": 2, "follow": [{"mode": "back"}], "scenarios": [{"scenario": "perpendicular"}]}
    rel = jobs_from_suite(parse_suite({**data, "compat": "released"}), ["dwa"])
    assert {j.compat for j in rel} == {"released"} and {j.profile for j in rel} == {"followbench-v1"}
    assert dict(rel[0].planner_params)["no_feasible"] == "rotate"
    assert {j.compat for j in jobs_from_suite(parse_suite(data), ["dwa"])} == {"followbench"}
    # the flag wins over the suite
    assert {
        j.compat for j in jobs_from_suite(parse_suite({**data, "compat": "released"}), ["dwa"], compat="followbench")
    } == {"followbench"}
    path = tmp_path / "t.yaml"
    path.write_text("name: t\nseeds: 2\nfollow: [{mode: back}]\nscenarios: [perpendicular]\n", encoding="utf-8")
    res = CliRunner().invoke(
        cli,
        [
            "bench",
            str(path),
            "--planners",
            "dwa",
            "--compat",
            "released",
            "--dry-run",
            "--json",
            "--store",
            str(tmp_path / "s.sqlite"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["to_run"] == 2
