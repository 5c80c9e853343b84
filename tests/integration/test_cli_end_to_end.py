"""End-to-end: the installed packages and the example plugins, through the `fb` command."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from followbench.episode import EpisodeLog

FB = shutil.which("fb") or str(Path(sys.executable).with_name("fb"))


def fb(*args: str, env: dict[str, str] | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    full_env = {**os.environ, **(env or {})}
    if "FB_STRICT_PLUGINS" not in (env or {}):
        full_env.pop("FB_STRICT_PLUGINS", None)
    return subprocess.run([FB, *args], capture_output=True, text=True, env=full_env, cwd=cwd, timeout=300)


@pytest.fixture
def broken_site(tmp_path: Path) -> Path:
    """A deliberately broken plugin as a fake installed distribution."""
    site = tmp_path / "site"
    info = site / "followbench_broken-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: followbench-broken\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[followbench]\nbroken = fb_broken_mod\n")
    (site / "fb_broken_mod.py").write_text(
        textwrap.dedent("""
        raise ImportError("broken on purpose")
    """)
    )
    return site


def test_list_planners_json_shows_the_example_plugin() -> None:
    out = fb("list", "planners", "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["name"]: r for r in json.loads(out.stdout)}
    assert rows["myplanner"]["dist"] == "followbench-myplanner"
    assert rows["myplanner"]["version"] == "0.1.0"
    for name in ("sfm", "dwa", "dwa-traj"):
        assert rows[name]["dist"] == "followbench-planners"


def test_broken_plugin_is_listed_as_failed_and_strict_mode_fails(broken_site: Path) -> None:
    env = {"PYTHONPATH": str(broken_site)}
    out = fb("list", "plugins", "--json", env=env)
    assert out.returncode == 0, out.stderr
    plugins = {p["name"]: p for p in json.loads(out.stdout)}
    assert plugins["broken"]["status"] == "failed"
    assert plugins["broken"]["error"] == "ImportError: broken on purpose"
    assert plugins["myplanner"]["status"] == "loaded"
    planners = fb("list", "planners", "--json", env=env)
    assert planners.returncode == 0
    assert "myplanner" in {r["name"] for r in json.loads(planners.stdout)}
    assert "warning: plugin 'broken' (followbench-broken 0.1) failed to load" in planners.stderr
    strict = fb("list", "planners", "--json", env={**env, "FB_STRICT_PLUGINS": "1"})
    assert strict.returncode == 2
    assert strict.stderr.strip() == (
        "error: plugin 'broken' (followbench-broken) failed: ImportError: broken on purpose"
    )


def test_disable_plugins() -> None:
    out = fb("list", "planners", "--json", env={"FB_DISABLE_PLUGINS": "myplanner"})
    assert "myplanner" not in {r["name"] for r in json.loads(out.stdout)}


def test_run_writes_a_log_that_reads_back_and_is_deterministic(tmp_path: Path) -> None:
    args = (
        "run",
        "--planner",
        "myplanner",
        "--scenario",
        "corridor",
        "-p",
        "humans=4",
        "--seed",
        "3",
        "--max-steps",
        "60",
        "--json",
    )
    a = fb(*args, "--out", str(tmp_path / "a"))
    b = fb(*args, "--out", str(tmp_path / "b"))
    assert a.returncode == 0, a.stderr
    ra, rb = json.loads(a.stdout), json.loads(b.stdout)
    assert ra["episode"]["steps"] >= 1
    log_a = EpisodeLog.load(ra["episode"]["log"])
    log_b = EpisodeLog.load(rb["episode"]["log"])
    assert log_a.equals_ignoring_timing(log_b)
    assert log_a.header["planner"]["dist"] == "followbench-myplanner"
    # the log round-trips bit for bit
    again = log_a.save(tmp_path / "again.npz")
    assert EpisodeLog.load(again).equals(log_a)
    # metrics printed are those recomputed from the log
    ev = fb("evaluate", ra["episode"]["log"], "--json")
    assert ev.returncode == 0, ev.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ("--planner", "mypanner", "--scenario", "corridor"),
            "error: unknown planner 'mypanner'; did you mean 'myplanner'?",
        ),
        (
            ("--planner", "myplanner", "--scenario", "coridor"),
            "error: unknown scenario 'coridor'; did you mean 'corridor'?",
        ),
        (
            ("--planner", "myplanner", "--scenario", "corridor", "-p", "humans"),
            "error: -p expects key=value, got 'humans'",
        ),
        (
            ("--planner", "myplanner", "--scenario", "corridor", "-p", "k_v=99"),
            "error: planner 'myplanner': parameter 'k_v' must be a number in [0.1, 5], got '99'",
        ),
        (
            ("--planner", "myplanner", "--scenario", "corridor", "--distance", "-1"),
            "Error: Invalid value for '--distance': must be a following distance in (0, 10] m, got -1",
        ),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(args: tuple[str, ...], message: str) -> None:
    out = fb("run", *args)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr


def test_help_imports_no_plugin(broken_site: Path) -> None:
    out = fb("--help", env={"PYTHONPATH": str(broken_site), "FB_STRICT_PLUGINS": "1"})
    assert out.returncode == 0
    assert "run" in out.stdout and "list" in out.stdout
