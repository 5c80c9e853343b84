"""Class 5, fuzzed: for any suite YAML, episode log or real-robot log, ``fb`` either
succeeds or exits 2 with one line ``error: ...``; never a traceback, never another code.

Each input is written to a file and given to the real command (``fb bench --dry-run``,
``fb evaluate --json``) in this process. Inputs start from a valid file and break it: keys
of any type, huge numbers, NaN and infinities, nulls, deep nesting, byte-order marks,
undecodable bytes, missing arrays, wrong dtypes and shapes, empty arrays, headers that
are not objects. The default run tries 50 inputs of each kind; ``nox -s slow`` (``-m slow``)
tries 2000 of each.
"""

from __future__ import annotations

import io
import json
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from followbench.cli.main import cli
from followbench.plugins import registry as registry_mod
from followbench.runner import run_episode

from .doubles import FakeSimulator, tiny_world
from .test_sweep import TOY_SUITE, install_toy

FAST = settings(
    max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
DEEP = settings(
    max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)


@pytest.fixture
def toy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    # sweeps above 10,000 jobs take the refusal path (the real bound, 2,000,000 jobs, is
    # legitimate but slow to build for a fuzz example)
    monkeypatch.setattr("followbench.bench.sweep.MAX_JOBS", 10_000)
    yield install_toy(tmp_path / "site", monkeypatch)
    registry_mod.reset_registry()
    sys.modules.pop("fb_bench_toy", None)


def assert_clean(res: Any, what: str) -> None:
    """Success, or exit 2 with exactly one line ``error: ...`` on stderr; nothing else."""
    exc = res.exception
    assert exc is None or isinstance(exc, SystemExit), f"{what}: {type(exc).__name__}: {exc}"
    assert res.exit_code in (0, 2), f"{what}: exit {res.exit_code}: {res.stderr}"
    assert "Traceback" not in res.output
    if res.exit_code == 2:
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), f"{what}: {res.stderr!r}"


# ---------------------------------------------------------------------- values of every shape

HUGE = st.sampled_from([10**30, -(10**30), 2**63, 2**64 + 1, 10**400, 1e308, -1e308])
SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | HUGE
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
)
KEYS = st.sampled_from(
    [
        *("name", "seeds", "scenarios", "scenario", "params", "grid", "follow", "mode", "distance", "side"),
        *("planners", "start", "count", "humans", "timeouts", "call_s", "episode_s", "description", "length", "gain"),
    ]
)


def values(keys: Any = KEYS) -> Any:
    return st.recursive(
        SCALARS,
        lambda inner: (
            st.lists(inner, max_size=4)
            | st.dictionaries(keys | st.integers() | st.booleans() | st.none() | st.floats(), inner, max_size=4)
        ),
        max_leaves=12,
    )


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


