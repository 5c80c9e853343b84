"""Test sessions: each package alone, all together, lint, typecheck, benchmarks.

Run everything CI runs with ``nox`` (the default sessions: tests, integration, lint,
typecheck, docs). Other sessions: ``nox -s slow`` (exhaustive scenario checks), ``nox -s bench``
(benchmarks, prints our figures beside the reference ones), ``nox -s ray`` (Ray executor on a
local 2-CPU instance).
"""

from __future__ import annotations

import functools
import os
import shutil
from collections.abc import Callable
from typing import Any

import nox

nox.options.default_venv_backend = "venv"  # pip, not uv: torch==2.13.0 comes from local disk
nox.options.download_python = "never"
nox.options.reuse_venv = "yes"
nox.options.sessions = ["tests", "integration", "lint", "typecheck", "docs"]

CONSTRAINTS = ("-c", "constraints.txt")
TEST_DEPS = ("pytest>=7", "hypothesis>=6")

# package folder -> (its in-repo dependencies, its test folder(s), space-separated)
PACKAGES = {
    # tests/misbehaving: a plugin whose planners misbehave on purpose (needs core only)
    "core": (("followbench-core",), "tests/core tests/misbehaving"),
    "planners": (("followbench-core", "followbench-planners"), "tests/planners"),
    "scenarios": (("followbench-core", "followbench-scenarios"), "tests/scenarios"),
}
ALL_DISTS = ("followbench-core", "followbench-planners", "followbench-scenarios")

GUARD = """
import importlib.metadata as md, sys
allowed = set(sys.argv[1].split(","))
found = sorted({d.metadata["Name"] for d in md.distributions() if (d.metadata["Name"] or "").startswith("followbench")})
extra = [d for d in found if d not in allowed]
if extra:
    sys.exit(f"guard: unexpected followbench distributions installed: {extra} (allowed: {sorted(allowed)})")
print("guard: installed followbench distributions:", found)
"""


# extras every session installs with a package (torch: the rl and adap-rpf planners; from local
# disk through constraints.txt)
EXTRAS = {"followbench-planners": "[torch]"}


def _lean(func: Callable[..., None]) -> Callable[..., None]:
    """With FB_NOX_DISCARD_VENVS=1 a session's virtualenv is removed when the session ends (pass or
    fail), so a whole ``nox`` run needs the disk of its largest session (about 1.7 GB, the ones with
    torch) instead of all of them together (about 6.5 GB). ``.ci/run`` sets it; by default the
    virtualenvs are kept and reused (``reuse_venv``)."""

    @functools.wraps(func)
    def run(session: nox.Session, *args: Any, **kwargs: Any) -> None:
        try:
            func(session, *args, **kwargs)
        finally:
            location = getattr(session.virtualenv, "location", None)
            if os.environ.get("FB_NOX_DISCARD_VENVS") == "1" and location and os.path.isdir(location):
                shutil.rmtree(location, ignore_errors=True)

    return run


def _install(session: nox.Session, *paths: str) -> None:
    session.install(*CONSTRAINTS, *TEST_DEPS)
    session.install(*CONSTRAINTS, *(f"./{p}{EXTRAS.get(p, '')}" for p in paths))


@nox.session
@nox.parametrize("package", list(PACKAGES))
@_lean
def tests(session: nox.Session, package: str) -> None:
    """One package alone, installed non-editable with only its in-repo dependencies."""
    dists, folder = PACKAGES[package]
    _install(session, *dists)
    session.run("python", "-c", GUARD, ",".join(dists))
    session.run("pytest", *folder.split(), *session.posargs)


@nox.session
@_lean
def integration(session: nox.Session) -> None:
    """Everything plus the example plugins, installed the way a user installs them."""
    _install(session, *ALL_DISTS, "examples/followbench-myplanner", "examples/followbench-scenarios-example")
    session.install(*CONSTRAINTS, "gymnasium>=1.0")  # followbench-core[rl]: the Gymnasium environment's tests
    session.run("python", "-c", GUARD, ",".join((*ALL_DISTS, "followbench-myplanner", "followbench-scenarios-example")))
    session.run("fb", "list", "plugins", "--json", silent=True)
    session.run(
        "pytest",
        "tests/integration",
        "examples/followbench-myplanner/tests",
        "examples/followbench-scenarios-example/tests",
        *session.posargs,
    )


@nox.session
@_lean
def ray(session: nox.Session) -> None:
    """Ray executor on a local 2-CPU Ray instance (dashboard off, usage stats off; nothing leaves the machine)."""
    session.install(*CONSTRAINTS, *TEST_DEPS)
    session.install(
        *CONSTRAINTS, "./followbench-core[ray]", "./followbench-scenarios", "./examples/followbench-myplanner"
    )
    session.run(
        "pytest",
        "tests/ray",
        *session.posargs,
        env={"RAY_USAGE_STATS_ENABLED": "0", "RAY_DISABLE_DOCKER_CPU_WARNING": "1"},
    )


