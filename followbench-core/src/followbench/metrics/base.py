"""Metric results, the evaluation context, and a base class for metric plugins.

A metric is computed from an :class:`~followbench.episode.EpisodeLog` alone (so it works on
real-robot logs too) and a :class:`MetricContext` (the profile, its constants and the
protocol's step counts). It returns a :class:`MetricResult`. Following Waymax, a metric
that cannot be computed from what the log holds is *not available*: ``valid=False``,
``value=None``, and ``detail["reason"]`` says why. It is never a made-up number.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

if TYPE_CHECKING:  # pragma: no cover
    from followbench.episode import EpisodeLog


@dataclass(frozen=True, slots=True)
class MetricResult:
    """One metric's value for one episode.

    ``value`` is a float in the metric's unit, or ``None`` when ``valid`` is False (not
    available) or the metric is categorical (then ``detail["category"]`` holds the label).
    ``detail`` holds extra numbers (per-loss values, counts) or, when invalid, ``reason``.
    """

    value: float | None
    valid: bool
    detail: dict[str, Any] | None = None

    @property
    def reason(self) -> str | None:
        """Why the metric is not available (``None`` when valid)."""
        if self.valid or not self.detail:
            return None
        return str(self.detail.get("reason", "not available"))

    @property
    def category(self) -> str | None:
        """The label of a categorical metric (``termination``), else ``None``."""
        if not self.detail:
            return None
        cat = self.detail.get("category")
        return None if cat is None else str(cat)


def ok(value: float, **detail: Any) -> MetricResult:
    """A valid result (``value`` converted to a Python float)."""
    return MetricResult(float(value), True, detail or None)


def not_available(reason: str, **detail: Any) -> MetricResult:
    """A metric that cannot be computed from this log: ``valid=False, value=None``."""
    return MetricResult(None, False, {"reason": reason, **detail})


@dataclass(frozen=True, slots=True, kw_only=True)
class MetricContext:
    """What a metric needs besides the log.

    ``profile`` (``paper`` | ``followbench-v1``) and its ``constants`` (zone bounds in m,
    radius mode, ratio denominator, ...; see :mod:`followbench.metrics.profiles`);
    ``n_min_steps`` (N_min), ``max_steps`` (N_max = 2 N_min with humans, N_min without) and
    ``search_timeout_steps`` (``int(0.5 N_min)``). Step counts are ``None`` when unknown
    (real-robot logs without ``n_min_steps``); metrics that need them are then not
    available.
    """

    profile: str
    constants: Mapping[str, Any] = field(default_factory=dict)
    n_min_steps: int | None = None
    max_steps: int | None = None
    search_timeout_steps: int | None = None

    def const(self, key: str) -> Any:
        """A profile constant; ``KeyError`` names the key when the profile lacks it."""
        try:
            return self.constants[key]
        except KeyError:
            raise KeyError(f"metric constant {key!r} is not defined in profile {self.profile!r}") from None

    def to_dict(self) -> dict[str, Any]:
        return {
            "profile": self.profile,
            "constants": dict(self.constants),
            "n_min_steps": self.n_min_steps,
            "max_steps": self.max_steps,
            "search_timeout_steps": self.search_timeout_steps,
        }


class MetricBase:
    """Convenience base class for metric plugins (the :class:`~followbench.protocols.Metric`
    protocol does not require inheriting from it).

    Subclasses set ``name`` (registry name), ``unit`` (``%``, ``m``, ``m/s``, ``-``, ...),
    ``higher_is_better`` (``True``/``False``, or ``None`` when neither, e.g. velocity) and a
    one-line ``summary``, and implement :meth:`compute`.
    """

    name: ClassVar[str] = ""
    unit: ClassVar[str] = "-"
    higher_is_better: ClassVar[bool | None] = None
    summary: ClassVar[str] = ""
    #: Categorical metrics (termination) put a label in ``detail["category"]``, value None.
    categorical: ClassVar[bool] = False

    def compute(self, log: EpisodeLog, ctx: MetricContext) -> MetricResult:  # pragma: no cover - abstract
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
