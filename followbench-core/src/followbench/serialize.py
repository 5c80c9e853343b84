"""JSON round-trip and content hashing of the immutable specs (WorldSpec & co.)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import Any

import numpy as np

from followbench import types as T

_SPEC_TYPES: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        T.RobotSpec,
        T.RobotState,
        T.LidarSpec,
        T.VisibilitySpec,
        T.FollowConfig,
        T.PolygonObstacle,
        T.CircleObstacle,
        T.AgentSpec,
        T.CrowdSpec,
        T.WorldSpec,
    )
}


def to_jsonable(obj: Any) -> Any:
    """Convert specs (dataclasses), tuples, numpy scalars and arrays to JSON values.

    Dataclasses become objects with a ``"type"`` key so that :func:`from_jsonable` can
    rebuild them.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: dict[str, Any] = {"type": type(obj).__name__}
        for f in dataclasses.fields(obj):
            out[f.name] = to_jsonable(getattr(obj, f.name))
        return out
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(x) for x in obj]
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def from_jsonable(data: Any) -> Any:
    """Inverse of :func:`to_jsonable` for the spec types; lists become tuples."""
    if isinstance(data, dict) and "type" in data and data["type"] in _SPEC_TYPES:
        cls = _SPEC_TYPES[data["type"]]
        kwargs = {k: from_jsonable(v) for k, v in data.items() if k != "type"}
        if cls is T.WorldSpec:
            kwargs["meta"] = tuple((k, _freeze(v)) for k, v in kwargs.get("meta", ()))
        if cls in (T.AgentSpec, T.CrowdSpec):
            key = "overrides" if cls is T.AgentSpec else "params"
            kwargs[key] = tuple(tuple(p) for p in kwargs.get(key, ()))
        return cls(**kwargs)
    if isinstance(data, list):
        return tuple(from_jsonable(x) for x in data)
    if isinstance(data, dict):
        return {k: from_jsonable(v) for k, v in data.items()}
    return data


def _freeze(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    if isinstance(v, dict):
        return tuple((k, _freeze(x)) for k, x in sorted(v.items()))
    return v


def canonical_json(obj: Any) -> str:
    """Deterministic JSON (sorted keys, no whitespace) of any spec or plain value."""
    return json.dumps(to_jsonable(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def content_hash(obj: Any, length: int = 16) -> str:
    """Hex SHA-256 prefix of :func:`canonical_json` (results-store keys, cache keys)."""
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()[:length]


def world_to_dict(world: T.WorldSpec) -> dict[str, Any]:
    return to_jsonable(world)  # type: ignore[no-any-return]


def world_from_dict(data: dict[str, Any]) -> T.WorldSpec:
    world = from_jsonable(data)
    if not isinstance(world, T.WorldSpec):
        raise ValueError("not a WorldSpec")
    return world