@nox.session
@_lean
def lint(session: nox.Session) -> None:
    session.install("ruff==0.17.7")  # pinned: formatting must not change under CI
    session.run("ruff", "check", ".")
    session.run("ruff", "format", "--check", ".")


@nox.session
@_lean
def typecheck(session: nox.Session) -> None:
    _install(session, *ALL_DISTS)
    session.install("mypy==2.4.1")  # pinned: new releases add checks
    session.install(*CONSTRAINTS, "gymnasium>=1.0")  # followbench.rl is checked against its real types
    session.run(
        "mypy",
        "followbench-core/src/followbench",
        "followbench-planners/src/followbench_planners",
        "followbench-scenarios/src/followbench_scenarios",
    )


# The documentation site's tools, pinned with the packages whose changes alter what the build
# accepts or warns about (docutils, the Markdown parser, Pygments).
DOCS_DEPS = (
    "sphinx==9.0.4",
    "myst-parser==5.2.0",
    "furo==2025.12.19",
    "docutils==0.22.4",
    "markdown-it-py==4.3.0",
    "mdit-py-plugins==0.7.0",
    "pygments==2.21.0",
)


@nox.session
@_lean
def docs(session: nox.Session) -> None:
    """The documentation site: every page of docs/ (MyST Markdown) and the API reference
    generated from core's docstrings (autodoc), built with warnings as errors, so that a broken
    link or anchor, a page left out of the index or a docstring that does not parse fails.
    Output: build/docs/html/index.html. New pages need no configuration (docs/index.md picks
    them up by pattern)."""
    session.install(*CONSTRAINTS, "./followbench-core")
    session.install(*CONSTRAINTS, *DOCS_DEPS)
    # -E: read every page afresh, so an unchanged page's warnings are not hidden by the cache
    session.run("sphinx-build", "-W", "--keep-going", "-E", "-q", "-b", "html", "docs", "build/docs/html")


@nox.session
@_lean
def slow(session: nox.Session) -> None:
    """Exhaustive checks (every scenario x every Table V value x 100 seeds, long ORCA runs)."""
    _install(session, *ALL_DISTS)
    session.install("pyrvo")
    session.run("pytest", "tests", "-m", "slow", *session.posargs)


#: benchmarks/ scripts the bench session runs, in this order (one per line: each family adds its own)
BENCH_SCRIPTS = (
    "bench_simulator.py",
    "bench_crowd.py",
    "bench_planners.py",
    "bench_sweep.py",
    "bench_render.py",
    "bench_adap_rpf.py",
    "bench_rl.py",
    "bench_bso_hfc.py",
    "bench_mpc.py",
)


@nox.session
@_lean
def bench(session: nox.Session) -> None:
    """Benchmarks: simulator, crowd, planners, sweeps. Prints ours beside the reference.

    The reference simulator, IR-SIM 2.12.0 (the one the paper extends), gets a virtualenv of
    its own under the session's tmp folder (it brings its own pins; created once, reused),
    and bench_simulator.py times it on the same world in the same run."""
    _install(session, *ALL_DISTS, "examples/followbench-myplanner")
    session.install("pyrvo", "pytest-benchmark")
    # bench_adap_rpf.py times our batched MPPI against pytorch-mppi's (the released Adap-RPF's solver)
    session.install(*CONSTRAINTS, "pytorch-mppi==0.9.1")
    irsim = _irsim_python(session)
    # the original RDA solver (bench_mpc.py times it on the same problems): not on PyPI; with FB_RDA_SRC set to a
    # checkout of hanruihua/RDA-planner, its dependencies (cvxpy 1.5.2, pathos) get a virtualenv of their own
    rda_src = os.environ.get("FB_RDA_SRC")
    rda = ("--rda-src", rda_src, "--rda-python", _rda_python(session)) if rda_src else ()
    session.install(*CONSTRAINTS, "imageio>=2.31", "imageio-ffmpeg>=0.4")  # followbench-core[render]: MP4 replays
    for script in BENCH_SCRIPTS:
        extra = ("--irsim-python", irsim) if script == "bench_simulator.py" else ()
        extra = rda if script == "bench_mpc.py" else extra
        session.run("python", f"benchmarks/{script}", *extra, *session.posargs)


def _rda_python(session: nox.Session) -> str:
    """The interpreter of the original RDA solver's virtualenv (cvxpy 1.5.2 + pathos, created on first use)."""
    from pathlib import Path

    venv = Path(session.create_tmp()) / "rda-venv"
    python = venv / "bin" / "python"
    if not python.exists():
        session.run("python", "-m", "venv", str(venv))
        session.run(str(python), "-m", "pip", "install", "-q", "cvxpy==1.5.2", "pathos", external=True)
    return str(python)


def _irsim_python(session: nox.Session) -> str:
    """The interpreter of the IR-SIM reference virtualenv (created on first use)."""
    from pathlib import Path

    venv = Path(session.create_tmp()) / "irsim-venv"
    python = venv / "bin" / "python"
    if not python.exists():
        session.run("python", "-m", "venv", str(venv))
        session.run(str(python), "-m", "pip", "install", "-q", "ir-sim==2.12.0", "pyrvo", external=True)
    return str(python)
