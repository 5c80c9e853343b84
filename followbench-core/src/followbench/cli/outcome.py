"""What happened in an episode, in plain words, and how a sweep's episodes ended.

:func:`episode_outcome` turns one episode's log and metrics into the line ``fb run`` ends
with (``outcome: success``, ``outcome: failed — collision with a human at step 212 (t = 21.2
s)``, ...); :func:`outcome_counts` counts a sweep's result rows by termination and by
success, per planner and in total (the end summary of ``fb bench``). docs/metrics.md,
"Terminations and outcomes", says when each termination happens.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["TERMINATIONS", "episode_outcome", "outcome_counts", "outcome_table"]

#: Every termination a result row can have, in the order the summaries list them: the
#: episode's own (completed, collision, lost, planner_error, timeout; the runner) and the
#: sweep's when no episode could run (scenario_error, error; followbench.bench.jobs).
TERMINATIONS: tuple[str, ...] = (
    "completed",
    "collision",
    "lost",
    "planner_error",
    "timeout",
    "scenario_error",
    "error",
)

_ARTICLE = {"obstacle": "an obstacle", "human": "a human", "target": "the target"}


def _s(x: float) -> str:
    return f"{x:.1f} s"


def _collision_reason(log: Any, details: Mapping[str, Any]) -> str | None:
    hits = (details.get("collisions") or {}).get("hits") or []
    if hits:
        k, kind, index = int(hits[0]["sample"]), str(hits[0]["kind"]), int(hits[0]["index"])
    elif log.collision is not None and bool(log.collision.any()):
        k = int(log.collision.argmax())
        kind, index = "obstacle", -1
    elif log.termination == "collision":
        k, kind, index = log.n_steps, "", -1
    else:
        return None
    what = _ARTICLE.get(kind, "something")
    if kind == "human" and log.humans_ids is not None and 0 <= index < len(log.humans_ids):
        what = f"a human (id {int(log.humans_ids[index])})"
    t = float(log.t_s[k]) if 0 <= k < len(log.t_s) else k * log.dt_s
    more = len(hits) - 1
    extra = f", {more} more contact{'s' if more > 1 else ''}" if more > 0 else ""
    return f"collision with {what} at step {k} (t = {_s(t)}){extra}"


def _loss_reasons(log: Any, results: Mapping[str, Any], ctx: Any) -> list[str]:
    """The failed searches (a loss beyond the search timeout; a loss open at the end when the
    profile requires the target in view at the end)."""
    from followbench.metrics.protocol import losses

    found = losses(log, ctx)
    timeout = ctx.search_timeout_steps
    if not found or timeout is None:
        return []
    dt = log.dt_s
    t = log.t_s
    out = []
    failed = [loss for loss in found if loss.failed]
    for loss in failed[:1]:  # the first; the count says how many more
        start = float(t[loss.start])
        over = loss.n_invisible > timeout
        if over and loss.resolved:
            text = (
                f"target lost for {_s(loss.n_invisible * dt)} from t = {_s(start)} (search timeout {_s(timeout * dt)})"
            )
        elif over:
            text = (
                f"target lost from t = {_s(start)} and not seen again ({_s(loss.n_invisible * dt)}, "
                f"search timeout {_s(timeout * dt)})"
            )
        else:  # open at the end within the timeout, and the profile requires the target in view at the end
            text = (
                f"target out of sight at the end (for {_s(loss.n_invisible * dt)} from t = {_s(start)}; "
                f"profile {results.get('profile')} requires it in view at the end)"
            )
        if len(failed) > 1:
            text += f", {len(failed) - 1} more failed search{'es' if len(failed) > 2 else ''}"
        out.append(text)
    return out


def episode_outcome(log: Any, results: Mapping[str, Any]) -> dict[str, Any]:
    """The outcome of one episode: ``{"success": True | False | None, "text": str,
    "termination": str, "reasons": [str, ...]}``.

    ``results`` is :func:`followbench.metrics.results_dict` of ``log`` with ``details=True``
    (its ``sr`` decides success; ``None`` when SR is not available: a log without
    visibility, collision flags or N_min). ``text`` is one line:
    ``success``, ``failed — <why>`` or ``no verdict — <why>``; the reasons are derived from
    the termination and the metrics (first collision, failed searches), never guessed.
    """
    from followbench.metrics import make_context

    termination = str(log.termination)
    metrics = results.get("metrics") or {}
    details = results.get("details") or {}
    sr = metrics.get("sr")
    success = None if sr is None else float(sr) >= 100.0 - 1e-9
    reasons: list[str] = []
    error = " ".join(str(log.header.get("error") or "").split())
    if termination == "planner_error":
        reasons.append(f"planner error at step {log.n_steps}: {error or 'no message'}")
    elif termination == "timeout":
        reasons.append(f"timeout at step {log.n_steps}: {error or 'the episode ran out of wall time'}")
    coll = _collision_reason(log, details) if metrics.get("asr") != 100.0 else None
    if coll is not None:
        reasons.append(coll)
    ctx = make_context(log, str(results.get("profile")))
    for why in _loss_reasons(log, results, ctx):
        # out of sight when an episode ended early is the early end's doing: said only alone
        if not (why.startswith("target out of sight at the end") and reasons):
            reasons.append(why)
    if termination == "lost" and not any(r.startswith("target lost") for r in reasons):
        timeout = ctx.search_timeout_steps
        shown = f" (search timeout {_s(timeout * log.dt_s)})" if timeout is not None else ""
        reasons.append(f"target lost at step {log.n_steps}{shown}")
    if success is True and not reasons:
        text = "success"
    elif success is None and not reasons:
        why = (results.get("not_available") or {}).get("sr") or "SR is not available"
        text = f"no verdict — {why}"
    else:
        if not reasons:  # SR 0 without a reason found above: say what the metrics say
            reasons.append(f"SR 0 (asr {metrics.get('asr')}, ssr {metrics.get('ssr')}, termination {termination})")
        text = ("failed — " if success is not True else "success, but ") + "; ".join(reasons)
    return {"success": success, "text": text, "termination": termination, "reasons": reasons}


def outcome_counts(rows: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Count result rows (``planner``, ``termination``, ``success``) by termination and by
    success, per planner and in total.

    Returns ``{"total": C, "planners": {name: C}}`` with each ``C`` =
    ``{"episodes", "success", "unsuccessful", "no_verdict", "completed_unsuccessful",
    "termination": {t: n}}``: ``success`` counts SR = 100, ``unsuccessful`` SR = 0,
    ``no_verdict`` rows without SR (no episode ran, or SR not available),
    ``completed_unsuccessful`` the episodes that ran to their end and still failed (a search
    beyond the timeout, the target out of sight at the end, a collision counted without
    ending the episode); ``termination`` has every name of
    :data:`TERMINATIONS` (0 when none), plus any other label found.
    """

    def empty() -> dict[str, Any]:
        return {
            "episodes": 0,
            "success": 0,
            "unsuccessful": 0,
            "no_verdict": 0,
            "completed_unsuccessful": 0,
            "termination": dict.fromkeys(TERMINATIONS, 0),
        }

    total = empty()
    per: dict[str, dict[str, Any]] = {}
    for row in rows:
        name = str(row.get("planner"))
        term = str(row.get("termination") or "error")
        ok = row.get("success")
        key = "no_verdict" if ok is None else ("success" if int(ok) == 1 else "unsuccessful")
        for c in (total, per.setdefault(name, empty())):
            c["episodes"] += 1
            c[key] += 1
            c["completed_unsuccessful"] += int(term == "completed" and key == "unsuccessful")
            c["termination"][term] = c["termination"].get(term, 0) + 1
    return {"total": total, "planners": dict(sorted(per.items()))}


