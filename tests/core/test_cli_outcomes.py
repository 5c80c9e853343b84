"""End to end: what ``fb run`` and ``fb bench`` say happened (issue 18, item 3), and the
terminal-width listings ``fb list scenarios`` / ``fb show planner`` (item 4).

A fake installed plugin brings a scene built so that each outcome is certain: the target
walks 2.5 m along y = 5 from (4, 5), staying within the 5 m sensor range of the robot's start
(back following at 1.5 m: (2.5, 5)); with ``crossing`` a pedestrian who ignores the robot walks
down x = 2.5 through the robot's start, reaching it after t = 2.5 s; with ``wall`` the target
then turns up x = 6.5 to y = 7.5, behind a wall (x 5.5-6, y 5.8-9.8) for anyone at the start.
``ux-still`` never moves (the crossing pedestrian hits it; the wall hides the target from
it); ``ux-chase`` follows (it has left the start long before the pedestrian comes);
``ux-broken`` raises in its third ``plan()``.
"""

from __future__ import annotations

import importlib.metadata as md
import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from followbench.cli.main import cli
from followbench.cli.outcome import TERMINATIONS, outcome_counts
from followbench.episode import EpisodeLog
from followbench.plugins import registry as registry_mod

from .conftest import write_fake_dist

UX_PLUGIN = '''
import dataclasses
import numpy as np
from followbench.plugins import hookimpl
from followbench.params import ParamSpec
from followbench.scenario import Layout, ScenarioBase, box, person
from followbench.types import Command, PlanDebug


class Lane(ScenarioBase):
    """The target walks +x along y = 5; a pedestrian may cross the robot's start; a wall may
    hide the target at the end."""
    name = "ux-lane"
    version = 1
    family = "layout"
    summary = "a lane with an optional crossing pedestrian and a wall that can hide the target at the end"
    scenario_params = (
        ParamSpec(name="crossing", type="bool", default=False, help="a pedestrian crosses the robot's start"),
        ParamSpec(name="wall", type="bool", default=False, help="the target ends behind a wall"),
    )

    def layout(self, params, rng):
        route = [(6.5, 5.0), (6.5, 7.5)] if params["wall"] else [(6.5, 5.0)]
        target = person(0, (4.0, 5.0), route, plan_path=False, after_last="stop", yields_to_robot=False)
        humans = ()
        if params["crossing"]:
            humans = (person(1, (2.5, 9.5), [(2.5, 0.5)], plan_path=False, yields_to_robot=False, after_last="stop"),)
        walls = (box(5.5, 5.8, 6.0, 9.8, name="wall"),) if params["wall"] else ()
        return Layout(bounds=(0.0, 0.0, 16.0, 10.0), obstacles=walls, target=target, target_heading=0.0,
                      humans=humans)

    def build(self, params, rng):
        return dataclasses.replace(super().build(params, rng), n_min_steps=30, time_limit_steps=90)


class Still:
    name = "ux-still"
    version = "1"
    params = ()

    def reset(self, context, rng):
        pass

    def plan(self, obs):
        return Command(v=0.0, w=0.0, debug=PlanDebug(mode="follow"))


class Chase:
    """Steers at a point 1.2 m short of the target."""
    name = "ux-chase"
    version = "1"
    params = (ParamSpec(name="fail_at", type="int", default=0, low=0, high=10000, help="raise in this plan() call"),)

    def __init__(self, fail_at=0):
        self.fail_at = fail_at

    def reset(self, context, rng):
        self.k = 0

    def plan(self, obs):
        self.k += 1
        if self.k == self.fail_at:
            raise RuntimeError("chase gave up")
        t, r = obs.target, obs.robot
        if t is None:
            return Command(v=0.0, w=0.0, debug=PlanDebug(mode="search"))
        dx, dy = t.x - r.x, t.y - r.y
        err = (np.arctan2(dy, dx) - r.theta + np.pi) % (2 * np.pi) - np.pi
        return Command(v=float(np.clip(1.5 * (np.hypot(dx, dy) - 1.2), 0.0, 1.8)), w=float(2.0 * err))


class Broken(Chase):
    name = "ux-broken"

    def __init__(self):
        super().__init__(fail_at=3)


class BadInit(Still):
    name = "ux-bad-init"

    def __init__(self):
        raise RuntimeError("no hardware")


@hookimpl
def followbench_register_scenarios(registry):
    registry.register("ux-lane-v1", "fb_ux_plugin:Lane", summary=Lane.summary)


@hookimpl
def followbench_register_planners(registry):
    registry.register("ux-still", "fb_ux_plugin:Still", summary="never moves")
    registry.register("ux-chase", "fb_ux_plugin:Chase", summary="steers at the target, stops 1.2 m short")
    registry.register("ux-broken", "fb_ux_plugin:Broken", summary="raises in its third plan() call")
    registry.register("ux-bad-init", "fb_ux_plugin:BadInit", summary="its constructor raises")
'''


