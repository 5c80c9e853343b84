"""Declared parameters (of planners, scenarios, crowd models) and their validation.

A component declares a tuple of :class:`ParamSpec`; user values arrive as strings
(``-p key=value`` on the CLI) or YAML scalars (suites), and :func:`resolve_params`
turns them into a complete, typed, validated dict, or raises :class:`ParamError` with a
one-line message that names the parameter and what it allows.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from followbench.errors import ParamError

ParamType = Literal["int", "float", "str", "bool"]

#: Compatibility modes (``--compat`` on the CLI, ``compat:`` in suites). ``followbench``: every
#: default as documented (the paper's algorithms with the named fixes); ``released``: every
#: behaviour of the authors' release that a component declares (``ParamSpec.released``),
#: so that numbers can sit beside the paper's (docs/fidelity.md).
COMPAT_MODES = ("followbench", "released")


class _NotReleased:
    """Sentinel: the parameter's default already is the released behaviour (or it is ours)."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "NOT_RELEASED"

    def __reduce__(self) -> str:
        return "NOT_RELEASED"


NOT_RELEASED: Any = _NotReleased()

#: The largest seed: a results store keeps seeds as SQLite INTEGER (signed 64-bit).
MAX_SEED = 2**63 - 1

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


@dataclass(frozen=True, slots=True, kw_only=True)
class ParamSpec:
    """One declared parameter: name, type, default, and allowed values.

    ``low``/``high`` bound numeric values (inclusive); ``choices`` lists the allowed
    values of any type. ``help`` is one line, with the unit and the source of the
    default (e.g. "paper Tab. VIII").

    ``released`` is the value that reproduces the authors' released code where our default
    deliberately differs from it (a named fix in docs/fidelity.md). Every such parameter
    declares it, so that one switch, ``compat=released``, brings back every released
    behaviour at once (:func:`compat_values`). Leave it unset when the default is the
    released behaviour or the parameter has no released counterpart.

    ``keyed_at_default`` ``False`` marks a parameter added to a component whose episodes are
    already stored: at its default value it is left out of the episode key
    (:mod:`followbench.bench.jobs`), so the stores made before it existed keep resuming and
    keep their rows, which ran with that default. Any other value is keyed as usual.

    ``keyed_at_released`` ``False`` is its counterpart for a fix: a parameter added with a new
    default to a component whose released episodes are already stored, its ``released`` value
    being what the component did before. Under ``compat=released``, at that value, it is left
    out of the key, so the released rows keep resuming; the default (a new behaviour) is keyed,
    so the rows that ran the old one are not resumed as if they had run the new.
    """

    name: str
    type: ParamType
    default: Any
    low: float | None = None
    high: float | None = None
    choices: tuple[Any, ...] | None = None
    help: str = ""
    released: Any = NOT_RELEASED
    keyed_at_default: bool = True
    keyed_at_released: bool = True

    def __post_init__(self) -> None:
        if self.released is not NOT_RELEASED:
            # a typo in a released value must fail where it is declared, not in a sweep
            self.coerce(self.released, owner=f"released value of {self.name!r}")
        elif not self.keyed_at_released:
            raise ValueError(f"parameter {self.name!r}: keyed_at_released=False needs a released value")

    @property
    def has_released(self) -> bool:
        """Whether this parameter's released value differs from its default."""
        return self.released is not NOT_RELEASED

    def allowed(self) -> str:
        """Human description of the allowed values, for error messages and listings."""
        if self.choices is not None:
            return "one of " + ", ".join(str(c) for c in self.choices)
        if self.type == "bool":
            return "true or false"
        lo = "-inf" if self.low is None else _fmt(self.low)
        hi = "inf" if self.high is None else _fmt(self.high)
        kind = "an integer" if self.type == "int" else ("a number" if self.type == "float" else "a string")
        if self.low is None and self.high is None:
            return kind
        return f"{kind} in [{lo}, {hi}]"

    def coerce(self, value: Any, owner: str) -> Any:
        """Convert ``value`` (a string from the CLI or a YAML scalar) to this type and
        check it; raise :class:`ParamError` naming ``owner`` and the parameter."""
        where = f"{owner}: parameter {self.name!r}" if owner else f"parameter {self.name!r}"
        try:
            out = _convert(self.type, value)
        except (TypeError, ValueError):
            raise ParamError(f"{where} must be {self.allowed()}, got {value!r}") from None
        if self.choices is not None:
            if out not in self.choices:
                raise ParamError(f"{where} must be {self.allowed()}, got {value!r}")
            return out
        if self.type in ("int", "float"):
            if not math.isfinite(out):
                raise ParamError(f"{where} must be {self.allowed()}, got {value!r}")
            if (self.low is not None and out < self.low) or (self.high is not None and out > self.high):
                raise ParamError(f"{where} must be {self.allowed()}, got {value!r}")
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "type": self.type,
            "default": self.default,
            "low": self.low,
            "high": self.high,
            "choices": list(self.choices) if self.choices is not None else None,
            "help": self.help,
            "released": self.released if self.has_released else None,
        }


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _convert(kind: ParamType, value: Any) -> Any:
    if kind == "bool":
        if isinstance(value, bool):
            return value
        s = str(value).strip().lower()
        if s in _TRUE:
            return True
        if s in _FALSE:
            return False
        raise ValueError(value)
    if kind == "int":
        if isinstance(value, bool):
            raise TypeError(value)
        if isinstance(value, float):
            if not value.is_integer():
                raise ValueError(value)
            return int(value)
        if isinstance(value, int):
            return value
        s = str(value).strip()
        try:
            return int(s)
        except ValueError:
            f = float(s)
            if not f.is_integer():
                raise
            return int(f)
    if kind == "float":
        if isinstance(value, bool):
            raise TypeError(value)
        return float(value)
    if isinstance(value, (dict, list, tuple)):
        raise TypeError(value)
    return str(value)


