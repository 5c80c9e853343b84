"""Real-robot logs: a minimal JSON or CSV schema, read into an :class:`EpisodeLog`.

Schema (docs/metrics.md, examples/real-robot-log/README.md). Units are SI: s, m, rad, m/s,
rad/s, in one world frame.

JSON: an object ::

    {"dt_s": 0.1,                      # optional; default: median of diff(t)
     "n_min_steps": 300,               # optional: N_min of the protocol (timeouts, N_max)
     "follow": {"mode": "back", "distance_m": 1.5, "side": "left"},   # optional
     "robot": {"length_m": 0.7, "width_m": 0.55},                     # optional (default: these)
     "target_radius_m": 0.3,           # optional (default 0.3)
     "termination": "completed",       # optional
     "meta": {...},                    # optional, free-form, copied into the header
     "samples": [{"t": 0.0, "x": 0.0, "y": 0.0, "theta": 0.0, "v": 0.0, "w": 0.0,
                  "target_x": 1.5, "target_y": 0.0,
                  "target_visible": true,             # optional (all samples or none)
                  "collision": false,                 # optional (all samples or none)
                  "humans": [{"id": 3, "x": 4.0, "y": 1.0, "r": 0.3}]}, ...]}   # optional

CSV: a header row with the columns ``t,x,y,theta,v,w,target_x,target_y`` and optionally
``target_visible`` and ``collision`` (1/0, true/false); other columns are ignored. Humans
cannot be given in CSV (the people-dependent metrics are then not available); the optional
top-level entries of the JSON form cannot either (use ``--n-min``).

``v`` and ``w`` are the robot's measured (odometry) speeds, the "executed" velocity.
Nothing is resampled. Bad input raises :class:`LogFormatError` naming the field and row.
"""

from __future__ import annotations

import csv
import difflib
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from followbench.episode import FORMAT, VERSION, EpisodeLog
from followbench.errors import LogFormatError
from followbench.metrics.geometry import DEFAULT_PERSON_RADIUS_M, DEFAULT_ROBOT_LENGTH_M, DEFAULT_ROBOT_WIDTH_M

REQUIRED = ("t", "x", "y", "theta", "v", "w", "target_x", "target_y")
OPTIONAL = ("target_visible", "collision")
TOP_LEVEL = ("samples", "dt_s", "n_min_steps", "follow", "robot", "target_radius_m", "termination", "meta")
#: Plausibility limits that catch wrong units (degrees, mm, km/h).
MAX_ABS_THETA_RAD = 1.5 * 2.0 * math.pi
MAX_SPEED_MPS = 10.0
MAX_ABS_W_RADPS = 4.0 * math.pi

_TRUE = {"1", "true", "yes", "t", "y"}
_FALSE = {"0", "false", "no", "f", "n"}

Where = Callable[[int, str], str]