@pytest.fixture
def ux(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    site = tmp_path / "site"
    site.mkdir()
    write_fake_dist(site, "fb-ux", "0.1", {"ux": "fb_ux_plugin"}, {"fb_ux_plugin": UX_PLUGIN})
    monkeypatch.syspath_prepend(str(site))

    def ux_and_core(group: str) -> list[Any]:
        dists = [*md.distributions(path=[str(site)]), md.distribution("followbench-core")]
        return [ep for d in dists for ep in d.entry_points if ep.group == group]

    monkeypatch.setattr(registry_mod.md, "entry_points", ux_and_core)
    registry_mod.reset_registry()
    yield site
    registry_mod.reset_registry()


def fb(*args: str, env: dict[str, str] | None = None) -> Any:
    return CliRunner(env=env).invoke(cli, list(args))


def run(tmp_path: Path, planner: str, *params: str, json_mode: bool = False) -> Any:
    args = ["run", "--planner", planner, "--scenario", "ux-lane", "--inline", "--out", str(tmp_path / "logs")]
    for p in params:
        args += ["-p", p]
    return fb(*args, *(["--json"] if json_mode else []))


def last_line(text: str) -> str:
    return text.strip().splitlines()[-1]


# ---------------------------------------------------------------------- fb run: the outcome line


def test_fb_run_outcome_success(ux: Path, tmp_path: Path) -> None:
    res = run(tmp_path, "ux-chase")
    assert res.exit_code == 0, res.output
    assert last_line(res.stdout) == "outcome: success"
    data = json.loads(run(tmp_path, "ux-chase", json_mode=True).stdout)
    assert data["outcome"] == {"success": True, "text": "success", "termination": "completed", "reasons": []}
    assert data["episode"]["outcome"] == "success" and data["episode"]["success"] is True


def test_fb_run_outcome_collision_names_who_when(ux: Path, tmp_path: Path) -> None:
    res = run(tmp_path, "ux-still", "crossing=true")
    assert res.exit_code == 0, res.output  # a collision is a result, not an error
    line = last_line(res.stdout)
    m = re.fullmatch(r"outcome: failed — collision with a human \(id 1\) at step (\d+) \(t = (\d+\.\d) s\)", line)
    assert m is not None, line
    log = EpisodeLog.load(tmp_path / "logs" / "ux-still_ux-lane-v1_back1.5_s0.npz")
    # the episode ends at the first contact: its last sample is the one named
    assert log.termination == "collision" and int(m.group(1)) == log.n_steps
    assert float(m.group(2)) == pytest.approx(log.n_steps * 0.1, abs=0.051)
    # the pedestrian walks at most 1.5 m/s from y = 9.5 to contact 0.3 + 0.445 m (circumradius) from y = 5
    assert 3.755 / 1.5 <= float(m.group(2)) < 4.0
    data = json.loads(run(tmp_path, "ux-still", "crossing=true", json_mode=True).stdout)
    assert data["outcome"]["success"] is False and data["outcome"]["text"] == line.removeprefix("outcome: ")


def test_fb_run_outcome_search_failure_of_a_completed_episode(ux: Path, tmp_path: Path) -> None:
    """`completed` is not success: the robot stood still while the target went behind the wall."""
    res = run(tmp_path, "ux-still", "wall=true")
    assert res.exit_code == 0, res.output
    data = json.loads(run(tmp_path, "ux-still", "wall=true", json_mode=True).stdout)
    assert data["episode"]["termination"] == "completed" and data["metrics"]["ssr"] == 0.0
    line = last_line(res.stdout)
    m = re.fullmatch(
        r"outcome: failed — target lost from t = (\d+\.\d) s and not seen again \((\d+\.\d) s, search timeout 1.5 s\)",
        line,
    )
    assert m is not None, line  # timeout int(0.5 N_min) = 15 steps = 1.5 s
    start, length = float(m.group(1)), float(m.group(2))
    # invisible from sample start / dt to the last one (90): (91 - start / dt) samples x 0.1 s, as the timeout counts
    assert start + length == pytest.approx(9.1, abs=0.051)
    assert length > 1.5


def test_fb_run_outcome_planner_error_exits_1(ux: Path, tmp_path: Path) -> None:
    res = run(tmp_path, "ux-chase", "fail_at=3")
    assert res.exit_code == 1, res.output
    assert last_line(res.stdout).startswith(
        "outcome: failed — planner error at step 2: plan() raised RuntimeError: chase gave up at "
    )
    assert last_line(res.stderr).startswith("planner error: plan() raised RuntimeError: chase gave up")
    res = run(tmp_path, "ux-chase", "fail_at=3", json_mode=True)
    assert res.exit_code == 1
    out = json.loads(res.stdout)["outcome"]
    assert out["success"] is False and out["termination"] == "planner_error"
    assert out["text"].startswith("failed — planner error at step 2: plan() raised RuntimeError: chase gave up")


def test_fb_run_outcome_planner_error_before_the_first_step(ux: Path, tmp_path: Path) -> None:
    res = run(tmp_path, "ux-bad-init")
    assert res.exit_code == 1, res.output
    assert last_line(res.stdout).startswith(
        "outcome: failed — planner error before the first step: planner 'ux-bad-init': constructor failed "
        "(RuntimeError: no hardware at "
    )


# ---------------------------------------------------------------------- fb bench: counts by termination


def suite(tmp_path: Path) -> Path:
    import yaml

    path = tmp_path / "ux.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": "ux-suite",
                "seeds": 2,
                "follow": [{"mode": "back", "distance": 1.5}],
                "planners": ["ux-still", "ux-chase", "ux-broken"],
                "scenarios": [{"scenario": "ux-lane", "grid": {"crossing": [False, True]}}],
            }
        )
    )
    return path