def resolve_params(specs: Sequence[ParamSpec], values: Mapping[str, Any] | None, owner: str = "") -> dict[str, Any]:
    """Complete ``values`` with defaults and validate every entry.

    Unknown names raise :class:`ParamError` with close-match suggestions and the list of
    known parameters.
    """
    values = dict(values or {})
    by_name = {s.name: s for s in specs}
    out: dict[str, Any] = {}
    for key in values:
        if key not in by_name:
            raise ParamError(unknown_param_message(key, by_name, owner))
    for spec in specs:
        out[spec.name] = spec.coerce(values[spec.name], owner) if spec.name in values else spec.default
    return out


def compat_values(specs: Sequence[ParamSpec], compat: str) -> dict[str, Any]:
    """The parameter values that compatibility mode ``compat`` selects for a component
    declaring ``specs``: nothing for ``followbench``, every declared ``released`` value for
    ``released``. Explicit user values are applied on top by the caller (they win)."""
    if compat not in COMPAT_MODES:
        raise ParamError(f"compat must be one of {', '.join(COMPAT_MODES)}; got {compat!r}")
    if compat == "followbench":
        return {}
    return {s.name: s.released for s in specs if s.has_released}


def check_seed(seed: Any, what: str = "seed") -> int:
    """``seed`` as an int in ``[0, MAX_SEED]``, else :class:`ParamError` naming ``what``."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        shown = repr(seed) if len(repr(seed)) <= 40 else repr(seed)[:37] + "..."
        raise ParamError(
            f"{what} must be an integer in [0, 2^63 - 1] (a results store keeps 64-bit seeds), got {shown}"
        )
    return int(seed)


def unknown_param_message(key: str, known: Iterable[str], owner: str) -> str:
    known = sorted(known)
    where = f"{owner}: " if owner else ""
    close = difflib.get_close_matches(key, known, n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    listing = ", ".join(known) if known else "(none)"
    return f"{where}unknown parameter {key!r}{hint} (known: {listing})"


def parse_assignments(items: Iterable[str]) -> dict[str, str]:
    """Parse ``key=value`` strings (the CLI's ``-p``). Raises :class:`ParamError`."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParamError(f"-p expects key=value, got {item!r}")
        if key in out:
            raise ParamError(f"parameter {key!r} given twice")
        out[key] = value.strip()
    return out
