"""The fb CLI with fake installed plugins (core alone: no planners/scenarios packages)."""

from __future__ import annotations

import importlib.metadata as md
import json

import pytest
from click.testing import CliRunner

from followbench.cli.main import cli
from followbench.plugins import registry as registry_mod

from .conftest import BROKEN_IMPORT, GOOD_PLUGIN

SCENARIO_PLUGIN = """
from followbench.plugins import hookimpl
from followbench.params import ParamSpec
from followbench.types import AgentSpec, FollowConfig, RobotState, WorldSpec, PolygonObstacle

class Hallway:
    name = "hallway"
    version = 2
    family = "layout"
    summary = "a straight hallway"
    params_spec = (
        ParamSpec(name="length", type="float", default=12.0, low=6.0, high=30.0, help="m"),
        ParamSpec(name="follow", type="str", default="back", choices=("back", "side")),
        ParamSpec(name="distance", type="float", default=1.5, low=1.0, high=2.5),
    )
    def build(self, params, rng):
        L = params["length"]
        follow = FollowConfig(mode=params["follow"], distance_m=params["distance"])
        y0 = 3.0 if follow.mode == "back" else 3.0 - params["distance"]
        x0 = 3.0 - params["distance"] if follow.mode == "back" else 3.0
        walls = (PolygonObstacle(vertices=((0, 0), (L, 0), (L, 0.3), (0, 0.3)), name="south"),
                 PolygonObstacle(vertices=((0, 5.7), (L, 5.7), (L, 6.0), (0, 6.0)), name="north"))
        return WorldSpec(bounds=(0, 0, L, 6), obstacles=walls, robot_start=RobotState(x=x0, y=y0, theta=0.0),
                         target=AgentSpec(id=0, start=(3.0, 3.0), waypoints=((L - 2, 3.0),), plan_path=False,
                                          yields_to_robot=False),
                         humans=(AgentSpec(id=1, start=(L - 1, 4.5), waypoints=((1.0, 4.5),), plan_path=False),),
                         follow=follow, n_min_steps=40)

@hookimpl
def followbench_register_scenarios(registry):
    registry.register("hallway-v2", "fb_scen_plugin:Hallway", summary="a straight hallway")
"""


@pytest.fixture
def site(fake_site, monkeypatch):  # type: ignore[no-untyped-def]
    fake_site("fb-good", "1.2.0", {"good": "fb_good_plugin"}, {"fb_good_plugin": GOOD_PLUGIN})
    path = fake_site("fb-scen", "0.3", {"scen": "fb_scen_plugin"}, {"fb_scen_plugin": SCENARIO_PLUGIN})

    def fake_and_core(group: str):  # type: ignore[no-untyped-def]
        # the fake distributions and core (its simulator), whatever else is installed here
        dists = [*md.distributions(path=[str(path)]), md.distribution("followbench-core")]
        return [ep for d in dists for ep in d.entry_points if ep.group == group]

    monkeypatch.setattr(registry_mod.md, "entry_points", fake_and_core)
    registry_mod.reset_registry()
    return fake_site


def invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def test_help_lists_commands_without_imports() -> None:
    out = invoke("--help")
    assert out.exit_code == 0
    for name in ("list", "run", "show", "doctor", "evaluate", "render", "bench", "report"):
        assert name in out.output


def test_list_planners_json(site) -> None:  # type: ignore[no-untyped-def]
    out = invoke("list", "planners", "--json")
    assert out.exit_code == 0
    rows = json.loads(out.stdout)
    assert [r["name"] for r in rows] == ["straight"]
    assert rows[0]["dist"] == "fb-good" and rows[0]["version"] == "1.2.0" and rows[0]["status"] == "ok"
    assert rows[0]["params"][0]["name"] == "speed"


def test_list_scenarios_shows_parameters(site) -> None:  # type: ignore[no-untyped-def]
    out = invoke("list", "scenarios")
    assert out.exit_code == 0
    assert "hallway-v2" in out.stdout
    assert "length=12 (6..30)" in out.stdout


def test_list_plugins_shows_failed(site) -> None:  # type: ignore[no-untyped-def]
    site("fb-broken", "0.1", {"broken": "fb_broken_plugin"}, {"fb_broken_plugin": BROKEN_IMPORT})
    rows = {r["name"]: r for r in json.loads(invoke("list", "plugins", "--json").stdout)}
    assert rows["broken"]["status"] == "failed"
    assert rows["good"]["status"] == "loaded"


