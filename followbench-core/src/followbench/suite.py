"""Experiment suites: which scenarios, parameter grids, following configurations and seeds.

A suite is a YAML file (read with ``yaml.safe_load``)::

    name: dynamic-h                     # required, a string
    description: Dynamic (H) of Table V # optional
    planners: [mpc, mpc-traj]           # optional list of planner names (the runner's default set if absent)
    compat: released                    # optional: followbench (default) or released (followbench.compat)
    seeds: 100                          # a count (seeds 0..99), a list of seeds, or {start: 1000, count: 100}
    follow:                             # optional; default back and side at 1.5 m
      - {mode: back, distance: 1.5}
      - {mode: side, distance: 1.5, side: left}
    scenarios:                          # required, a non-empty list
      - scenario: parallel              # registered name (bare names resolve to the latest version)
        params: {crowd: orca}           # fixed parameters (optional)
        grid: {humans: [5, 10, 15]}     # every combination of these values (optional)
        follow: [...]                   # optional: overrides the suite's follow list for this entry
        seeds: 10                       # optional: overrides the suite's seeds for this entry
    timeouts: {call_s: 5, episode_s: 600}   # optional wall-time limits, s (0: none; fb bench flags win)

:meth:`Suite.episodes` expands entries x grid combinations x follow configurations x seeds
into :class:`EpisodeSpec` objects (in that nesting order). The following mode, distance
and side come from ``follow``, so ``params`` and ``grid`` may not set them. Bundled
suites (the paper's experiments and ``quick``) are found by name, e.g.
``load_suite("quick")``; :func:`bundled_suites` lists them.

Errors are :class:`SuiteError` with the file and the key path, e.g.
``suite quick.yaml: scenarios[3].grid.humans: expected a list, got 5``; any YAML document,
of any shape, either parses or raises one.
"""

from __future__ import annotations

import difflib
import itertools
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from followbench.errors import FollowbenchError, ParamError
from followbench.params import MAX_SEED
from followbench.types import FollowConfig

__all__ = [
    "BUNDLED_PACKAGES",
    "EpisodeSpec",
    "ScenarioEntry",
    "SeedSelection",
    "Suite",
    "SuiteError",
    "bundled_suites",
    "load_suite",
    "parse_seed_selection",
    "parse_suite",
    "seed_slice",
]

#: Packages whose ``*.yaml`` resources are bundled suites (searched in this order).
BUNDLED_PACKAGES: tuple[str, ...] = ("followbench_scenarios.suites",)
#: Extra directories of suites, ``os.pathsep``-separated (searched before the packages).
SUITE_PATH_ENV = "FB_SUITE_PATH"

_FOLLOW_KEYS = ("follow", "distance", "side")
_TOP_KEYS = ("name", "description", "planners", "seeds", "follow", "scenarios", "timeouts", "compat")
_TIMEOUT_KEYS = ("call_s", "episode_s")
_ENTRY_KEYS = ("scenario", "params", "grid", "follow", "seeds")
DEFAULT_FOLLOW = (FollowConfig(mode="back", distance_m=1.5), FollowConfig(mode="side", distance_m=1.5))


class SuiteError(FollowbenchError, ValueError):
    """A suite file that cannot be read or is malformed; the message names the key."""


@dataclass(frozen=True, slots=True)
class EpisodeSpec:
    """One episode of a suite: scenario name, its parameters, following config, seed.

    ``params`` are (name, value) pairs without the follow parameters; use
    :meth:`scenario_params` for the complete mapping to pass to
    :func:`followbench.scenario.build_instance`.
    """

    scenario: str
    params: tuple[tuple[str, Any], ...]
    follow: FollowConfig
    seed: int

    def param_dict(self) -> dict[str, Any]:
        return dict(self.params)

    def scenario_params(self) -> dict[str, Any]:
        """``params`` plus ``follow``, ``distance`` and ``side`` from :attr:`follow`."""
        out = dict(self.params)
        out.update(follow=self.follow.mode, distance=self.follow.distance_m, side=self.follow.side)
        return out

    def label(self) -> str:
        """Short human label, e.g. ``parallel humans=5 back@1.5 seed=3``."""
        ps = " ".join(f"{k}={v}" for k, v in self.params)
        side = f"-{self.follow.side}" if self.follow.mode == "side" else ""
        return " ".join(
            x
            for x in (self.scenario, ps, f"{self.follow.mode}{side}@{self.follow.distance_m:g}", f"seed={self.seed}")
            if x
        )


