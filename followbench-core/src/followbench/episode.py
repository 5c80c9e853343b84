"""The episode log: what happened in one episode, as arrays plus a JSON header.

File format ``followbench.episode`` version 1 (see docs/episode-log.md): a NumPy ``.npz``
archive (readable with numpy alone, ``allow_pickle=False``) whose member ``header`` is a
0-d unicode array holding a JSON object, and whose other members are the arrays below.

Time base. ``T = n_steps + 1`` state samples at ``t_k = k * dt`` (``k = 0`` is the
initial state, after reset); ``n_steps`` per-step entries (the command computed from
the observation at ``t_k`` and applied over ``[t_k, t_{k+1})``, its wall time, ...).

=====================  ==========  ====================================================
array                  shape       meaning
=====================  ==========  ====================================================
t_s                    (T,)        time of each sample
robot_pose             (T, 3)      x, y, theta (world frame)
robot_vel              (T, 2)      executed v (m/s), w (rad/s) over the step ending here
target_pos             (T, 2)      target centre
target_vel             (T, 2)      target velocity
target_visible         (T,)        bool; optional (real-robot logs may not have it)
target_visible_frac    (T,)        unoccluded fraction of the target's angular extent
humans_ids             (H,)        ids of the other people
humans_radii           (H,)        their radii
humans_pos             (T, H, 2)   positions; optional
humans_vel             (T, H, 2)   velocities; optional
humans_visible         (T, H)      bool; optional
collision              (T,)        bool: the footprint touched something at sample k
collision_kind         (T,)        int8: 0 none, 1 obstacle, 2 human, 3 target
collision_index        (T,)        index of the obstacle or human (-1: target / none)
cmd                    (n, 2)      command the planner returned (v, w)
cmd_clipped            (n,)        bool: the base clipped it to its limits
plan_time_s            (n,)        wall time of the plan() call
planner_mode           (n,)        planner's own label (follow, search, ...)
path_offsets           (n + 1,)    planned path of step i is path_points[o[i]:o[i+1]]
path_points            (P, 2)      concatenated planned paths (world frame)
=====================  ==========  ====================================================

The header holds: ``format``, ``version``, ``dt_s``, ``termination`` (completed |
collision | lost | planner_error | timeout), ``error`` (text or null), ``seed``,
``planner`` / ``scenario`` (name, version, params, distribution), ``follow``, ``robot``
(spec), ``n_min_steps``, ``max_steps``, ``world`` (the WorldSpec as JSON), ``versions``
and ``source`` (``sim`` or ``real``).
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from followbench.errors import LogFormatError

FORMAT = "followbench.episode"
VERSION = 1

COLLISION_KINDS = {"none": 0, "obstacle": 1, "human": 2, "target": 3}
COLLISION_NAMES = {v: k for k, v in COLLISION_KINDS.items()}

_REQUIRED = ("t_s", "robot_pose", "robot_vel", "target_pos")
#: Every member of the file: (dtype kind it is read as, number of dimensions). ``f``
#: float64 (from any real or integer dtype), ``i`` int64 (integers, or integral floats),
#: ``b`` bool (bools, or integers 0/1), ``U`` text.
_MEMBERS: dict[str, tuple[str, int]] = {
    "t_s": ("f", 1),
    "robot_pose": ("f", 2),
    "robot_vel": ("f", 2),
    "target_pos": ("f", 2),
    "target_vel": ("f", 2),
    "target_visible": ("b", 1),
    "target_visible_frac": ("f", 1),
    "humans_ids": ("i", 1),
    "humans_radii": ("f", 1),
    "humans_pos": ("f", 3),
    "humans_vel": ("f", 3),
    "humans_visible": ("b", 2),
    "collision": ("b", 1),
    "collision_kind": ("i", 1),
    "collision_index": ("i", 1),
    "cmd": ("f", 2),
    "cmd_clipped": ("b", 1),
    "plan_time_s": ("f", 1),
    "planner_mode": ("U", 1),
    "path_offsets": ("i", 1),
    "path_points": ("f", 2),
}
_KIND_TEXT = {"f": "numbers", "i": "integers", "b": "booleans", "U": "text"}
#: Header counts above this are refused (a log of 10^9 steps is not a log).
_MAX_COUNT = 10**9


@dataclass(eq=False, slots=True, kw_only=True)
class EpisodeLog:
    """One episode. Arrays are numpy; optional ones are ``None`` when not recorded."""

    header: dict[str, Any]
    t_s: NDArray[np.float64]
    robot_pose: NDArray[np.float64]
    robot_vel: NDArray[np.float64]
    target_pos: NDArray[np.float64]
    target_vel: NDArray[np.float64] | None = None
    target_visible: NDArray[np.bool_] | None = None
    target_visible_frac: NDArray[np.float64] | None = None
    humans_ids: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    humans_radii: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    humans_pos: NDArray[np.float64] | None = None
    humans_vel: NDArray[np.float64] | None = None
    humans_visible: NDArray[np.bool_] | None = None
    collision: NDArray[np.bool_] | None = None
    collision_kind: NDArray[np.int8] | None = None
    collision_index: NDArray[np.int64] | None = None
    cmd: NDArray[np.float64] | None = None
    cmd_clipped: NDArray[np.bool_] | None = None
    plan_time_s: NDArray[np.float64] | None = None
    planner_mode: NDArray[np.str_] | None = None
    path_offsets: NDArray[np.int64] | None = None
    path_points: NDArray[np.float64] | None = None

    # ------------------------------------------------------------------ basics
    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def n_steps(self) -> int:
        return max(self.n_samples - 1, 0)

    @property
    def dt_s(self) -> float:
        return float(self.header.get("dt_s", 0.1))

    @property
    def termination(self) -> str:
        return str(self.header.get("termination", "completed"))

    def planned_path(self, step: int) -> NDArray[np.float64] | None:
        if self.path_offsets is None or self.path_points is None:
            return None
        a, b = int(self.path_offsets[step]), int(self.path_offsets[step + 1])
        return self.path_points[a:b] if b > a else None

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The arrays that are present, by name."""
        out: dict[str, NDArray[Any]] = {}
        for f in fields(self):
            if f.name == "header":
                continue
            value = getattr(self, f.name)
            if value is not None:
                out[f.name] = np.asarray(value)
        return out

    def equals(self, other: EpisodeLog) -> bool:
        """Bit-identical arrays and equal headers (wall times excluded when asked by
        :meth:`equals_ignoring_timing`)."""
        return _same(self, other, skip=())

    def equals_ignoring_timing(self, other: EpisodeLog) -> bool:
        """Same as :meth:`equals` except ``plan_time_s`` and header timing fields,
        which measure the machine, not the episode."""
        return _same(self, other, skip=("plan_time_s",))

    # ------------------------------------------------------------------ IO
    def save(self, path: str | Path) -> Path:
        """Write the log as ``.npz`` (compressed). Returns the path written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        header = dict(self.header)
        header.setdefault("format", FORMAT)
        header.setdefault("version", VERSION)
        payload: dict[str, Any] = {"header": np.array(json.dumps(header, default=_json_default, sort_keys=True))}
        for name, arr in self.arrays().items():
            if arr.dtype.kind == "U":
                payload[name] = arr.astype(str)
            else:
                payload[name] = arr
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **payload)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> EpisodeLog:
        """Read a log written by :meth:`save`. Raises :class:`LogFormatError` naming the
        member or header field for any damage (missing arrays, wrong dtypes or shapes, a
        header that is not a JSON object, ...)."""
        path = Path(path)
        if path.is_dir():
            raise LogFormatError(f"{path}: is a folder, not an episode log (pass the .npz files in it)")
        if not path.is_file():
            raise LogFormatError(f"{path}: no such file")
        if not zipfile.is_zipfile(path):
            # numpy would try to unpickle it and say so: not a message for a user
            raise LogFormatError(f"{path}: not a followbench episode log (not an .npz archive)")
        members = {}
        try:
            with np.load(path, allow_pickle=False) as data:
                for k in data.files:
                    try:
                        members[k] = data[k]
                    except ValueError as exc:
                        if "pickle" not in str(exc):
                            raise
                        raise LogFormatError(
                            f"{path}: not a followbench episode log (member {k!r} holds Python objects; "
                            "episode logs hold plain arrays only and are never unpickled)"
                        ) from None
        except LogFormatError:
            raise
        except Exception as exc:  # noqa: BLE001 - zipfile / OS errors: one line naming the file
            raise LogFormatError(f"{path}: not a followbench episode log ({_one_line(exc)})") from None
        if "header" not in members:
            raise LogFormatError(f"{path}: not a followbench episode log (no 'header' member)")
        raw = members.pop("header")
        if raw.dtype.kind not in "US" or raw.ndim != 0:
            raise LogFormatError(f"{path}: member 'header' must be a text scalar holding a JSON object")
        try:
            header = json.loads(str(raw))
        except (ValueError, RecursionError) as exc:
            raise LogFormatError(f"{path}: header is not valid JSON ({_one_line(exc)})") from None
        if not isinstance(header, dict):
            raise LogFormatError(f"{path}: header is a JSON {type(header).__name__}, expected an object")
        if header.get("format") != FORMAT:
            raise LogFormatError(f"{path}: header.format is {_short(header.get('format'))}, expected {FORMAT!r}")
        version = header.get("version", -1)
        if isinstance(version, bool) or not isinstance(version, int):
            raise LogFormatError(f"{path}: header.version is {_short(version)}, expected an integer")
        if version > VERSION:
            raise LogFormatError(
                f"{path}: log version {version} is newer than this "
                f"followbench reads ({VERSION}); upgrade followbench-core"
            )
        unknown = set(members) - set(_MEMBERS)
        if unknown:
            raise LogFormatError(f"{path}: unknown member(s) {sorted(unknown)}")
        for name in _REQUIRED:
            if name not in members:
                raise LogFormatError(f"{path}: missing required member {name!r}")
        arrays = {name: _as_member(name, arr, str(path)) for name, arr in members.items()}
        check_header(header, str(path))
        log = cls(header=header, **arrays)  # type: ignore[arg-type]
        log.validate(str(path))
        return log

    def validate(self, where: str = "episode log") -> None:
        """Check shapes and finiteness; raise :class:`LogFormatError` naming the field
        and the first bad row."""
        for name in _REQUIRED:
            if getattr(self, name) is None:
                raise LogFormatError(f"{where}: missing required field {name!r}")
        if self.t_s.ndim != 1:
            raise LogFormatError(f"{where}: field 't_s' has shape {tuple(self.t_s.shape)}, expected (T,)")
        T = self.n_samples
        if T < 1:
            raise LogFormatError(f"{where}: the log has no samples (t_s is empty)")
        n = T - 1
        expect_rows = {
            "robot_pose": (T, 3),
            "robot_vel": (T, 2),
            "target_pos": (T, 2),
            "target_vel": (T, 2),
            "target_visible": (T,),
            "target_visible_frac": (T,),
            "collision": (T,),
            "collision_kind": (T,),
            "collision_index": (T,),
        }
        for name, shape in expect_rows.items():
            arr = getattr(self, name)
            if arr is not None and tuple(arr.shape) != shape:
                raise LogFormatError(f"{where}: field {name!r} has shape {tuple(arr.shape)}, expected {shape}")
        H = int(self.humans_ids.shape[0])
        for name in ("humans_pos", "humans_vel"):
            arr = getattr(self, name)
            if arr is not None and tuple(arr.shape) != (T, H, 2):
                raise LogFormatError(f"{where}: field {name!r} has shape {tuple(arr.shape)}, expected {(T, H, 2)}")
        if self.humans_visible is not None and tuple(self.humans_visible.shape) != (T, H):
            raise LogFormatError(
                f"{where}: field 'humans_visible' has shape {tuple(self.humans_visible.shape)}, expected {(T, H)}"
            )
        if self.humans_ids.ndim != 1 or tuple(self.humans_radii.shape) != (H,):
            raise LogFormatError(
                f"{where}: fields 'humans_ids' {tuple(self.humans_ids.shape)} and 'humans_radii' "
                f"{tuple(self.humans_radii.shape)} must both have shape (H,)"
            )
        steps = {
            "cmd": (n, 2),
            "cmd_clipped": (n,),
            "plan_time_s": (n,),
            "planner_mode": (n,),
            "path_offsets": (n + 1,),
        }
        for name, shape in steps.items():
            arr = getattr(self, name)
            if arr is not None and tuple(arr.shape) != shape:
                raise LogFormatError(
                    f"{where}: field {name!r} has shape {tuple(arr.shape)}, expected {shape} ({n} steps)"
                )
        if self.path_points is not None and (self.path_points.ndim != 2 or self.path_points.shape[1] != 2):
            raise LogFormatError(
                f"{where}: field 'path_points' has shape {tuple(self.path_points.shape)}, expected (P, 2)"
            )
        if self.path_offsets is not None:
            P = 0 if self.path_points is None else int(self.path_points.shape[0])
            o = np.asarray(self.path_offsets)
            if len(o) and (o.min() < 0 or o.max() > P or (np.diff(o) < 0).any()):
                raise LogFormatError(f"{where}: field 'path_offsets' must rise from 0 to at most {P} (path_points)")
        if self.collision_kind is not None and len(self.collision_kind):
            kinds = np.asarray(self.collision_kind)
            if kinds.min() < 0 or kinds.max() > max(COLLISION_NAMES):
                raise LogFormatError(f"{where}: field 'collision_kind' holds values outside 0..{max(COLLISION_NAMES)}")
        for name in ("humans_radii", "target_visible_frac", "cmd", "plan_time_s", "path_points"):
            arr = getattr(self, name)
            if arr is not None and arr.size and not np.isfinite(arr).all():
                raise LogFormatError(f"{where}: field {name!r} is not finite")
        for name in ("t_s", "robot_pose", "robot_vel", "target_pos", "target_vel"):
            arr = getattr(self, name)
            if arr is None:
                continue
            bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1)
            if bad.any():
                raise LogFormatError(f"{where}: field {name!r} is not finite at row {int(np.argmax(bad))}")
        if T > 1 and not (np.diff(self.t_s) > 0).all():
            row = int(np.argmax(~(np.diff(self.t_s) > 0))) + 1
            raise LogFormatError(f"{where}: field 't_s' is not increasing at row {row}")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 200 else text[:197] + "..."


def _short(v: Any, n: int = 40) -> str:
    try:
        r = repr(v)
    except Exception:  # noqa: BLE001
        r = f"<{type(v).__name__}>"
    return r if len(r) <= n else r[: n - 3] + "..."


def _as_member(name: str, arr: NDArray[Any], where: str) -> NDArray[Any]:
    """Member ``name`` converted to its dtype, or :class:`LogFormatError` naming it."""
    kind, ndim = _MEMBERS[name]
    a = np.asarray(arr)
    if a.ndim != ndim:
        raise LogFormatError(f"{where}: member {name!r} has {a.ndim} dimension(s) {tuple(a.shape)}, expected {ndim}")
    got = a.dtype.kind
    bad = LogFormatError(f"{where}: member {name!r} holds {a.dtype} values, expected {_KIND_TEXT[kind]}")
    if kind == "f":
        if got not in "fiub":
            raise bad
        return a.astype(np.float64)
    if kind == "i":
        if got in "iub":
            if got == "u" and a.size and int(a.max()) > np.iinfo(np.int64).max:
                raise bad
            return a.astype(np.int64)
        if got == "f" and (
            not np.isfinite(a).all() or not (a == np.round(a)).all() or (a.size and np.abs(a).max() > 2**62)
        ):
            raise bad
        if got == "f":
            return a.astype(np.int64)
        raise bad
    if kind == "b":
        if got == "b":
            return a
        if got in "iu" and ((a == 0) | (a == 1)).all():
            return a.astype(bool)
        raise bad
    if got not in "US":
        raise bad
    return a.astype(str)


def _positive(value: Any, what: str, where: str, *, integer: bool = False, optional: bool = True) -> None:
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise LogFormatError(f"{where}: header {what} is {_short(value)}, expected a positive number")
    if not (math.isfinite(value) and 0 < value <= _MAX_COUNT):
        raise LogFormatError(f"{where}: header {what} is {_short(value)}, expected a positive number")
    if integer and not float(value).is_integer():
        raise LogFormatError(f"{where}: header {what} is {_short(value)}, expected an integer")


def _robot_spec(spec: Any, what: str, where: str) -> None:
    if spec is None:
        return
    if not isinstance(spec, dict):
        raise LogFormatError(f"{where}: header {what} is a {type(spec).__name__}, expected an object")
    for key in ("length_m", "width_m"):
        if key in spec:
            _positive(spec[key], f"{what}.{key}", where, optional=False)


def check_header(header: dict[str, Any], where: str) -> None:
    """The header fields the metrics and replays read have the right types and ranges:
    ``dt_s``, ``n_min_steps``, ``max_steps``, ``termination``, ``error``, ``source``,
    ``follow``, ``robot`` (and ``world.robot``), ``target_radius_m``, ``target.radius``."""
    if "dt_s" in header:  # read as float(header["dt_s"]): null is not "absent" here
        _positive(header["dt_s"], "dt_s", where, optional=False)
    _positive(header.get("n_min_steps"), "n_min_steps", where, integer=True)
    _positive(header.get("max_steps"), "max_steps", where, integer=True)
    _positive(header.get("target_radius_m"), "target_radius_m", where)
    for key in ("termination", "source"):
        if key in header and not isinstance(header[key], str):
            raise LogFormatError(f"{where}: header {key} is {_short(header[key])}, expected a string")
    if header.get("error") is not None and not isinstance(header["error"], str):
        raise LogFormatError(f"{where}: header error is {_short(header['error'])}, expected a string or null")
    _robot_spec(header.get("robot"), "robot", where)
    world = header.get("world")
    if world is not None:
        if not isinstance(world, dict):
            raise LogFormatError(f"{where}: header world is a {type(world).__name__}, expected an object")
        _robot_spec(world.get("robot"), "world.robot", where)
        target = world.get("target")
        if target is not None and not isinstance(target, dict):
            raise LogFormatError(f"{where}: header world.target is a {type(target).__name__}, expected an object")
        if isinstance(target, dict):
            _positive(target.get("radius"), "world.target.radius", where)
    target = header.get("target")
    if target is not None:
        if not isinstance(target, dict):
            raise LogFormatError(f"{where}: header target is a {type(target).__name__}, expected an object")
        _positive(target.get("radius"), "target.radius", where)
    follow = header.get("follow")
    if follow is not None:
        if not isinstance(follow, dict):
            raise LogFormatError(f"{where}: header follow is a {type(follow).__name__}, expected an object")
        for key in ("mode", "side"):
            if key in follow and not isinstance(follow[key], str):
                raise LogFormatError(f"{where}: header follow.{key} is {_short(follow[key])}, expected a string")
        if "distance_m" in follow:
            _positive(follow["distance_m"], "follow.distance_m", where, optional=False)


def _same(a: EpisodeLog, b: EpisodeLog, skip: tuple[str, ...]) -> bool:
    ha = {k: v for k, v in a.header.items() if k not in ("timing", "versions", "wall_s")}
    hb = {k: v for k, v in b.header.items() if k not in ("timing", "versions", "wall_s")}
    if json.dumps(ha, sort_keys=True, default=_json_default) != json.dumps(hb, sort_keys=True, default=_json_default):
        return False
    aa, bb = a.arrays(), b.arrays()
    if set(aa) != set(bb):
        return False
    for name in aa:
        if name in skip:
            continue
        x, y = aa[name], bb[name]
        if x.shape != y.shape or x.dtype.kind != y.dtype.kind:
            return False
        if x.dtype.kind == "f":
            if not np.array_equal(x, y, equal_nan=True):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
