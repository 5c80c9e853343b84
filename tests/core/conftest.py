"""Fixtures for core tests: fake installed plugins (``*.dist-info`` folders on sys.path),
as conda's test suite does, so no package has to be installed."""

from __future__ import annotations

import importlib.metadata as md
import sys
import textwrap
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from followbench.plugins import registry as registry_mod


def write_fake_dist(root: Path, dist: str, version: str, entry_points: dict[str, str], modules: dict[str, str]) -> None:
    """A minimal installed distribution: METADATA, entry_points.txt and modules."""
    info = root / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    eps = "[followbench]\n" + "".join(f"{k} = {v}\n" for k, v in entry_points.items())
    (info / "entry_points.txt").write_text(eps)
    for name, source in modules.items():
        (root / f"{name}.py").write_text(textwrap.dedent(source))


GOOD_PLUGIN = """
from followbench.plugins import hookimpl
from followbench.params import ParamSpec
from followbench.types import Command, PlanDebug

class Straight:
    name = "straight"
    version = "1.0"
    params = (ParamSpec(name="speed", type="float", default=0.5, low=0.0, high=1.5, help="m/s"),)
    def __init__(self, speed=0.5):
        self.speed = speed
    def reset(self, context, rng):
        pass
    def plan(self, obs):
        return Command(v=self.speed, w=0.0, debug=PlanDebug(mode="follow"))

@hookimpl
def followbench_register_planners(registry):
    registry.register("straight", "fb_good_plugin:Straight", summary="drives straight")
"""

BROKEN_IMPORT = """
raise ImportError("this plugin is broken on purpose")
"""

BROKEN_HOOK = """
from followbench.plugins import hookimpl

@hookimpl
def followbench_register_planners(registry):
    registry.register("halfway", "fb_broken_hook:Nothing", summary="registered before the failure")
    raise RuntimeError("hook exploded")
"""


@pytest.fixture
def fake_site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[..., Path]]:
    """Put a folder of fake distributions on sys.path; the registry is rediscovered."""
    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))

    def only_fake(group: str):  # type: ignore[no-untyped-def]
        # discovery sees the fake distributions only, whatever else is installed here
        return [ep for d in md.distributions(path=[str(site)]) for ep in d.entry_points if ep.group == group]

    monkeypatch.setattr(registry_mod.md, "entry_points", only_fake)
    registry_mod.reset_registry()

    def add(dist: str, version: str, entry_points: dict[str, str], modules: dict[str, str]) -> Path:
        write_fake_dist(site, dist, version, entry_points, modules)
        registry_mod.reset_registry()
        return site

    yield add
    registry_mod.reset_registry()
    for mod in [m for m in sys.modules if m.startswith("fb_")]:
        del sys.modules[mod]