@dataclass(frozen=True, slots=True)
class ScenarioEntry:
    """One ``scenarios[i]`` entry of a suite."""

    scenario: str
    params: tuple[tuple[str, Any], ...] = ()
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    follow: tuple[FollowConfig, ...] | None = None
    seeds: Sequence[int] | None = None  # a tuple, or a range for a count / {start, count}

    def combinations(self) -> Iterator[tuple[tuple[str, Any], ...]]:
        """Every parameter combination: ``params`` plus one value per grid key."""
        keys = [k for k, _ in self.grid]
        for values in itertools.product(*(v for _, v in self.grid)):
            yield self.params + tuple(zip(keys, values, strict=True))

    @property
    def n_combinations(self) -> int:
        n = 1
        for _, v in self.grid:
            n *= len(v)
        return n


#: Which of each entry's seeds to run: ``None`` all, ``N`` the first N, a ``slice`` those
#: positions of the entry's seed list (``fb bench --seeds 8:20``).
SeedSelection = int | slice | None


def seed_slice(sel: SeedSelection) -> slice | None:
    """The positions of each entry's seed list that ``sel`` selects: ``None`` (all) stays
    ``None``, ``N`` is ``slice(0, N)``, a slice (steps of 1 only) is itself. Positions, not
    seed values: ``slice(7, 8)`` is the eighth seed of each entry, so an entry with fewer seeds
    (e.g. a deterministic scene with one) has none there, and the shards ``0:8`` and ``8:20``
    of a sweep hold exactly the episodes of ``--seeds 20``, with the same keys."""
    if sel is None:
        return None
    if isinstance(sel, slice):
        if sel.step not in (None, 1):
            raise ParamError(f"seed selection {sel}: steps other than 1 are not supported")
        if (sel.start or 0) < 0 or (sel.stop is not None and sel.stop <= (sel.start or 0)):
            raise ParamError(f"seed selection {sel.start}:{sel.stop}: expected 0 <= A < B")
        return sel
    if isinstance(sel, bool) or not isinstance(sel, int) or sel < 1:
        raise ParamError(f"seed selection {sel!r}: expected N >= 1 or a slice A:B")
    return slice(0, sel)


def parse_seed_selection(text: str) -> int | slice:
    """``"N"`` (the first N seeds of each entry) or ``"A:B"`` / ``"A:"`` (its seeds at positions
    A to B - 1, or from A on; 0-based, half-open like a Python slice). Raises
    :class:`~followbench.errors.ParamError` with a one-line message otherwise."""
    t = text.strip()
    try:
        if ":" not in t:
            n = int(t)
            if n < 1:
                raise ValueError
            return n
        a, b = t.split(":")
        start = int(a) if a.strip() else 0
        stop = int(b) if b.strip() else None
    except ValueError:
        raise ParamError(
            f"seeds {text!r}: expected N (the first N seeds, N >= 1) or A:B (positions A to B-1, 0 <= A < B)"
        ) from None
    sl = slice(start, stop)
    seed_slice(sl)
    return sl


