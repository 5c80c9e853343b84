"""``fb bench``, ``fb report``, ``fb export``: sweeps into a resumable results store."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import click

from followbench.cli.commands import timeout_options
from followbench.cli.outcome import outcome_counts, outcome_table
from followbench.cli.output import ensure_dir, ensure_parent, print_json, print_table, simulator_note
from followbench.errors import ParamError

_PLAIN_EVERY_S = 10.0


def _fmt_s(s: float | None) -> str:
    if s is None:
        return "?"
    s = round(s)
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class _ProgressView:
    """A rich progress bar on a TTY (stderr), plain periodic lines otherwise."""

    def __init__(self, enabled: bool, label: str) -> None:
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.label = label
        self._bar: Any = None
        self._task: Any = None
        self._last = 0.0

    def __enter__(self) -> _ProgressView:
        if self.enabled and self.tty:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[unsuccessful]} unsuccessful ({task.fields[failed]} errors)"),
                TextColumn("{task.fields[rate]} ep/s"),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                transient=False,
                console=_stderr_console(),
            )
            self._bar.__enter__()
        return self

    def __call__(self, p: Any) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            if self._task is None:
                self._task = self._bar.add_task(self.label, total=p.total, failed=0, unsuccessful=0, rate="-")
            self._bar.update(
                self._task, completed=p.done, failed=p.failed, unsuccessful=p.unsuccessful, rate=f"{p.rate:.2f}"
            )
            return
        now = time.perf_counter()
        if p.done == 0 or p.done == p.total or now - self._last >= _PLAIN_EVERY_S:
            self._last = now
            pct = 100.0 * p.done / p.total if p.total else 100.0
            click.echo(
                f"{self.label}: {p.done}/{p.total} episodes ({pct:.0f}%), {p.unsuccessful} unsuccessful "
                f"({p.failed} errors), "
                f"{p.rate:.2f} ep/s, elapsed {_fmt_s(p.elapsed_s)}, ETA {_fmt_s(p.eta_s)}",
                err=True,
            )

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(None, None, None)


def _stderr_console() -> Any:
    from rich.console import Console

    return Console(stderr=True)


def _split_csv(value: str | None) -> list[str] | None:
    if value is None:
        return None
    return [v.strip() for v in value.split(",") if v.strip()]


def _check_profile(profile: str) -> str:
    from followbench.metrics import PROFILES

    if profile not in PROFILES:
        raise ParamError(f"unknown metric profile {profile!r} (known: {', '.join(sorted(PROFILES))})")
    return profile


# ---------------------------------------------------------------------- fb bench


def _seed_selection(ctx: click.Context, param: click.Parameter, value: str | None) -> int | slice | None:
    from followbench.suite import parse_seed_selection

    if value is None:
        return None
    try:
        return parse_seed_selection(value)
    except ParamError as exc:
        msg = str(exc).removeprefix(f"seeds {value!r}: ")
        raise click.BadParameter(msg if f"{value}:" in msg else f"{msg}; got {value!r}") from None


@click.command("bench")
@click.argument("suite")
@click.option("--planners", default=None, metavar="A,B", help="Planners to run (default: the suite's, else all).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes (default: all CPUs).")
@click.option(
    "--executor",
    "executor_name",
    type=click.Choice(["inline", "process", "ray"]),
    default="process",
    show_default=True,
    help="Where episodes run.",
)
@click.option("--address", default=None, help="Ray cluster address (--executor ray; default: a local instance).")
@click.option(
    "--store",
    "store_path",
    type=click.Path(dir_okay=False),
    default="results.sqlite",
    show_default=True,
    help="Results store (SQLite); rerunning resumes into it.",
)
@click.option(
    "--seeds",
    default=None,
    callback=_seed_selection,
    metavar="N|A:B",
    help="Use only the first N seeds of each entry, or a shard: its seeds at positions A to B-1 "
    "(e.g. 8:20; same keys as the full run, docs/sweeps.md).",
)
@click.option(
    "--logs",
    "log_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Keep every episode log (.npz) under this folder (needed for replays in fb report).",
)
@click.option(
    "--profile",
    default=None,
    help="Metric profile: paper (default), followbench or followbench-v1 (default with --compat released).",
)
@click.option(
    "--compat",
    type=click.Choice(["followbench", "released"]),
    default=None,
    help="released: every released behaviour (robot, N_min, planner options, metric profile; docs/fidelity.md); "
    "explicit suite params and --profile win. Default: the suite's compat, else followbench.",
)
@click.option("--realtime", is_flag=True, help="Real-time mode: slow planners pay for their overruns.")
@click.option("--max-steps", type=click.IntRange(min=1), default=None, help="Override N_max of every episode.")
@click.option(
    "--simulator",
    default=None,
    help="Registered simulator to use (fb list simulators). Default: reference; released-sim with --compat released.",
)
@click.option("--chunksize", type=click.IntRange(min=1), default=None, help="Episodes per task (default: auto).")
@click.option("--limit", type=click.IntRange(min=0), default=None, help="Run at most N new episodes, then stop.")
@click.option("--retry-errors", is_flag=True, help="Rerun stored episodes that ended in an infrastructure error.")
@timeout_options
@click.option("--dry-run", is_flag=True, help="Count the episodes to run; run nothing.")
@click.option("--json", "json_mode", is_flag=True, help="Print the summary as JSON (no progress bar).")
def bench_cmd(
    suite: str,
    planners: str | None,
    workers: int | None,
    executor_name: str,
    address: str | None,
    store_path: str,
    seeds: int | slice | None,
    log_dir: str | None,
    profile: str | None,
    compat: str | None,
    realtime: bool,
    max_steps: int | None,
    simulator: str | None,
    chunksize: int | None,
    limit: int | None,
    retry_errors: bool,
    call_timeout: float | None,
    episode_timeout: float | None,
    dry_run: bool,
    json_mode: bool,
) -> None:
    """Run SUITE (a YAML file or a bundled suite name, e.g. quick) into a results store.

    Episodes already in the store are skipped, so rerunning the same command after an
    interruption resumes it; two fb bench on one store share the work. Ctrl-C and
    SIGTERM stop cleanly and keep what is stored (exit codes 130, 143).
    """
    from followbench.bench.executors import make_executor
    from followbench.bench.store import ResultStore
    from followbench.bench.sweep import jobs_from_suite, run_sweep
    from followbench.guard import TimeLimits
    from followbench.suite import load_suite

    profile = _check_profile(profile) if profile is not None else None
    s = load_suite(suite)
    jobs = jobs_from_suite(
        s,
        _split_csv(planners),
        seeds=seeds,
        profile=profile,
        compat=compat,
        realtime=realtime,
        max_steps=max_steps,
        simulator=simulator,
    )
    executor = make_executor(executor_name, workers, address=address, chunksize=chunksize)
    limits = TimeLimits.merge(dict(getattr(s, "timeouts", ())), {"call_s": call_timeout, "episode_s": episode_timeout})
    if dry_run:
        from followbench.bench.estimate import estimate_sweep, fmt_duration

        with ResultStore(store_path, readonly=True) if Path(store_path).exists() else _NoStore() as st:
            done = st.done_keys()
            stored_rows = st.rows() if done else []
        pending = [j for j in jobs if j.key not in done]
        todo = len(pending)
        names = sorted({j.planner for j in jobs})
        n_workers = int(getattr(executor, "workers", 1) or 1)
        est = estimate_sweep(pending, stored_rows, n_workers)
        info = {
            "suite": s.name,
            "episodes": len(jobs),
            "in_store": len(jobs) - todo,
            "to_run": todo,
            "planners": names,
            "executor": executor.describe(),
            "limits": {"call_s": limits.call_s, "episode_s": limits.episode_s},
            "estimate": est.as_dict(),
        }
        if json_mode:
            print_json(info)
        else:
            click.echo(
                f"suite {s.name}: {len(jobs)} episodes ({', '.join(names)}), "
                f"{len(jobs) - todo} already in {store_path}, {todo} to run on {executor.describe()}"
                f"{simulator_note(j.simulator for j in jobs)}"
            )
            for pe in est.planners:
                src = ", ".join(f"{n} from {k}" for k, n in sorted(pe.sources.items()))
                if pe.estimated:
                    part = "" if pe.estimated == pe.to_run else f" (for {pe.estimated} of them)"
                    click.echo(f"  {pe.planner}: {pe.to_run} episodes, CPU {fmt_duration(pe.cpu_s)}{part}; {src}")
                else:
                    modes = sorted({str(j.compat) for j in pending if j.planner == pe.planner} - {"followbench"})
                    click.echo(
                        f"  {pe.planner}: {pe.to_run} episodes, no estimate (no measured cost of this planner"
                        f"{' with --compat ' + ', '.join(modes) if modes else ''})"
                    )
            if any(pe.estimated for pe in est.planners):
                lower = "" if est.complete else "at least "
                click.echo(
                    f"estimate: {lower}{fmt_duration(est.cpu_s)} CPU, {lower}{fmt_duration(est.wall_s)} wall on "
                    f"{n_workers} worker(s) (mean cpu_s of measured episodes; followbench.bench.estimate)"
                )
        return
    if log_dir is not None:
        ensure_dir(log_dir, "--logs")
    ensure_parent(store_path, "--store")
    with ResultStore(store_path) as store:
        if store.recovered and not json_mode:
            click.echo(f"recovered {store.recovered} unsaved row(s) from {store.side_file}", err=True)
        label = f"{s.name}"
        if not json_mode:
            click.echo(
                f"suite {s.name}: {len(jobs)} episodes, {executor.describe()}, {limits.describe()}, store {store_path}"
                f"{simulator_note(j.simulator for j in jobs)}",
                err=True,
            )
        with _ProgressView(not json_mode, label) as view:
            summary = run_sweep(
                jobs,
                store,
                executor,
                log_dir=log_dir,
                on_progress=view,
                retry_errors=retry_errors,
                limit=limit,
                limits=limits,
            )
        counts = outcome_counts(store.outcomes(j.key for j in jobs))
    if json_mode:
        print_json({**summary.as_dict(), "outcomes": counts})
    else:
        rate = f", {summary.done / summary.elapsed_s:.2f} episodes/s" if summary.done and summary.elapsed_s else ""
        others = f", {summary.others} run by another fb bench on the store" if summary.others else ""
        click.echo(
            f"{'interrupted' if summary.interrupted else 'done'}: {summary.done} run, {summary.skipped} "
            f"skipped (already in the store){others}, {summary.remaining} remaining "
            f"in {_fmt_s(summary.elapsed_s)}{rate}"
        )
        _print_outcomes(counts, s.name, len(jobs))
        click.echo(f"store: {Path(store_path).absolute()}")
        if summary.interrupted or summary.remaining:
            click.echo("rerun the same command to resume", err=True)
    if summary.interrupted:
        sys.exit(143 if summary.signal == "SIGTERM" else 130)


def _print_outcomes(counts: dict[str, Any], suite: str, n_jobs: int) -> None:
    """The outcome table of the suite's episodes in the store: success (SR = 100) and every
    termination that occurred, per planner and in total."""
    n = counts["total"]["episodes"]
    if n == 0:
        return
    of = f"all {n}" if n == n_jobs else f"{n} of the {n_jobs}"
    rows, columns = outcome_table(counts)
    print_table(
        rows,
        columns,
        title=f"outcomes of {of} episodes of suite {suite} in the store (success: SR = 100; docs/metrics.md)",
    )


class _NoStore:
    def __enter__(self) -> _NoStore:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def done_keys(self) -> set[str]:
        return set()

    def rows(self) -> list[dict[str, Any]]:
        return []


# ---------------------------------------------------------------------- fb report


@click.command("report")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False),
    default="report",
    show_default=True,
    help="Folder for tables, figures and index.html.",
)
@click.option("--profile", default=None, help="Metric profile of the rows to report (default: the store's).")
@click.option("--no-replays", is_flag=True, help="Do not render replays of the worst failures.")
@click.option(
    "--boot",
    "n_boot",
    type=click.IntRange(min=100),
    default=2000,
    show_default=True,
    help="Bootstrap resamples for the 95% CIs.",
)
@click.option(
    "--results",
    "results_md",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write the results page (e.g. docs/results.md, figures beside it in results/) from INPUTS "
    "(stores and/or .csv.gz exports) instead of a report folder.",
)
@click.option("--claims", type=click.Path(dir_okay=False), default=None, help="--results: the claims file.")
@click.option(
    "--paper", type=click.Path(dir_okay=False), default=None, help="--results: the paper's numbers (paper.yaml)."
)
@click.option("--no-figures", is_flag=True, help="--results: write the page only (figure links as if drawn).")
@click.option(
    "--leaderboard",
    "board",
    is_flag=True,
    help="Rank the planners of INPUTS (stores and/or exports) with paired tests (same episodes).",
)
@click.option("--suite", default=None, help="--leaderboard: only the episodes of this suite (name or YAML file).")
@click.option(
    "--metric", default="sr", show_default=True, help="--leaderboard: the metric to rank on (any metric of the rows)."
)
@click.option(
    "--compat",
    type=click.Choice(["followbench", "released"]),
    default="followbench",
    show_default=True,
    help="--leaderboard: which compat mode's rows to rank.",
)
@click.option(
    "--markdown",
    "markdown_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="--leaderboard: also write the table as Markdown to this file.",
)
@click.option("--json", "json_mode", is_flag=True, help="Print what was written (or the leaderboard) as JSON.")
def report_cmd(
    inputs: tuple[str, ...],
    out_dir: str,
    profile: str | None,
    no_replays: bool,
    n_boot: int,
    results_md: str | None,
    claims: str | None,
    paper: str | None,
    no_figures: bool,
    board: bool,
    suite: str | None,
    metric: str,
    compat: str,
    markdown_path: str | None,
    json_mode: bool,
) -> None:
    """Reports from results stores.

    \b
    fb report STORE [--out DIR]          tables, figures, replays and index.html of one store
    fb report --results docs/results.md --claims results/claims.yaml --paper results/paper.yaml results/*.csv.gz
                                         the results page: the paper's suites, claims and figures
    fb report --leaderboard STORE... [--suite paper-cistats] [--metric sr]
                                         planners ranked with paired tests (McNemar / Wilcoxon, Holm)
    """
    if profile is not None:
        profile = _check_profile(profile)
    if results_md is not None and board:
        raise ParamError("--results and --leaderboard: choose one")
    if results_md is not None:
        _results(inputs, results_md, claims, paper, no_figures, n_boot, json_mode)
        return
    if board:
        _leaderboard(inputs, suite, metric, compat, profile, n_boot, markdown_path, json_mode)
        return
    for flag, given in (("--claims", claims), ("--paper", paper), ("--suite", suite), ("--markdown", markdown_path)):
        if given is not None:
            raise ParamError(f"{flag} needs --results or --leaderboard")
    if len(inputs) != 1:
        raise ParamError(f"fb report STORE takes one store, got {len(inputs)} (several: --results or --leaderboard)")
    from followbench.bench.report import build_report

    ensure_dir(out_dir, "--out")
    result = build_report(inputs[0], out_dir, profile=profile, replays=not no_replays, n_boot=n_boot)
    if json_mode:
        print_json(result.as_dict())
        return
    for w in result.warnings:
        click.echo(f"warning: {w}", err=True)
    click.echo(
        f"{result.n_rows} episodes, {len(result.tables)} tables, {len(result.figures)} figures, "
        f"{len(result.replays)} replays"
    )
    click.echo(f"wrote {Path(result.index).absolute()}")


def _results(
    inputs: tuple[str, ...],
    out: str,
    claims: str | None,
    paper: str | None,
    no_figures: bool,
    n_boot: int,
    json_mode: bool,
) -> None:
    from followbench.bench.results_doc import build_results_doc, results_command

    for flag, path in (("--claims", claims), ("--paper", paper)):
        if path is not None and not Path(path).is_file():
            raise ParamError(f"{flag}: {path}: no such file")
    ensure_parent(out, "--results")
    cmd = results_command(out, inputs, claims, paper)
    doc = build_results_doc(
        list(inputs), out, claims=claims, paper=paper, figures=not no_figures, n_boot=n_boot, command=cmd
    )
    if json_mode:
        print_json(doc.as_dict())
        return
    verdicts: dict[str, int] = {}
    for _, _, v in doc.claims:
        verdicts[v] = verdicts.get(v, 0) + 1
    click.echo(
        f"{doc.n_rows} episodes, {len(doc.figures)} figures, claims: "
        + (", ".join(f"{n} {v}" for v, n in sorted(verdicts.items())) or "none")
    )
    if doc.missing:
        click.echo("still to run:", err=True)
        for c in doc.missing:
            click.echo(f"  {c}", err=True)
    click.echo(f"wrote {Path(out).absolute()}")


def _leaderboard(
    inputs: tuple[str, ...],
    suite: str | None,
    metric: str,
    compat: str,
    profile: str | None,
    n_boot: int,
    markdown_path: str | None,
    json_mode: bool,
) -> None:
    from followbench.bench.inputs import load_inputs, members
    from followbench.bench.leaderboard import leaderboard
    from followbench.bench.results_doc import board_markdown
    from followbench.errors import FollowbenchError

    rows = [r for r in load_inputs(list(inputs)) if r["compat"] == compat]
    profiles = sorted({str(r.get("profile")) for r in rows})
    if profile is None and len(profiles) > 1:
        raise ParamError(f"the {compat} rows have several metric profiles ({', '.join(profiles)}): pass --profile")
    if profile is not None:
        rows = [r for r in rows if r.get("profile") == profile]
    where = f"{', '.join(inputs)} (compat {compat}{f', profile {profile}' if profile else ''})"
    if suite is not None:
        from followbench.suite import load_suite

        s = load_suite(suite)
        rows = [m.row for m in members(s, rows)]
        where += f", suite {s.name}"
    if not rows:
        raise FollowbenchError(f"{where}: no episodes to rank")
    if not any(metric in (r.get("metrics") or {}) for r in rows):
        known = sorted({k for r in rows for k in (r.get("metrics") or {})})
        raise ParamError(f"--metric: no row has metric {metric!r} (the rows have: {', '.join(known)})")
    board = leaderboard(rows, metric, n_boot=n_boot, label=f"cli|{suite}|{compat}")
    if markdown_path is not None:
        ensure_parent(markdown_path, "--markdown")
        Path(markdown_path).write_text("\n".join(board_markdown(board)) + "\n", encoding="utf-8")
    if json_mode:
        print_json(board.as_dict())
        return
    from followbench.bench.results_doc import _ci

    table = []
    for st in board.standings:
        row: dict[str, Any] = {"rank": "–" if st.rank is None else st.rank, "planner": st.planner, "episodes": st.n}
        for m, lab, _ in board.shown:
            row[lab] = _ci(st.summaries.get(m))
        if metric not in {m for m, _, _ in board.shown}:
            row[metric] = _ci(st.summaries.get(metric))
        t = st.vs_leader
        row["vs leader"] = (
            "–"
            if t is None
            else f"{t.mean_diff:+.1f} ({t.n_pairs} pairs) p_Holm {st.p_vs_leader:.3g}"
            if t.n_pairs
            else "no common episodes"
            if st.rank is not None
            else "not ranked: no common episodes with any other planner"
        )
        row["beats"] = ", ".join(st.beats) or "–"
        table.append(row)
    columns = list(table[0])
    print_table(
        table,
        columns,
        title=f"{where}: ranked on {metric}; rank = 1 + planners significantly better (paired "
        f"{'McNemar' if metric in ('sr',) else 'tests'}, Holm, alpha {board.alpha}); cells mean [95% CI]",
        wrap=("beats",),
    )


# ---------------------------------------------------------------------- fb export


@click.command("export")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet"]), default="csv", show_default=True)
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Output file (default: the store's name with .csv / .parquet; --compact: .csv.gz).",
)
@click.option(
    "--compact",
    is_flag=True,
    help="Only the columns fb report --results needs, floats exact, gzip when --out ends in .gz "
    "(the committed inputs of docs/results.md: results/README.md). Takes several inputs (stores "
    "and compact exports, e.g. a sweep's shards) and writes each episode once, ordered by key.",
)
def export_cmd(inputs: tuple[str, ...], fmt: str, out_path: str | None, compact: bool) -> None:
    """Export a results store to CSV or Parquet: one row per episode, one column per metric.

    With --compact, INPUTS may be several stores and compact exports (.csv / .csv.gz), merged
    into one export: the shards of a sweep (fb bench --seeds 0:8 and --seeds 8:20 into two
    stores) give the bytes one store of both would."""
    from followbench.bench.report import export_store

    if compact:
        from followbench.bench.inputs import merge_compact

        if fmt != "csv":
            raise ParamError("--compact writes CSV (.csv or .csv.gz), not --format parquet")
        if out_path is None and len(inputs) > 1:
            raise ParamError("several inputs need --out (the merged export's path)")
        out = ensure_parent(Path(out_path) if out_path else Path(inputs[0]).with_suffix(".csv.gz"), "--out")
        n = merge_compact(inputs, out)
        click.echo(f"wrote {n} rows to {out}")
        return
    if len(inputs) > 1:
        raise ParamError("several inputs are merged by --compact only; export one store at a time")
    store_path = inputs[0]
    out = ensure_parent(Path(out_path) if out_path else Path(store_path).with_suffix(f".{fmt}"), "--out")
    n = export_store(store_path, out, fmt)
    click.echo(f"wrote {n} rows to {out}")


__all__ = ["bench_cmd", "export_cmd", "report_cmd"]
