"""N_min and N_max of the evaluation protocol (paper Sec. III-D).

N_min is the number of 0.1 s steps the target needs to finish its route *without the
robot*, with its crowd interactions: the scenario is simulated with
``ReferenceSimulator.reset(world, seed, with_robot=False)`` until
``state.target_done``. Episodes then run N_max = 2 N_min steps when there are humans,
N_min without (the target-trajectory scenes), as in the released code.

Unlike the released code, which used one N_min per scene (the 51st value above the
median over its 100 episodes), this computes N_min per (scenario, parameters, seed), so
a seed whose crowd blocks the target longer also gets a longer episode.

Values are cached on disk in ``$FB_CACHE_DIR/nmin.json`` (default
``~/.cache/followbench/nmin.json``), keyed by a content hash of the world (without the
robot's start pose and following configuration, which do not affect a run without the
robot, so back and side episodes share one entry), the seed and :data:`NMIN_VERSION`.
Writes are atomic (temporary file + ``os.replace``) under an exclusive file lock, so
parallel workers can share the cache. ``FB_NMIN_CACHE=0`` disables it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from followbench.errors import FollowbenchError
from followbench.serialize import content_hash
from followbench.types import FollowConfig, RobotState, WorldSpec

__all__ = [
    "NMIN_VERSION",
    "NMinError",
    "cache_path",
    "compute_n_min",
    "nmin_key",
    "protocol_steps",
    "with_protocol_steps",
]

#: Bumped when the way N_min is computed changes (invalidates cached values).
NMIN_VERSION = 1
DEFAULT_LIMIT_STEPS = 5000


class NMinError(FollowbenchError):
    """The target did not finish its route without the robot within the step limit."""


#: In-process memo of the disk cache, (cache file, key) -> (file stamp, N_min): a sweep worker
#: asks for one world's N_min once per planner and following config; the file is re-read only
#: when it changed (another process wrote it, or it was edited).
_MEMO: dict[tuple[str, str], tuple[tuple[int, int] | None, int]] = {}


def _stamp(path: Path) -> tuple[int, int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size)


def cache_path() -> Path:
    """``$FB_CACHE_DIR/nmin.json`` or ``~/.cache/followbench/nmin.json``."""
    root = os.environ.get("FB_CACHE_DIR")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "followbench"
    return base / "nmin.json"


def _cache_enabled() -> bool:
    return os.environ.get("FB_NMIN_CACHE", "1").strip().lower() not in ("0", "false", "no", "off")


def _sim_version() -> str:
    try:
        from followbench.sim import simulator

        return str(getattr(simulator, "SIM_VERSION", getattr(simulator, "VERSION", "0")))
    except Exception:  # pragma: no cover - simulator missing
        return "0"


def nmin_key(world: WorldSpec, seed: int) -> str:
    """Cache key: the world without robot start, follow config, time limits and meta,
    plus the seed and the N_min/simulator versions."""
    core = replace(
        world,
        robot_start=RobotState(x=0.0, y=0.0, theta=0.0),
        follow=FollowConfig(),
        n_min_steps=None,
        time_limit_steps=None,
        meta=(),
    )
    return content_hash((core, int(seed), NMIN_VERSION, _sim_version()), length=24)


def protocol_steps(world: WorldSpec, n_min: int) -> int:
    """N_max: ``2 * n_min`` when the world has humans, ``n_min`` without."""
    return 2 * int(n_min) if world.humans else int(n_min)


def simulate_n_min(world: WorldSpec, seed: int, *, limit_steps: int = DEFAULT_LIMIT_STEPS) -> int:
    """Run the world without the robot and count the steps until the target is done."""
    from followbench.sim.simulator import ReferenceSimulator

    sim = ReferenceSimulator()
    res = sim.reset(world, seed, with_robot=False)
    if res.state.target_done:
        return 0
    for k in range(1, int(limit_steps) + 1):
        res = sim.step(0.0, 0.0)
        if res.state.target_done:
            return k
    meta = world.meta_dict()
    what = f"scenario {meta['scenario']!r} " if "scenario" in meta else ""
    raise NMinError(
        f"{what}seed {seed}: the target did not finish its route without the robot within "
        f"{limit_steps} steps ({limit_steps * world.dt_s:g} s); is its route blocked?"
    )


def compute_n_min(
    world: WorldSpec, seed: int, *, limit_steps: int = DEFAULT_LIMIT_STEPS, cache: bool | None = None
) -> int:
    """N_min of ``world`` for ``seed`` (cached on disk; see the module docstring)."""
    use_cache = _cache_enabled() if cache is None else cache
    key = nmin_key(world, seed)
    path = cache_path()
    if use_cache:
        stamp = _stamp(path)
        memo = _MEMO.get((str(path), key))
        if memo is not None and memo[0] == stamp:
            return memo[1]
        hit = _read(path).get(key)
        if isinstance(hit, dict) and isinstance(hit.get("n_min"), int):
            _MEMO[(str(path), key)] = (stamp, int(hit["n_min"]))
            return int(hit["n_min"])
    n = simulate_n_min(world, seed, limit_steps=limit_steps)
    if use_cache:
        meta = world.meta_dict()
        entry = {"n_min": n, "scenario": meta.get("scenario"), "version": meta.get("version"), "seed": int(seed)}
        with contextlib.suppress(OSError):
            _update(path, key, entry)
        _MEMO[(str(path), key)] = (_stamp(path), n)
    return n


def with_protocol_steps(world: WorldSpec, seed: int, **kw: Any) -> WorldSpec:
    """``world`` with ``n_min_steps`` and ``time_limit_steps`` (N_max) filled in."""
    n = world.n_min_steps if world.n_min_steps is not None else compute_n_min(world, seed, **kw)
    return replace(world, n_min_steps=n, time_limit_steps=protocol_steps(world, n))


# --------------------------------------------------------------------------- cache file


def _read(path: Path) -> dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return {}
    entries = data.get("entries") if isinstance(data, dict) else None
    return entries if isinstance(entries, dict) else {}


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = path.with_name(path.name + ".lock")
    with open(lock, "a+") as fh:
        try:
            import fcntl

            fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - Windows: atomic replace only
            pass
        try:
            yield
        finally:
            with contextlib.suppress(Exception):
                import fcntl

                fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _update(path: Path, key: str, entry: dict[str, Any]) -> None:
    with _locked(path):
        entries = _read(path)
        entries[key] = entry
        fd, tmp = tempfile.mkstemp(prefix=".nmin-", suffix=".json", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(
                    {"format": "followbench.nmin", "version": NMIN_VERSION, "entries": entries},
                    fh,
                    sort_keys=True,
                    indent=0,
                )
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