@dataclass(frozen=True, slots=True)
class Suite:
    """A parsed suite (see the module docstring for the format)."""

    name: str
    scenarios: tuple[ScenarioEntry, ...]
    seeds: Sequence[int]  # a tuple, or a range for a count / {start, count}
    follow: tuple[FollowConfig, ...] = DEFAULT_FOLLOW
    description: str = ""
    planners: tuple[str, ...] | None = None
    source: str = field(default="<suite>", compare=False)
    #: ``timeouts:`` of the file: {"call_s": ..., "episode_s": ...} as given (0: no limit).
    timeouts: tuple[tuple[str, float], ...] = ()
    #: Compatibility mode of the suite's episodes (``None``: ``followbench``; ``fb bench --compat`` wins).
    compat: str | None = None

    def episodes(self, first_seeds: SeedSelection = None) -> Iterator[EpisodeSpec]:
        """Entries x grid combinations x follow configurations x seeds (only the selected seeds
        of each entry, when ``first_seeds`` is given: ``N``, the first N of its list; a
        ``slice``, those positions of it, see :func:`seed_slice`). Lazy: nothing is built ahead."""
        sl = seed_slice(first_seeds)
        for entry in self.scenarios:
            follows = entry.follow if entry.follow is not None else self.follow
            seeds = entry.seeds if entry.seeds is not None else self.seeds
            if sl is not None:
                seeds = seeds[sl]
            for params in entry.combinations():
                # seed outside follow: back and side episodes of one seed share the crowd (and
                # so its routes and N_min), and stay next to each other for the sweep's chunks
                for seed in seeds:
                    for f in follows:
                        yield EpisodeSpec(entry.scenario, params, f, seed)

    def n_episodes(self, first_seeds: SeedSelection = None) -> int:
        """How many episodes :meth:`episodes` yields, counted without building them."""
        sl = seed_slice(first_seeds)
        n = 0
        for e in self.scenarios:
            nf = len(e.follow if e.follow is not None else self.follow)
            ns = len(e.seeds if e.seeds is not None else self.seeds)
            if sl is not None:
                ns = len(range(ns)[sl])
            n += e.n_combinations * nf * ns
        return n

    def __len__(self) -> int:
        return self.n_episodes()

    def validate(self, registry: Any = None) -> None:
        """Check every scenario name and parameter combination against the registered
        scenarios (imports them). Raises :class:`SuiteError` naming the entry."""
        from followbench.params import resolve_params
        from followbench.scenario import scenario_id

        if registry is None:
            from followbench.plugins import get_registry

            registry = get_registry()
        for i, entry in enumerate(self.scenarios):
            where = f"suite {self.source}: scenarios[{i}]"
            try:
                cls = registry.load("scenario", entry.scenario)
            except FollowbenchError as exc:
                raise SuiteError(f"{where}.scenario: {exc}") from None
            spec = tuple(getattr(cls, "params_spec", ()))
            follows = entry.follow if entry.follow is not None else self.follow
            for params in entry.combinations():
                for f in follows:
                    values = dict(params)
                    values.update(follow=f.mode, distance=f.distance_m, side=f.side)
                    values = {k: v for k, v in values.items() if k in {s.name for s in spec} or k not in _FOLLOW_KEYS}
                    try:
                        resolve_params(spec, values, owner=f"scenario {scenario_id(cls)!r}")
                    except FollowbenchError as exc:
                        raise SuiteError(f"{where}: {exc}") from None


# --------------------------------------------------------------------------- parsing


def _type_name(v: Any) -> str:
    return {
        dict: "a mapping",
        list: "a list",
        str: "a string",
        int: "an integer",
        float: "a number",
        bool: "a boolean",
        type(None): "nothing",
    }.get(type(v), type(v).__name__)


def _scalar(v: Any) -> bool:
    return isinstance(v, (str, int, float, bool))


class _Ctx:
    def __init__(self, source: str) -> None:
        self.source = source

    def err(self, path: str, msg: str) -> SuiteError:
        return SuiteError(f"suite {self.source}: {path}: {msg}" if path else f"suite {self.source}: {msg}")


def _short(v: Any, n: int = 40) -> str:
    r = repr(v)
    return r if len(r) <= n else r[: n - 3] + "..."


