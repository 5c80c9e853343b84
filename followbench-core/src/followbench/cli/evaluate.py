"""``fb evaluate LOG...``: the metrics of episode logs (``.npz``) and real-robot logs
(``.json`` / ``.csv``, schema in docs/metrics.md).

The lead adds :data:`evaluate_cmd` to the ``fb`` group. Errors are
:class:`~followbench.errors.FollowbenchError` (``LogFormatError`` for a bad file) and are
reported by the top-level handler as ``error: <message>`` with exit code 2.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from followbench.cli.output import print_json, print_table
from followbench.errors import LogFormatError


def load_any_log(path: Path):  # type: ignore[no-untyped-def]
    """An :class:`EpisodeLog` from a ``.npz`` episode log or a ``.json`` / ``.csv``
    real-robot log. Raises :class:`LogFormatError`."""
    from followbench.episode import EpisodeLog
    from followbench.metrics.realrobot import load_real_log

    suffix = path.suffix.lower()
    if suffix == ".npz":
        return EpisodeLog.load(path)
    if suffix in (".json", ".csv"):
        return load_real_log(path)
    raise LogFormatError(
        f"{path}: unsupported log type {path.suffix or '(none)'!r} "
        "(expected .npz episode log, or .json / .csv real-robot log)"
    )


def evaluate_logs(paths: list[Path], profile: str, n_min: int | None) -> list[dict[str, Any]]:
    """``results_dict`` of every log (with per-metric details), each with its ``log`` path."""
    from followbench.metrics.compute import results_dict

    out = []
    for path in paths:
        log = load_any_log(path)
        out.append({"log": str(path), **results_dict(log, profile, n_min_steps=n_min, details=True)})
    return out


def _rows(result: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for name, value in result["metrics"].items():
        rows.append(
            {
                "metric": name,
                "value": value,
                "unit": result["units"].get(name, ""),
                "note": result["not_available"].get(name, ""),
            }
        )
    return rows


@click.command("evaluate")
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path, dir_okay=False))
@click.option(
    "--profile",
    type=click.Choice(["paper", "followbench", "followbench-v1"]),
    default=None,
    help="Metric semantics: the paper's equations (paper, default), ours (followbench), or the released "
    "evaluator's (followbench-v1, the default with --compat released).",
)
@click.option(
    "--compat",
    type=click.Choice(["followbench", "released"]),
    default="followbench",
    show_default=True,
    help="released: evaluate with the release's metric profile (followbench-v1) unless --profile is given.",
)
@click.option(
    "--n-min",
    "n_min",
    type=click.IntRange(min=1),
    default=None,
    help="N_min in steps (overrides the log's): sets the search timeout int(0.5 N_min) and N_max.",
)
@click.option("--json", "json_mode", is_flag=True, help="Print JSON (one object per log) instead of tables.")
def evaluate_cmd(logs: tuple[Path, ...], profile: str | None, compat: str, n_min: int | None, json_mode: bool) -> None:
    """Compute every metric of episode logs (.npz) and real-robot logs (.json, .csv)."""
    from followbench.compat import apply_compat

    results = evaluate_logs(list(logs), apply_compat(compat, profile=profile).profile, n_min)
    if json_mode:
        print_json(results)
        return
    for i, res in enumerate(results):
        if i:
            click.echo("")
        proto = res["protocol"]
        title = (
            f"{res['log']}  (profile {res['profile']}, source {res['source']}, {proto['n_steps']} steps, "
            f"N_min {proto['n_min_steps'] if proto['n_min_steps'] is not None else 'unknown'})"
        )
        print_table(_rows(res), ["metric", "value", "unit", "note"], title=title)
        counts = res["label_counts"]
        click.echo("steps: " + ", ".join(f"{k} {v}" for k, v in counts.items() if v or k != "unknown"))