def test_run_writes_log_and_prints_metrics(site, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = invoke(
        "run",
        "--planner",
        "straight",
        "--scenario",
        "hallway",
        "--seed",
        "1",
        "--out",
        str(tmp_path),
        "--max-steps",
        "20",
        "--json",
    )
    assert out.exit_code == 0, out.output
    data = json.loads(out.stdout)
    assert data["episode"]["scenario"] == "hallway-v2"
    assert data["episode"]["steps"] == 20
    assert (tmp_path / "straight_hallway-v2_back1.5_s1.npz").exists()
    assert "path_length" in data["metrics"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ("--planner", "straigt", "--scenario", "hallway"),
            "error: unknown planner 'straigt'; did you mean 'straight'?\n",
        ),
        (("--planner", "straight", "--scenario", "hall"), "error: unknown scenario 'hall'; did you mean 'hallway'?\n"),
        (
            ("--planner", "straight", "--scenario", "hallway", "-p", "speed=fast"),
            "error: planner 'straight': parameter 'speed' must be a number in [0, 1.5], got 'fast'\n",
        ),
        (
            ("--planner", "straight", "--scenario", "hallway", "-p", "length=3"),
            "error: scenario 'hallway-v2': parameter 'length' must be a number in [6, 30], got '3'\n",
        ),
        (
            ("--planner", "straight", "--scenario", "hallway", "-p", "lenght=8"),
            "error: unknown parameter 'lenght'; did you mean 'length'? (known: distance, follow, length, speed)\n",
        ),
        (
            ("--planner", "straight", "--scenario", "hallway", "-p", "speed"),
            "error: -p expects key=value, got 'speed'\n",
        ),
        (
            ("--planner", "straight", "--scenario", "hallway", "--distance", "0"),
            "Error: Invalid value for '--distance': must be a following distance in (0, 10] m, got 0\n",
        ),
        (
            ("--planner", "straight", "--scenario", "hallway", "--distance", "3"),
            "error: scenario 'hallway-v2': parameter 'distance' must be a number in [1, 2.5], got '3.0'\n",
        ),
        (
            ("--planner", "straight", "--scenario", "hallway", "--seed", "-2"),
            "Error: Invalid value for '--seed': -2 is not in the range x>=0.\n",
        ),
        (
            ("--planner", "straight", "--scenario", "hallway", "--profile", "paperz"),
            "error: unknown metric profile 'paperz' (known: followbench, followbench-v1, paper)\n",
        ),
    ],
)
def test_bad_input_messages(site, args, message) -> None:  # type: ignore[no-untyped-def]
    out = CliRunner().invoke(cli, ["run", *args])
    assert out.exit_code == 2
    assert out.stderr.endswith(message), out.stderr
    assert "Traceback" not in out.output


NEEDY_PLUGIN = """
from followbench.plugins import hookimpl

@hookimpl
def followbench_register_planners(registry):
    registry.register("learned", "fb_needy:Learned", summary="needs torch", requires=("torch",),
                      install_hint="pip install needy[torch]")
    registry.register("exotic", "fb_needy:Exotic", summary="needs a module nobody has",
                      requires=("fb_no_such_module_xyz",), install_hint="pip install exotic")
"""


def test_doctor_names_only_registered_planners(fake_site) -> None:  # type: ignore[no-untyped-def]
    """The optional-dependency table names the planners that declare a module (from the registry),
    never a fixed list of planners that may not be installed."""
    fake_site("fb-needy", "0.1", {"needy": "fb_needy"}, {"fb_needy": NEEDY_PLUGIN})
    info = json.loads(invoke("doctor", "--json").stdout)
    purpose = {o["module"]: o for o in info["optional"]}
    assert purpose["torch"]["for"] == "learned planners (followbench-planners[torch]); needed by planner learned"
    assert purpose["fb_no_such_module_xyz"] == {
        "module": "fb_no_such_module_xyz",
        "present": False,
        "version": None,
        "for": "needed by planner exotic",
    }
    assert "needed by" not in purpose["osqp"]["for"] and "MPC" not in json.dumps(info["optional"])


def test_doctor_json(site) -> None:  # type: ignore[no-untyped-def]
    out = invoke("doctor", "--json")
    assert out.exit_code == 0
    info = json.loads(out.stdout)
    assert info["followbench-core"] == "0.1.0"
    assert {p["name"] for p in info["plugins"]} == {"core", "good", "scen"}
    assert any(o["module"] == "imageio" for o in info["optional"])