def _parse_seeds(ctx: _Ctx, path: str, v: Any) -> Sequence[int]:
    if isinstance(v, bool):
        raise ctx.err(path, f"expected a seed count, a list of seeds or {{start, count}}, got {v!r}")
    if isinstance(v, int):
        if v < 1:
            raise ctx.err(path, f"seed count must be >= 1, got {v}")
        if v > MAX_SEED:
            raise ctx.err(
                path, f"seed count must be at most 2^63 - 1 (a results store keeps 64-bit seeds), got {_short(v)}"
            )
        return range(v)
    if isinstance(v, list):
        if not v:
            raise ctx.err(path, "expected a non-empty list of seeds")
        out = []
        for j, s in enumerate(v):
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise ctx.err(f"{path}[{j}]", f"expected a non-negative integer seed, got {_short(s)}")
            if s > MAX_SEED:
                raise ctx.err(f"{path}[{j}]", f"seed above 2^63 - 1 (a results store keeps 64-bit seeds): {_short(s)}")
            out.append(s)
        if len(set(out)) != len(out):
            raise ctx.err(path, "seeds must be distinct")
        return tuple(out)
    if isinstance(v, dict):
        unknown = sorted(str(k) for k in set(v) - {"start", "count"})
        if unknown:
            raise ctx.err(path, f"unknown key(s) {unknown} (known: start, count)")
        start, count = v.get("start", 0), v.get("count")
        for key, val, low in (("start", start, 0), ("count", count, 1)):
            if isinstance(val, bool) or not isinstance(val, int) or not low <= val <= MAX_SEED:
                raise ctx.err(f"{path}.{key}", f"expected an integer in [{low}, 2^63 - 1], got {_short(val)}")
        if start + count - 1 > MAX_SEED:
            raise ctx.err(
                path, f"the last seed {start + count - 1} is above 2^63 - 1 (a results store keeps 64-bit seeds)"
            )
        return range(start, start + count)
    raise ctx.err(path, f"expected a seed count, a list of seeds or {{start, count}}, got {_type_name(v)}")


def _parse_follow(ctx: _Ctx, path: str, v: Any) -> tuple[FollowConfig, ...]:
    if not isinstance(v, list) or not v:
        raise ctx.err(path, f"expected a non-empty list of {{mode, distance}}, got {_type_name(v)}")
    out = []
    for j, item in enumerate(v):
        p = f"{path}[{j}]"
        if not isinstance(item, dict):
            raise ctx.err(p, f"expected a mapping {{mode, distance}}, got {_type_name(item)}")
        _string_keys(ctx, p, item)
        unknown = set(item) - {"mode", "distance", "side"}
        if unknown:
            raise ctx.err(p, f"unknown key(s) {sorted(unknown)} (known: mode, distance, side)")
        mode = item.get("mode", "back")
        if not isinstance(mode, str) or mode not in ("back", "side", "front"):
            raise ctx.err(f"{p}.mode", f"must be one of back, side, front, got {_short(mode)}")
        dist = item.get("distance", 1.5)
        if isinstance(dist, bool) or not isinstance(dist, (int, float)) or not (0.0 < dist <= 10.0):
            raise ctx.err(f"{p}.distance", f"must be a number in (0, 10] m, got {_short(dist)}")
        side = item.get("side", "left")
        if not isinstance(side, str) or side not in ("left", "right", "adaptive"):
            raise ctx.err(f"{p}.side", f"must be one of left, right, adaptive, got {_short(side)}")
        out.append(FollowConfig(mode=mode, distance_m=float(dist), side=side))  # type: ignore[arg-type]
    return tuple(out)


