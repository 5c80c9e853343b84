"""Compute metrics for one episode log, and flatten them for JSON."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from followbench.errors import UnknownNameError
from followbench.metrics.base import MetricBase, MetricResult
from followbench.metrics.core import METRIC_CLASSES
from followbench.metrics.profiles import DEFAULT_PROFILE, make_context
from followbench.metrics.protocol import label_counts, step_labels

if TYPE_CHECKING:  # pragma: no cover
    from followbench.episode import EpisodeLog
    from followbench.metrics.base import MetricContext

_BY_NAME: dict[str, type[MetricBase]] = {cls.name: cls for cls in METRIC_CLASSES}

MetricSpec = str | MetricBase | type[MetricBase]


def metric_names() -> list[str]:
    """Names of the built-in metrics, in report order."""
    return list(_BY_NAME)


def _instances(metrics: Sequence[MetricSpec] | None) -> list[Any]:
    if metrics is None:
        return [cls() for cls in METRIC_CLASSES]
    out: list[Any] = []
    for m in metrics:
        if isinstance(m, str):
            if m not in _BY_NAME:
                raise UnknownNameError(f"unknown metric {m!r} (known: {', '.join(_BY_NAME)})")
            out.append(_BY_NAME[m]())
        elif isinstance(m, type):
            out.append(m())
        else:
            out.append(m)
    return out


def compute_metrics(
    log: EpisodeLog,
    profile: str = DEFAULT_PROFILE,
    *,
    n_min_steps: int | None = None,
    constants: Mapping[str, Any] | None = None,
    metrics: Sequence[MetricSpec] | None = None,
) -> dict[str, MetricResult]:
    """Every (or the listed) metric of ``log`` under ``profile``, by name.

    ``n_min_steps`` overrides the log's N_min; ``constants`` overrides profile constants
    (checked: an unknown key raises :class:`~followbench.errors.ParamError`); ``metrics``
    lists names of built-in metrics or metric objects/classes (any object with ``name`` and
    ``compute(log, ctx)``).
    """
    ctx = make_context(log, profile, n_min_steps=n_min_steps, constants=constants)
    return compute_with_context(log, ctx, metrics)


def compute_with_context(
    log: EpisodeLog, ctx: MetricContext, metrics: Sequence[MetricSpec] | None = None
) -> dict[str, MetricResult]:
    """Like :func:`compute_metrics` with a prepared :class:`MetricContext`."""
    out: dict[str, MetricResult] = {}
    for metric in _instances(metrics):
        res = metric.compute(log, ctx)
        if not isinstance(res, MetricResult):  # third-party metrics may return a bare number
            res = MetricResult(None, False, {"reason": "no value"}) if res is None else MetricResult(float(res), True)
        out[str(metric.name)] = res
    return out


def unit_of(name: str) -> str:
    """The unit of a built-in metric (``""`` when unknown)."""
    cls = _BY_NAME.get(name)
    return cls.unit if cls is not None else ""


def results_dict(
    log: EpisodeLog,
    profile: str = DEFAULT_PROFILE,
    *,
    n_min_steps: int | None = None,
    constants: Mapping[str, Any] | None = None,
    metrics: Sequence[MetricSpec] | None = None,
    details: bool = False,
    labels: bool = False,
) -> dict[str, Any]:
    """The metrics of ``log`` as a JSON-ready dict.

    Keys: ``profile``, ``constants`` (the profile's, after overrides), ``protocol``
    (``n_min_steps``, ``max_steps``, ``search_timeout_steps``, ``n_steps``, ``dt_s``),
    ``source``, ``metrics`` (name -> float, or the label of a categorical metric such as
    ``termination``, or ``None`` when not available), ``units``, ``not_available``
    (name -> reason), ``label_counts`` (samples 1..n labelled follow / search / lost /
    unknown); with ``details`` also ``details`` (name -> detail dict) and with ``labels``
    the per-sample ``labels`` list.
    """
    ctx = make_context(log, profile, n_min_steps=n_min_steps, constants=constants)
    instances = _instances(metrics)
    results = compute_with_context(log, ctx, instances)
    values: dict[str, Any] = {}
    missing: dict[str, str] = {}
    for name, res in results.items():
        if res.category is not None and res.valid:
            values[name] = res.category
        else:
            values[name] = res.value
        if not res.valid:
            missing[name] = res.reason or "not available"
    lab = step_labels(log, ctx)
    out: dict[str, Any] = {
        "profile": ctx.profile,
        "constants": dict(ctx.constants),
        "protocol": {
            "n_min_steps": ctx.n_min_steps,
            "max_steps": ctx.max_steps,
            "search_timeout_steps": ctx.search_timeout_steps,
            "n_steps": log.n_steps,
            "dt_s": log.dt_s,
        },
        "source": log.header.get("source", "sim"),
        "metrics": values,
        # a result may state its own unit (spl under followbench-v1 is the released "SPL", a length in m)
        "units": {
            str(m.name): str((results[str(m.name)].detail or {}).get("unit") or getattr(m, "unit", ""))
            for m in instances
        },
        "not_available": missing,
        "label_counts": label_counts(lab),
    }
    if details:
        out["details"] = {name: res.detail for name, res in results.items() if res.detail}
    if labels:
        out["labels"] = lab.tolist()
    return out