def outcome_table(counts: Mapping[str, Any]) -> tuple[list[dict[str, Any]], list[str]]:
    """Rows and columns of the ``fb bench`` summary table of :func:`outcome_counts`: one row
    per planner and a total; the columns ``completed`` and ``collision`` always, the other
    terminations and ``no verdict`` only where some episode has them."""
    groups = [*counts["planners"].items(), ("total", counts["total"])]
    if len(counts["planners"]) == 1:
        groups = groups[:1]
    total = counts["total"]
    terms = [t for t in total["termination"] if t in ("completed", "collision") or total["termination"][t]]
    rows = []
    for name, c in groups:
        n = c["episodes"]
        row: dict[str, Any] = {
            "planner": name,
            "episodes": n,
            "success": f"{c['success']} ({100.0 * c['success'] / n:.0f}%)" if n else "0",
        }
        for t in terms:
            row[t] = c["termination"].get(t, 0)
            if t == "completed":
                row["completed, SR 0"] = c["completed_unsuccessful"]
        row["no verdict"] = c["no_verdict"]
        rows.append(row)
    columns = ["planner", "episodes", "success", *terms]
    columns.insert(columns.index("completed") + 1, "completed, SR 0")
    if total["no_verdict"]:
        columns.append("no verdict")
    return rows, columns