def load_real_log(path: str | Path) -> EpisodeLog:
    """Read a real-robot log (``.json`` or ``.csv``) into an :class:`EpisodeLog`
    (``header["source"] == "real"``). Raises :class:`LogFormatError`."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".json", ".csv"):
        raise LogFormatError(f"{path}: unsupported real-robot log type {path.suffix!r} (expected .json or .csv)")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (Windows tools) is fine
    except FileNotFoundError:
        raise LogFormatError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LogFormatError(f"{path}: cannot read ({exc})") from None
    if suffix == ".json":
        return _from_json(text, str(path))
    return _from_csv(text, str(path))


# --------------------------------------------------------------------------- parsing


def _suggest(key: str, known: Sequence[str]) -> str | None:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.8)
    return close[0] if close else None


def _from_json(text: str, where: str) -> EpisodeLog:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise LogFormatError(f"{where}: not valid JSON ({exc})") from None
    except RecursionError:
        raise LogFormatError(f"{where}: not valid JSON (nested too deeply)") from None
    if not isinstance(doc, dict):
        raise LogFormatError(f"{where}: expected a JSON object with a 'samples' list, got {type(doc).__name__}")
    for key in doc:
        if key not in TOP_LEVEL:
            hint = _suggest(key, TOP_LEVEL)
            raise LogFormatError(
                f"{where}: unknown key {key!r}"
                + (f" (did you mean {hint!r}?)" if hint else "")
                + f" (known: {', '.join(TOP_LEVEL)})"
            )
    samples = doc.get("samples")
    if not isinstance(samples, list):
        raise LogFormatError(f"{where}: key 'samples' missing or not a list")
    if len(samples) < 2:
        raise LogFormatError(f"{where}: samples has {len(samples)} entries, need at least 2")
    known = REQUIRED + OPTIONAL + ("humans",)
    columns: dict[str, list[Any]] = {name: [] for name in REQUIRED + OPTIONAL}
    present = {name: 0 for name in OPTIONAL}
    for i, s in enumerate(samples):
        if not isinstance(s, dict):
            raise LogFormatError(f"{where}: samples[{i}] is not an object")
        for key in s:
            if key not in known:
                hint = _suggest(key, known)
                if hint:
                    raise LogFormatError(f"{where}: samples[{i}] has unknown field {key!r} (did you mean {hint!r}?)")
        for name in REQUIRED:
            if name not in s:
                raise LogFormatError(f"{where}: samples[{i}].{name} missing")
            columns[name].append(s[name])
        for name in OPTIONAL:
            if name in s:
                present[name] += 1
            columns[name].append(s.get(name))
    for name, count in present.items():
        if 0 < count < len(samples):
            i = columns[name].index(None)
            raise LogFormatError(f"{where}: samples[{i}].{name} missing (it is given in other samples)")

    def loc(i: int, name: str) -> str:
        return f"samples[{i}].{name}"

    humans = None
    if any("humans" in s for s in samples):
        humans = _json_humans(samples, where)
    extra = {
        k: doc[k]
        for k in ("dt_s", "n_min_steps", "follow", "robot", "target_radius_m", "termination", "meta")
        if k in doc
    }
    opt = {name: columns[name] for name in OPTIONAL if present[name]}
    return _build(where, {n: columns[n] for n in REQUIRED}, opt, loc, humans, extra)


def _json_humans(
    samples: list[dict[str, Any]], where: str
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """(ids (H,), radii (H,), positions (T, H, 2) with NaN where a person is absent)."""
    entries: list[tuple[int, int, float, float]] = []
    radius: dict[int, float] = {}
    for i, s in enumerate(samples):
        hs = s.get("humans", [])
        if not isinstance(hs, list):
            raise LogFormatError(f"{where}: samples[{i}].humans is not a list")
        for j, h in enumerate(hs):
            loc = f"samples[{i}].humans[{j}]"
            if not isinstance(h, dict):
                raise LogFormatError(f"{where}: {loc} is not an object")
            for name in ("id", "x", "y"):
                if name not in h:
                    raise LogFormatError(f"{where}: {loc}.{name} missing")
            hid = h["id"]
            if isinstance(hid, bool) or not isinstance(hid, int) or not -(2**63) <= hid < 2**63:
                raise LogFormatError(f"{where}: {loc}.id is not a 64-bit integer ({_short(hid)})")
            x = _number(h["x"], f"{where}: {loc}.x")
            y = _number(h["y"], f"{where}: {loc}.y")
            r = _number(h.get("r", DEFAULT_PERSON_RADIUS_M), f"{where}: {loc}.r")
            if not 0.0 < r < 2.0:
                raise LogFormatError(f"{where}: {loc}.r is {r:g} m, expected a radius in (0, 2) m")
            radius.setdefault(hid, r)
            entries.append((i, hid, x, y))
    ids = np.array(sorted(radius), dtype=np.int64)
    col = {hid: c for c, hid in enumerate(ids.tolist())}
    pos = np.full((len(samples), ids.shape[0], 2), np.nan)
    for i, hid, x, y in entries:
        pos[i, col[hid]] = (x, y)
    return ids, np.array([radius[h] for h in ids.tolist()]), pos


def _short(v: Any, n: int = 40) -> str:
    r = repr(v)
    return r if len(r) <= n else r[: n - 3] + "..."


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or value is None:
        raise LogFormatError(f"{what} is not a number ({value!r})")
    if isinstance(value, (dict, list)):
        raise LogFormatError(f"{what} is not a number (a {type(value).__name__})")
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise LogFormatError(f"{what} is not a number ({_short(value)})") from None
    except OverflowError:
        raise LogFormatError(f"{what} is not finite ({_short(value)})") from None
    if math.isnan(f):
        raise LogFormatError(f"{what} is NaN")
    if not math.isfinite(f):
        raise LogFormatError(f"{what} is not finite")
    return f


def _from_csv(text: str, where: str) -> EpisodeLog:
    lines = text.splitlines()
    reader = csv.reader(lines)
    try:
        head = [h.strip() for h in next(reader)]
    except StopIteration:
        raise LogFormatError(f"{where}: empty file (expected a header row {','.join(REQUIRED)})") from None
    for name in head:
        if name not in REQUIRED + OPTIONAL:
            hint = _suggest(name, REQUIRED + OPTIONAL)
            if hint and hint not in head:
                raise LogFormatError(f"{where}: unknown column {name!r} (did you mean {hint!r}?)")
    for name in REQUIRED:
        if name not in head:
            raise LogFormatError(f"{where}: column {name!r} missing")
    index = {name: head.index(name) for name in REQUIRED + OPTIONAL if name in head}
    columns: dict[str, list[Any]] = {name: [] for name in index}
    lineno: list[int] = []
    for row in reader:
        if not row or all(not c.strip() for c in row):
            continue
        i = len(lineno)
        lineno.append(reader.line_num)
        if len(row) < len(head):
            raise LogFormatError(
                f"{where}: row {i} (line {reader.line_num}) has {len(row)} columns, expected {len(head)}"
            )
        for name, c in index.items():
            columns[name].append(row[c].strip())
    if len(lineno) < 2:
        raise LogFormatError(f"{where}: {len(lineno)} data rows, need at least 2")

    def loc(i: int, name: str) -> str:
        return f"row {i} (line {lineno[i]}) column {name!r}"

    opt = {name: columns[name] for name in OPTIONAL if name in columns}
    return _build(where, {n: columns[n] for n in REQUIRED}, opt, loc, None, {})


# --------------------------------------------------------------------------- checks and build


def _floats(raw: list[Any], name: str, where: str, loc: Where) -> NDArray[np.float64]:
    out = np.empty(len(raw))
    for i, value in enumerate(raw):
        if isinstance(value, str):
            if value.strip().lower() == "nan":
                raise LogFormatError(f"{where}: {loc(i, name)} is NaN")
            if not value.strip():
                raise LogFormatError(f"{where}: {loc(i, name)} is empty")
        out[i] = _number(value, f"{where}: {loc(i, name)}")
    return out


def _bools(raw: list[Any], name: str, where: str, loc: Where) -> NDArray[np.bool_]:
    out = np.empty(len(raw), dtype=bool)
    for i, value in enumerate(raw):
        if isinstance(value, bool):
            out[i] = value
            continue
        if isinstance(value, (int, float)) and value in (0, 1):
            out[i] = bool(value)
            continue
        s = str(value).strip().lower()
        if s in _TRUE:
            out[i] = True
        elif s in _FALSE:
            out[i] = False
        else:
            raise LogFormatError(f"{where}: {loc(i, name)} is not a boolean ({value!r}; use true/false or 1/0)")
    return out


def _first(mask: NDArray[np.bool_]) -> int:
    return int(np.argmax(mask))


def _check_units(where: str, a: dict[str, NDArray[np.float64]], loc: Where) -> None:
    t = a["t"]
    bad = np.diff(t) <= 0
    if bad.any():
        i = _first(bad) + 1
        raise LogFormatError(
            f"{where}: {loc(i, 't')} is {t[i]:g} s, not after the previous sample's {t[i - 1]:g} s (time must increase)"
        )
    big = np.abs(a["theta"]) > MAX_ABS_THETA_RAD
    if big.any():
        i = _first(big)
        raise LogFormatError(
            f"{where}: {loc(i, 'theta')} is {a['theta'][i]:g}, outside +-3 pi rad (degrees? theta must be in radians)"
        )
    for name, limit, unit in (("v", MAX_SPEED_MPS, "m/s"), ("w", MAX_ABS_W_RADPS, "rad/s")):
        big = np.abs(a[name]) > limit
        if big.any():
            i = _first(big)
            raise LogFormatError(
                f"{where}: {loc(i, name)} is {a[name][i]:g}, above {limit:.3g} {unit} "
                f"(wrong units? {name} must be in {unit})"
            )
    dt = np.diff(t)
    for who, xs, ys in (("robot", "x", "y"), ("target", "target_x", "target_y")):
        speed = np.hypot(np.diff(a[xs]), np.diff(a[ys])) / dt
        big = speed > MAX_SPEED_MPS
        if big.any():
            i = _first(big) + 1
            raise LogFormatError(
                f"{where}: {loc(i, xs)} / {ys} move the {who} at {speed[i - 1]:.3g} m/s since the "
                f"previous sample, above {MAX_SPEED_MPS:g} m/s (positions must be in m)"
            )


#: Upper bounds of the top-level numbers of a JSON log (a larger value is a unit or typing error).
_HEADER_MAX = {"dt_s": 60.0, "n_min_steps": 10**7, "target_radius_m": 2.0}
#: Robot footprint dimensions must be in (0, this] m.
MAX_ROBOT_DIM_M = 10.0


def _header_number(extra: dict[str, Any], key: str, where: str, *, integer: bool = False) -> float | int | None:
    if key not in extra or extra[key] is None:
        return None
    value = _number(extra[key], f"{where}: {key}")
    if value <= 0:
        raise LogFormatError(f"{where}: {key} must be positive, got {_short(extra[key])}")
    if value > _HEADER_MAX[key]:
        raise LogFormatError(f"{where}: {key} must be at most {_HEADER_MAX[key]:g}, got {_short(extra[key])}")
    if integer:
        if not float(value).is_integer():
            raise LogFormatError(f"{where}: {key} must be an integer, got {extra[key]!r}")
        return int(value)
    return value


def _termination(extra: dict[str, Any], where: str) -> str:
    value = extra.get("termination", "completed")
    if not isinstance(value, str) or not value.strip():
        raise LogFormatError(f"{where}: termination must be a string such as 'completed', got {_short(value)}")
    return value.strip()


def _follow(follow: Any, where: str) -> dict[str, Any]:
    """The ``follow`` object: mode, distance_m in (0, 10] m, side (a valid following config)."""
    if not isinstance(follow, dict):
        raise LogFormatError(
            f"{where}: follow must be an object {{mode, distance_m, side}}, got {type(follow).__name__}"
        )
    unknown = sorted(str(k) for k in follow if k not in ("mode", "distance_m", "side"))
    if unknown:
        raise LogFormatError(f"{where}: follow has unknown key(s) {unknown} (known: mode, distance_m, side)")
    mode = follow.get("mode")
    if not isinstance(mode, str) or mode not in ("back", "side", "front"):
        raise LogFormatError(f"{where}: follow.mode must be one of back, side, front, got {_short(mode)}")
    side = follow.get("side", "left")
    if not isinstance(side, str) or side not in ("left", "right", "adaptive"):
        raise LogFormatError(f"{where}: follow.side must be one of left, right, adaptive, got {_short(side)}")
    distance = _number(follow.get("distance_m", 1.5), f"{where}: follow.distance_m")
    if not 0.0 < distance <= 10.0:
        raise LogFormatError(f"{where}: follow.distance_m must be in (0, 10] m, got {distance:g}")
    return {"mode": mode, "distance_m": distance, "side": side}


def _build(
    where: str,
    req: dict[str, list[Any]],
    opt: dict[str, list[Any]],
    loc: Where,
    humans: tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]] | None,
    extra: dict[str, Any],
) -> EpisodeLog:
    a = {name: _floats(values, name, where, loc) for name, values in req.items()}
    _check_units(where, a, loc)
    t = a["t"]
    dt = _header_number(extra, "dt_s", where)
    dt_s = float(dt) if dt is not None else float(np.median(np.diff(t)))
    header: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "source": "real",
        "dt_s": dt_s,
        "t0_s": float(t[0]),
        "termination": _termination(extra, where),
        "error": None,
        "seed": None,
        "n_min_steps": _header_number(extra, "n_min_steps", where, integer=True),
        "max_steps": None,
        "humans_recorded": humans is not None,
        "real_log": where,
    }
    robot = extra.get("robot")
    if robot is not None:
        if not isinstance(robot, dict):
            raise LogFormatError(f"{where}: robot must be an object with length_m and width_m")
        dims = {}
        for key in ("length_m", "width_m"):
            value = _number(robot.get(key), f"{where}: robot.{key}")
            if not 0.0 < value <= MAX_ROBOT_DIM_M:
                raise LogFormatError(f"{where}: robot.{key} must be in (0, {MAX_ROBOT_DIM_M:g}] m, got {value:g}")
            dims[key] = value
        header["robot"] = dims
    else:
        header["robot"] = {"length_m": DEFAULT_ROBOT_LENGTH_M, "width_m": DEFAULT_ROBOT_WIDTH_M, "assumed": True}
    if "target_radius_m" in extra:
        header["target_radius_m"] = _header_number(extra, "target_radius_m", where)
    follow = extra.get("follow")
    if follow is not None:
        header["follow"] = _follow(follow, where)
    if "meta" in extra:
        header["meta"] = extra["meta"]
    kw: dict[str, Any] = {}
    if "target_visible" in opt:
        kw["target_visible"] = _bools(opt["target_visible"], "target_visible", where, loc)
    if "collision" in opt:
        coll = _bools(opt["collision"], "collision", where, loc)
        kw["collision"] = coll
    if humans is not None:
        kw["humans_ids"], kw["humans_radii"], kw["humans_pos"] = humans
    log = EpisodeLog(
        header=header,
        t_s=t - t[0],
        robot_pose=np.column_stack((a["x"], a["y"], a["theta"])),
        robot_vel=np.column_stack((a["v"], a["w"])),
        target_pos=np.column_stack((a["target_x"], a["target_y"])),
        **kw,
    )
    log.validate(where)
    return log
