"""The misbehaving-planner test package: the ``fb-misbehaving`` plugin (``site/``, a fake
installed distribution) and helpers to use it in this process or in ``fb`` subprocesses.

These tests need followbench-core only (the plugin brings its own scenario).
"""

from __future__ import annotations

import importlib.metadata as md
import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from followbench import guard
from followbench.plugins import registry as registry_mod

SITE = Path(__file__).parent / "site"


def fb_env(*paths: Path | str) -> dict[str, str]:
    """The environment of an ``fb`` subprocess that sees the misbehaving plugin (and the
    fake distributions under ``paths``) besides everything installed."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([*(str(p) for p in paths), str(SITE), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep
    )
    env.pop("FB_TRACEBACK", None)
    return env


def fb(*args: str, paths: tuple[Path | str, ...] = (), timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """Run ``fb ARGS`` in a subprocess, the way a user does."""
    return subprocess.run(
        [sys.executable, "-m", "followbench.cli.main", *args],
        capture_output=True,
        text=True,
        env=fb_env(*paths),
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def write_fake_dist(root: Path, dist: str, modules: dict[str, str], entry_points: dict[str, str]) -> None:
    """A minimal installed distribution under ``root``: METADATA, entry points, modules."""
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[followbench]\n" + "".join(f"{k} = {v}\n" for k, v in entry_points.items()))
    for name, source in modules.items():
        (root / f"{name}.py").write_text(textwrap.dedent(source))


@pytest.fixture
def mb(monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """The misbehaving plugin and followbench-core in this process (discovery sees only
    them); worker processes find the plugin through ``sys.path``."""
    monkeypatch.syspath_prepend(str(SITE))

    def plugin_and_core(group: str) -> list[md.EntryPoint]:
        dists = [*md.distributions(path=[str(SITE)]), md.distribution("followbench-core")]
        return [ep for d in dists for ep in d.entry_points if ep.group == group]

    monkeypatch.setattr(registry_mod.md, "entry_points", plugin_and_core)
    registry_mod.reset_registry()
    yield SITE
    registry_mod.reset_registry()
    for name in [m for m in sys.modules if m.startswith("fb_misbehaving")]:
        del sys.modules[name]


@pytest.fixture
def cli_signals() -> Iterator[None]:
    """The CLI's signal handlers (a KeyboardInterrupt without a real Ctrl-C is then the
    code's), restored afterwards."""
    saved = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    guard.install_cli_signal_handlers()
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, saved[0])
        signal.signal(signal.SIGTERM, saved[1])