def test_fb_bench_counts_terminations_and_successes(ux: Path, tmp_path: Path) -> None:
    store = str(tmp_path / "r.sqlite")
    args = ("bench", str(suite(tmp_path)), "--executor", "inline", "--store", store)
    res = fb(*args, "--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["done"] == 12 and data["failed"] == 4  # 4 planner errors
    zero = dict.fromkeys(TERMINATIONS, 0)
    per = data["outcomes"]["planners"]
    assert set(per) == {"ux-still", "ux-chase", "ux-broken"}
    # ux-still: 2 seeds x (no crossing: completed, success; crossing: hit where it stands)
    assert per["ux-still"] == {
        "episodes": 4,
        "success": 2,
        "unsuccessful": 2,
        "no_verdict": 0,
        "completed_unsuccessful": 0,
        "termination": {**zero, "completed": 2, "collision": 2},
    }
    assert per["ux-chase"]["termination"] == {**zero, "completed": 4} and per["ux-chase"]["success"] == 4
    assert per["ux-broken"]["termination"] == {**zero, "planner_error": 4}
    assert per["ux-broken"]["unsuccessful"] == 4 and per["ux-broken"]["success"] == 0
    total = data["outcomes"]["total"]
    assert total["episodes"] == 12 and total["success"] == 6 and total["unsuccessful"] == 6
    assert total["termination"] == {**zero, "completed": 6, "collision": 2, "planner_error": 4}

    # the text summary: a resumed run counts the stored episodes of the suite, per planner and in total
    res = fb(*args)
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0].startswith("done: 0 run, 12 skipped (already in the store), 0 remaining")
    assert "failed" not in lines[0]
    assert lines[1].startswith("outcomes of all 12 episodes of suite ux-suite in the store")
    table = {line.split()[0]: line.split() for line in lines[2:-1]}
    assert table["planner"] == ["planner", "episodes", "success", "completed", "completed,", "SR", "0", "collision",
                                "planner_error"]  # fmt: skip
    assert table["ux-still"] == ["ux-still", "4", "2", "(50%)", "2", "0", "2", "0"]
    assert table["ux-broken"] == ["ux-broken", "4", "0", "(0%)", "0", "0", "0", "4"]
    assert table["total"] == ["total", "12", "6", "(50%)", "6", "0", "2", "4"]
    assert lines[-1].startswith("store: ")


def test_outcome_counts_counts_every_row_once() -> None:
    rows = [
        {"planner": "a", "termination": "completed", "success": 1},
        {"planner": "a", "termination": "completed", "success": 0},
        {"planner": "b", "termination": "error", "success": None},
        {"planner": "b", "termination": "collision", "success": 0},
    ]
    c = outcome_counts(rows)
    assert c["total"]["episodes"] == 4 and c["total"]["success"] == 1 and c["total"]["unsuccessful"] == 2
    assert c["total"]["no_verdict"] == 1 and c["total"]["completed_unsuccessful"] == 1
    assert c["planners"]["b"]["termination"]["error"] == 1 and c["planners"]["b"]["termination"]["completed"] == 0
    assert sum(c["total"]["termination"].values()) == 4


# ---------------------------------------------------------------------- terminals of 80-120 columns