def _parse_entry(ctx: _Ctx, path: str, v: Any) -> ScenarioEntry:
    if isinstance(v, str):
        v = {"scenario": v}
    if not isinstance(v, dict):
        raise ctx.err(path, f"expected a mapping with a 'scenario' key, got {_type_name(v)}")
    _string_keys(ctx, path, v)
    unknown = sorted(set(v) - set(_ENTRY_KEYS))
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), _ENTRY_KEYS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ctx.err(f"{path}.{unknown[0]}", f"unknown key{hint} (known: {', '.join(_ENTRY_KEYS)})")
    name = v.get("scenario")
    if not isinstance(name, str) or not name.strip():
        raise ctx.err(f"{path}.scenario", f"expected a scenario name, got {name!r}")
    params = v.get("params") or {}
    if not isinstance(params, dict):
        raise ctx.err(f"{path}.params", f"expected a mapping, got {_type_name(params)}")
    _string_keys(ctx, f"{path}.params", params)
    for k, val in params.items():
        if k in _FOLLOW_KEYS:
            raise ctx.err(f"{path}.params.{k}", "set the following mode, distance and side with 'follow'")
        if not _scalar(val):
            raise ctx.err(f"{path}.params.{k}", f"expected a scalar, got {_type_name(val)}")
    grid = v.get("grid") or {}
    if not isinstance(grid, dict):
        raise ctx.err(f"{path}.grid", f"expected a mapping of parameter: [values], got {_type_name(grid)}")
    _string_keys(ctx, f"{path}.grid", grid)
    grid_items = []
    for k, vals in grid.items():
        p = f"{path}.grid.{k}"
        if k in _FOLLOW_KEYS:
            raise ctx.err(p, "set the following mode, distance and side with 'follow'")
        if k in params:
            raise ctx.err(p, "is also set in params")
        if not isinstance(vals, list):
            raise ctx.err(p, f"expected a list, got {_short(vals)}")
        if not vals:
            raise ctx.err(p, "expected a non-empty list")
        for j, val in enumerate(vals):
            if not _scalar(val):
                raise ctx.err(f"{p}[{j}]", f"expected a scalar, got {_type_name(val)}")
        grid_items.append((str(k), tuple(vals)))
    follow = _parse_follow(ctx, f"{path}.follow", v["follow"]) if "follow" in v else None
    seeds = _parse_seeds(ctx, f"{path}.seeds", v["seeds"]) if "seeds" in v else None
    return ScenarioEntry(
        scenario=name.strip(),
        params=tuple((str(k), val) for k, val in params.items()),
        grid=tuple(grid_items),
        follow=follow,
        seeds=seeds,
    )


def parse_suite(data: Any, source: str = "<suite>") -> Suite:
    """Validate a loaded YAML document and build the :class:`Suite`."""
    ctx = _Ctx(source)
    if not isinstance(data, dict):
        raise ctx.err("", f"expected a mapping at the top level, got {_type_name(data)}")
    _string_keys(ctx, "", data)
    unknown = sorted(set(data) - set(_TOP_KEYS))
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), _TOP_KEYS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ctx.err(str(unknown[0]), f"unknown key{hint} (known: {', '.join(_TOP_KEYS)})")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise ctx.err("name", f"expected a non-empty string, got {_short(name)}")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ctx.err("description", f"expected a string, got {_type_name(desc)}")
    planners = data.get("planners")
    if planners is not None:
        if not isinstance(planners, list) or not all(isinstance(p, str) and p for p in planners):
            raise ctx.err("planners", f"expected a list of planner names, got {_short(planners)}")
        planners = tuple(planners)
    if "seeds" not in data:
        raise ctx.err("seeds", "missing (a seed count, a list of seeds or {start, count})")
    seeds = _parse_seeds(ctx, "seeds", data["seeds"])
    follow = _parse_follow(ctx, "follow", data["follow"]) if "follow" in data else DEFAULT_FOLLOW
    compat = data.get("compat")
    if compat is not None:
        from followbench.params import COMPAT_MODES

        if compat not in COMPAT_MODES:
            raise ctx.err("compat", f"must be one of {', '.join(COMPAT_MODES)}, got {compat!r}")
    scen = data.get("scenarios")
    if not isinstance(scen, list) or not scen:
        raise ctx.err("scenarios", f"expected a non-empty list, got {_type_name(scen)}")
    entries = tuple(_parse_entry(ctx, f"scenarios[{i}]", e) for i, e in enumerate(scen))
    timeouts = _parse_timeouts(ctx, data["timeouts"]) if "timeouts" in data else ()
    return Suite(
        name=name.strip(),
        scenarios=entries,
        seeds=seeds,
        follow=follow,
        description=desc.strip(),
        planners=planners,
        source=source,
        timeouts=timeouts,
        compat=compat,
    )