def _replace(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    out = dict(doc) if isinstance(doc, dict) else list(doc)
    out[path[0]] = _replace(doc[path[0]], path[1:], value)
    return out


@st.composite
def broken(draw: Any, base: Any, keys: Any = KEYS) -> Any:
    """``base`` with one value (anywhere, the whole document included) replaced, or one
    key dropped or added, or left valid."""
    paths = list(_paths(base))
    path = draw(st.sampled_from(paths))
    action = draw(st.sampled_from(["replace", "replace", "drop", "add", "keep"]))
    if action == "replace":
        return _replace(base, path, draw(values(keys)))
    target = base
    for p in path:
        target = target[p]
    if action == "drop" and path:
        parent = base
        for p in path[:-1]:
            parent = parent[p]
        if isinstance(parent, dict):
            return _replace(base, path[:-1], {k: v for k, v in parent.items() if k != path[-1]})
    if action == "add" and isinstance(target, dict):
        return _replace(base, path, {**target, draw(keys | st.text(max_size=6)): draw(values(keys))})
    return base


# ---------------------------------------------------------------------- suite YAML

SUITE = {**TOY_SUITE, "seeds": 2, "timeouts": {"call_s": 5, "episode_s": 60}}


@st.composite
def suite_files(draw: Any) -> bytes:
    kind = draw(st.sampled_from(["broken", "broken", "broken", "value", "text", "bytes", "deep"]))
    if kind == "text":
        return draw(st.text(max_size=200)).encode("utf-8")
    if kind == "bytes":
        return draw(st.binary(max_size=200))
    if kind == "deep":
        n = draw(st.integers(min_value=50, max_value=50000))
        return ("a: " + "[" * n + "]" * n).encode()
    doc = draw(broken(SUITE)) if kind == "broken" else draw(values())
    try:
        text = yaml.safe_dump(doc, allow_unicode=True)
    except (yaml.YAMLError, RecursionError, ValueError):
        text = repr(doc)
    prefix = draw(st.sampled_from(["", "\ufeff"]))
    return (prefix + text).encode("utf-8")


def _fuzz_suite(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(data)
    res = CliRunner().invoke(cli, ["bench", str(path), "--dry-run", "--json", "--store", str(tmp_path / "none.sqlite")])
    assert_clean(res, f"suite {data[:300]!r}")


@FAST
@given(data=suite_files())
def test_fuzz_suite_yaml(toy: Path, tmp_path: Path, data: bytes) -> None:
    _fuzz_suite(tmp_path, data)


@pytest.mark.slow
@DEEP
@given(data=suite_files())
def test_fuzz_suite_yaml_deep(toy: Path, tmp_path: Path, data: bytes) -> None:
    _fuzz_suite(tmp_path, data)


def test_the_valid_suite_succeeds(toy: Path, tmp_path: Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text(yaml.safe_dump(SUITE))
    res = CliRunner().invoke(cli, ["bench", str(path), "--dry-run", "--json", "--store", str(tmp_path / "x.sqlite")])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["episodes"] == 2 * 2 * 2


# ---------------------------------------------------------------------- episode logs

_BASE_LOG: dict[str, Any] = {}


def base_log() -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The header and arrays of a real (short) episode log."""
    if not _BASE_LOG:
        log = run_episode(_Pursue(), tiny_world(n_humans=2, steps=12), 0, simulator=FakeSimulator())
        header = json.loads(json.dumps(log.header, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
        _BASE_LOG.update(header=header, arrays=log.arrays())
    return _BASE_LOG["header"], _BASE_LOG["arrays"]


class _Pursue:
    def reset(self, context: Any, rng: Any) -> None:
        pass

    def plan(self, obs: Any) -> Any:
        from followbench.types import Command, PlanDebug

        path = np.array([[obs.robot.x, obs.robot.y], [obs.robot.x + 1.0, obs.robot.y]])
        return Command(v=1.0, w=0.1, debug=PlanDebug(mode="follow", path=path))


DTYPES = st.sampled_from([np.float64, np.int64, np.uint64, np.bool_, np.int8, np.complex128, "U3", "S3", np.float32])


@st.composite
def arrays(draw: Any) -> np.ndarray:
    dtype = draw(DTYPES)
    shape = tuple(draw(st.lists(st.integers(min_value=0, max_value=4), max_size=3)))
    n = math.prod(shape) if shape else 1
    fill = draw(st.sampled_from(["zeros", "ones", "nan", "huge", "random"]))
    if np.dtype(dtype).kind in "US":
        return np.full(shape, "ab", dtype=dtype)
    base = np.zeros(n)
    if fill == "ones":
        base = np.ones(n)
    elif fill == "nan":
        base = np.full(n, np.nan)
    elif fill == "huge":
        base = np.full(n, 1e300)
    elif fill == "random":
        base = np.array(draw(st.lists(st.floats(-1e6, 1e6), min_size=n, max_size=n)) or [0.0])[:n]
    with np.errstate(all="ignore"):
        if np.dtype(dtype).kind in "iu":
            base = np.nan_to_num(base, nan=0, posinf=0, neginf=0).clip(-1e9, 1e9)
        return base.astype(dtype).reshape(shape)


@st.composite
def episode_files(draw: Any) -> bytes:
    header, arrays_ = base_log()
    members: dict[str, Any] = dict(arrays_)
    kind = draw(st.sampled_from(["member", "member", "drop", "header", "header_value", "unknown", "bytes", "truncate"]))
    header_text: Any = json.dumps(header)
    if kind == "member":
        members[draw(st.sampled_from(sorted(members)))] = draw(arrays())
    elif kind == "drop":
        members.pop(draw(st.sampled_from(sorted(members))))
    elif kind == "header":
        header_text = json.dumps(draw(broken(header, st.sampled_from(sorted(header)))))
    elif kind == "header_value":
        header_text = draw(st.sampled_from([np.array([1, 2]), np.array(b"{}"), np.array(3.5), "not json", "[]"]))
    elif kind == "unknown":
        members["extra"] = np.zeros(3)
    buf = io.BytesIO()
    np.savez(buf, header=np.array(header_text) if isinstance(header_text, str) else header_text, **members)
    data = buf.getvalue()
    if kind == "bytes":
        return draw(st.binary(max_size=300))
    if kind == "truncate":
        return data[: draw(st.integers(min_value=0, max_value=len(data)))]
    return data


def _fuzz_log(tmp_path: Path, data: bytes, suffix: str) -> None:
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(data)
    res = CliRunner().invoke(cli, ["evaluate", str(path), "--json"])
    assert_clean(res, f"log {data[:200]!r}")
    if res.exit_code == 0:
        json.loads(res.stdout)


@FAST
@given(data=episode_files())
def test_fuzz_episode_logs(tmp_path: Path, data: bytes) -> None:
    _fuzz_log(tmp_path, data, ".npz")


@pytest.mark.slow
@DEEP
@given(data=episode_files())
def test_fuzz_episode_logs_deep(tmp_path: Path, data: bytes) -> None:
    _fuzz_log(tmp_path, data, ".npz")


# ---------------------------------------------------------------------- real-robot logs


def _sample(t: float) -> dict[str, Any]:
    return {
        "t": t,
        "x": t,
        "y": 0.0,
        "theta": 0.0,
        "v": 1.0,
        "w": 0.0,
        "target_x": 1.5 + t,
        "target_y": 0.0,
        "target_visible": True,
        "collision": False,
        "humans": [{"id": 1, "x": 4.0, "y": 1.0 + t, "r": 0.3}],
    }


REAL = {
    "dt_s": 0.1,
    "n_min_steps": 10,
    "follow": {"mode": "back", "distance_m": 1.5, "side": "left"},
    "robot": {"length_m": 0.7, "width_m": 0.55},
    "target_radius_m": 0.3,
    "termination": "completed",
    "meta": {"robot": "test"},
    "samples": [_sample(0.1 * i) for i in range(4)],
}
REAL_KEYS = st.sampled_from(sorted({*REAL, *_sample(0.0), "id", "r", "mode", "distance_m", "side", "length_m"}))
CSV_COLUMNS = ["t", "x", "y", "theta", "v", "w", "target_x", "target_y", "target_visible", "collision"]


@st.composite
def real_files(draw: Any) -> tuple[bytes, str]:
    kind = draw(st.sampled_from(["json", "json", "json", "deep", "csv", "csv", "bytes"]))
    bom = draw(st.sampled_from(["", "\ufeff"]))
    if kind == "bytes":
        return draw(st.binary(max_size=300)), draw(st.sampled_from([".json", ".csv"]))
    if kind == "deep":
        n = draw(st.integers(min_value=10, max_value=100000))
        return ('{"samples": ' + "[" * n + "]" * n + "}").encode(), ".json"
    if kind == "json":
        doc = draw(broken(REAL, REAL_KEYS))
        try:
            text = json.dumps(doc)
        except (ValueError, RecursionError):
            text = repr(doc)
        return (bom + text).encode("utf-8"), ".json"
    cols = draw(st.lists(st.sampled_from([*CSV_COLUMNS, "extra", "tt", ""]), min_size=0, max_size=12))
    if draw(st.booleans()):
        cols = CSV_COLUMNS[:8] + cols
    cell = st.sampled_from(["0", "1", "0.1", "-3", "nan", "inf", "1e400", "", "true", "x", "9" * 400, "2,3"])
    rows = draw(st.lists(st.lists(cell, min_size=0, max_size=len(cols) + 1), max_size=5))
    good = [[f"{0.1 * i:g}", f"{0.1 * i:g}", "0", "0", "1", "0", f"{1.5 + 0.1 * i:g}", "0"] for i in range(3)]
    lines = [",".join(cols)] + [",".join(r) for r in (good if draw(st.booleans()) else []) + rows]
    return (bom + draw(st.sampled_from(["\n", "\r\n"])).join(lines)).encode("utf-8"), ".csv"


@FAST
@given(data=real_files())
def test_fuzz_real_robot_logs(tmp_path: Path, data: tuple[bytes, str]) -> None:
    _fuzz_log(tmp_path, *data)


@pytest.mark.slow
@DEEP
@given(data=real_files())
def test_fuzz_real_robot_logs_deep(tmp_path: Path, data: tuple[bytes, str]) -> None:
    _fuzz_log(tmp_path, *data)


def test_the_valid_logs_succeed(tmp_path: Path) -> None:
    path = tmp_path / "real.json"
    path.write_text(json.dumps(REAL))
    res = CliRunner().invoke(cli, ["evaluate", str(path), "--json"])
    assert res.exit_code == 0, res.output
    header, members = base_log()
    buf = io.BytesIO()
    np.savez(buf, header=np.array(json.dumps(header)), **members)
    (tmp_path / "sim.npz").write_bytes(buf.getvalue())
    res = CliRunner().invoke(cli, ["evaluate", str(tmp_path / "sim.npz"), "--json"])
    assert res.exit_code == 0, res.output
