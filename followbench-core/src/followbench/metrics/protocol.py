"""The evaluation protocol (paper Sec. III-D): losses of the target, search timeouts,
per-step labels.

Time base (see :mod:`followbench.episode`): ``T = n_steps + 1`` samples, ``k = 0`` is the
initial state. A *loss* is a maximal run of samples where the target is not visible. With
``timeout = int(0.5 N_min)``, a loss whose run grows beyond ``timeout`` samples fails the
search (the released code: "consecutive invisible steps exceed ``max_search_steps``").
A loss still open when the episode ends and not beyond the timeout is *censored*: it
neither fails nor succeeds (unless ``require_visible_at_end``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from followbench.episode import EpisodeLog
    from followbench.metrics.base import MetricContext

LABELS = ("follow", "search", "lost", "unknown")


@dataclass(frozen=True, slots=True)
class Loss:
    """One loss of the target: samples ``start .. end-1`` are invisible.

    ``end`` is the first visible sample after the loss (``== T`` when the target was not
    seen again). ``resolved``: the target was seen again. ``failed``: the run exceeded the
    search timeout (or was still open at the end with ``require_visible_at_end``).
    ``censored``: still open at the end but within the timeout (no verdict).
    """

    start: int
    end: int
    resolved: bool
    failed: bool

    @property
    def n_invisible(self) -> int:
        return self.end - self.start

    @property
    def censored(self) -> bool:
        return not self.resolved and not self.failed


def _visible(log: EpisodeLog) -> NDArray[np.bool_] | None:
    return None if log.target_visible is None else np.asarray(log.target_visible, dtype=bool)


def find_losses(visible: NDArray[np.bool_], timeout: int | None, *, require_visible_at_end: bool = False) -> list[Loss]:
    """All losses in a visibility series (vectorised run detection).

    With ``timeout=None`` (N_min unknown) nothing is marked failed, except open losses
    when ``require_visible_at_end``.
    """
    vis = np.asarray(visible, dtype=bool)
    T = vis.shape[0]
    inv = np.concatenate(([0], (~vis).astype(np.int8), [0]))
    edges = np.diff(inv)
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    out: list[Loss] = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        resolved = e < T
        too_long = timeout is not None and (e - s) > timeout
        failed = too_long or (not resolved and require_visible_at_end)
        out.append(Loss(start=s, end=e, resolved=resolved, failed=failed))
    return out


def losses(log: EpisodeLog, ctx: MetricContext) -> list[Loss] | None:
    """The losses of ``log`` under ``ctx`` (``None`` when visibility is not recorded)."""
    vis = _visible(log)
    if vis is None:
        return None
    return find_losses(
        vis, ctx.search_timeout_steps, require_visible_at_end=bool(ctx.constants.get("require_visible_at_end", False))
    )


def invisible_run_length(visible: NDArray[np.bool_]) -> NDArray[np.int64]:
    """For each sample, how many consecutive invisible samples end at it (0 when visible)."""
    vis = np.asarray(visible, dtype=bool)
    idx = np.arange(vis.shape[0])
    last_visible = np.maximum.accumulate(np.where(vis, idx, -1))
    return np.where(vis, 0, idx - last_visible).astype(np.int64)


def step_labels(log: EpisodeLog, ctx: MetricContext) -> NDArray[np.str_]:
    """Per-sample labels, shape ``(T,)``: ``follow`` (target visible), ``search`` (invisible
    for at most ``search_timeout_steps`` consecutive samples), ``lost`` (beyond).

    ``unknown`` where the log cannot tell: every sample when visibility is not recorded,
    the invisible samples when N_min (hence the timeout) is unknown.
    """
    T = log.n_samples
    vis = _visible(log)
    out = np.full(T, "unknown", dtype="<U7")
    if vis is None:
        return out
    out[vis] = "follow"
    timeout = ctx.search_timeout_steps
    if timeout is None:
        return out
    run = invisible_run_length(vis)
    out[~vis & (run <= timeout)] = "search"
    out[~vis & (run > timeout)] = "lost"
    return out


def label_counts(labels: NDArray[np.str_]) -> dict[str, int]:
    """How many samples of ``k = 1 .. n`` carry each label (the initial state excluded,
    as in every ratio)."""
    steps = labels[1:]
    return {name: int(np.count_nonzero(steps == name)) for name in LABELS}