def _string_keys(ctx: _Ctx, path: str, mapping: dict[Any, Any]) -> None:
    for k in mapping:
        if not isinstance(k, str):
            where = f"{path}: " if path else ""
            raise ctx.err("", f"{where}keys must be strings, got {_short(k)} ({_type_name(k)})")


def _parse_timeouts(ctx: _Ctx, v: Any) -> tuple[tuple[str, float], ...]:
    if not isinstance(v, dict):
        raise ctx.err("timeouts", f"expected a mapping {{call_s, episode_s}}, got {_type_name(v)}")
    _string_keys(ctx, "timeouts", v)
    out = []
    for k, val in v.items():
        if k not in _TIMEOUT_KEYS:
            raise ctx.err(f"timeouts.{k}", f"unknown key (known: {', '.join(_TIMEOUT_KEYS)})")
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not 0 <= val < float("inf"):
            raise ctx.err(f"timeouts.{k}", f"expected a number of seconds >= 0 (0: no limit), got {_short(val)}")
        out.append((k, float(val)))
    return tuple(out)


# --------------------------------------------------------------------------- loading


def _suite_dirs() -> list[Path]:
    return [Path(p) for p in os.environ.get(SUITE_PATH_ENV, "").split(os.pathsep) if p]


def _bundled() -> dict[str, Any]:
    """name -> resource (Path or Traversable) of every bundled suite; first wins."""
    found: dict[str, Any] = {}
    for d in _suite_dirs():
        if d.is_dir():
            for f in sorted(d.iterdir()):
                if f.suffix in (".yaml", ".yml"):
                    found.setdefault(f.stem, f)
    for pkg in BUNDLED_PACKAGES:
        try:
            root = resources.files(pkg)
        except (ModuleNotFoundError, TypeError):
            continue
        for res in sorted(root.iterdir(), key=lambda t: t.name):
            if res.name.endswith((".yaml", ".yml")):
                found.setdefault(res.name.rsplit(".", 1)[0], res)
    return found


def bundled_suites() -> list[str]:
    """Names of the suites found by :func:`load_suite` without a path."""
    return sorted(_bundled())


def load_suite(path_or_name: str | os.PathLike[str]) -> Suite:
    """Load a suite from a YAML file, or a bundled suite by name (``"quick"``)."""
    import yaml

    p = Path(path_or_name)
    text: str
    res: Any
    if p.suffix in (".yaml", ".yml") or p.exists():
        res = p
        if not p.is_file():
            raise SuiteError(f"suite {p}: no such file")
        source = p.name
        try:
            text = p.read_text(encoding="utf-8-sig")
        except OSError as exc:
            raise SuiteError(f"suite {p}: cannot read ({exc.strerror or exc})") from None
        except UnicodeDecodeError as exc:
            raise SuiteError(f"suite {p}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    else:
        name = str(path_or_name)
        found = _bundled()
        if name not in found:
            close = difflib.get_close_matches(name, list(found), n=3, cutoff=0.6)
            hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
            listing = ", ".join(sorted(found)) or "none (is followbench-scenarios installed?)"
            raise SuiteError(f"unknown suite {name!r}{hint} (bundled: {listing})")
        res = found[name]
        source = str(res.name)
        text = res.read_text(encoding="utf-8")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or (str(exc).splitlines() or ["unreadable"])[0]
        raise SuiteError(f"suite {source}: invalid YAML{where}: {problem}") from None
    except RecursionError:
        raise SuiteError(f"suite {source}: invalid YAML: nested too deeply") from None
    except (ValueError, TypeError, OverflowError) as exc:  # e.g. a timestamp out of range
        raise SuiteError(f"suite {source}: invalid YAML: {type(exc).__name__}: {exc}") from None
    try:
        return parse_suite(data, source)
    except RecursionError:
        raise SuiteError(f"suite {source}: nested too deeply") from None


def expand(suites: Sequence[Suite] | Mapping[str, Suite]) -> Iterator[EpisodeSpec]:
    """Episodes of several suites in order."""
    items = suites.values() if isinstance(suites, Mapping) else suites
    for s in items:
        yield from s.episodes()
