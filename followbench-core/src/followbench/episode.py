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
        """Read a log written by :meth:`save`. Raises :class:`LogFormatError`."""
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
            raise LogFormatError(f"{path}: not a followbench episode log ({type(exc).__name__}: {exc})") from None
        if "header" not in members:
            raise LogFormatError(f"{path}: not a followbench episode log (no 'header' member)")
        try:
            header = json.loads(str(members.pop("header")))
        except json.JSONDecodeError as exc:
            raise LogFormatError(f"{path}: header is not valid JSON ({exc})") from None
        if header.get("format") != FORMAT:
            raise LogFormatError(f"{path}: header.format is {header.get('format')!r}, expected {FORMAT!r}")
        if int(header.get("version", -1)) > VERSION:
            raise LogFormatError(
                f"{path}: log version {header.get('version')} is newer than this "
                f"followbench reads ({VERSION}); upgrade followbench-core"
            )
        known = {f.name for f in fields(cls)}
        unknown = set(members) - known
        if unknown:
            raise LogFormatError(f"{path}: unknown member(s) {sorted(unknown)}")
        log = cls(header=header, **members)  # type: ignore[arg-type]
        log.validate(str(path))
        return log

    def validate(self, where: str = "episode log") -> None:
        """Check shapes and finiteness; raise :class:`LogFormatError` naming the field
        and the first bad row."""
        T = self.n_samples
        for name in _REQUIRED:
            if getattr(self, name) is None:
                raise LogFormatError(f"{where}: missing required field {name!r}")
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