def test_fb_list_scenarios_fits_80_columns(ux: Path) -> None:
    res = fb("list", "scenarios", env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert max(len(line) for line in lines) <= 80
    assert lines[1].split() == ["name", "family", "summary"]
    assert lines[2].startswith("ux-lane-v1  layout  a lane with an optional crossing pedestrian and a wall")
    # the summary wraps under its column, nothing is cut
    assert " ".join(" ".join(lines[2:]).split()[2:]) == (
        "a lane with an optional crossing pedestrian and a wall that can hide the target at the end"
    )
    assert lines[3].startswith(" " * len("ux-lane-v1  layout  ")) and "crossing=" not in res.stdout
    wide = fb("list", "scenarios", env={"COLUMNS": "120"}).stdout.splitlines()
    assert len(wide) == 3 and len(wide[2]) <= 120


def test_fb_show_planner_lists_parameters(ux: Path) -> None:
    res = fb("show", "planner", "ux-chase", env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0] == "planner ux-chase: steers at the target, stops 1.2 m short"
    assert lines[1] == "from fb-ux 0.1 (fb_ux_plugin:Chase)"
    assert lines[-3].split() == ["parameter", "type", "default", "allowed"]
    assert lines[-2].split() == ["fail_at", "int", "0", "0..10000"]
    assert lines[-1] == "    raise in this plan() call"
    data = json.loads(fb("show", "planner", "ux-chase", "--json").stdout)
    assert data["name"] == "ux-chase" and data["dist"] == "fb-ux" and data["target"] == "fb_ux_plugin:Chase"
    assert data["parameters"] == [
        {
            "name": "fail_at",
            "type": "int",
            "default": 0,
            "low": 0,
            "high": 10000,
            "choices": None,
            "help": "raise in this plan() call",
            "released": None,
        }
    ]


def test_fb_show_planner_unknown_name_is_one_line_with_a_suggestion(ux: Path) -> None:
    res = fb("show", "planner", "ux-chace")
    assert res.exit_code == 2
    assert res.stderr == "error: unknown planner 'ux-chace'; did you mean 'ux-chase'?\n"
    res = fb("show", "planner", "ux-chase", "-p", "fail_at=2")
    assert res.exit_code == 2
    assert res.stderr == "error: -p is for 'fb show scenario'; 'fb show planner' takes only NAME and --json\n"


def test_fb_show_scenario_lists_parameters_and_draws(ux: Path, tmp_path: Path) -> None:
    out = tmp_path / "lane.png"
    res = fb("show", "scenario", "ux-lane", "-p", "crossing=true", "--out", str(out), env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0].startswith("scenario ux-lane-v1: a lane with an optional crossing")
    rows = {line.split()[0]: line.split() for line in lines if line and not line.startswith(" ")}
    assert rows["crossing"] == ["crossing", "bool", "False", "true|false", "-"]  # no released value
    assert rows["robot"][:3] == ["robot", "str", "followbench"] and rows["robot"][-1] == "released"
    assert rows["distance"][:3] == ["distance", "float", "1.5"]
    assert max(len(line) for line in lines) <= 80
    assert lines[-1] == f"wrote {out}" and out.stat().st_size > 10_000
    data = json.loads(fb("show", "scenario", "ux-lane", "--json").stdout)
    assert data["family"] == "layout" and "world" in data
    assert {p["name"] for p in data["parameters"]} >= {"crossing", "wall", "follow", "distance"}


def test_picture_title_names_the_changed_parameters_in_short_lines() -> None:
    from followbench.cli.commands import TITLE_CHARS, picture_title
    from followbench.params import ParamSpec

    specs = (
        ParamSpec(name="humans", type="int", default=20, low=0, high=40),
        ParamSpec(name="follow", type="str", default="back", choices=("back", "side")),
        ParamSpec(name="after_last", type="str", default="reverse", choices=("reverse", "loop", "new_goal", "stop")),
        ParamSpec(name="grid_fraction", type="float", default=0.7, low=0.0, high=1.0),
    )
    info = {"name": "x-v1", "params": {"humans": 20, "follow": "back", "after_last": "reverse", "grid_fraction": 0.7}}
    assert picture_title(info, specs, 3) == "x-v1, seed 3, default parameters"
    info["params"] = {"humans": 33, "follow": "side", "after_last": "new_goal", "grid_fraction": 0.25}
    title = picture_title(info, specs, 12)
    assert title.replace("\n", " ") == "x-v1, seed 12: humans=33, follow=side, after_last=new_goal, grid_fraction=0.25"
    assert all(len(line) <= TITLE_CHARS for line in title.splitlines()) and "\n" in title
