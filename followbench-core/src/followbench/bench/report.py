"""Reports from a results store: paper-style tables, figures, an ``index.html``, exports.

:func:`build_report` writes into ``out_dir``:

* ``table_family.{md,csv}``: per planner x scenario family (trajectory, crowd, layout,
  extra, and ``all``): SR, ASR, TVR, TinTPerson, TinPrivate, PL, AvgVel, AvgAcc, Jerk and
  planning time, as mean +- std and a 95% percentile-bootstrap CI
  (:func:`followbench.metrics.aggregate.summarize`; seeded, so reports are reproducible);
* ``table_scenario.{md,csv}`` (per planner x scenario), ``table_follow.{md,csv}`` (back vs
  side), ``terminations.{md,csv}`` (why episodes ended);
* figures (PNG and SVG): ``bars_<metric>`` (by planner and family), ``bars_overview``,
  ``curve_humans`` (over the number of humans), ``curve_occupancy`` (corridor /
  intersection width, doorway gap, cluttered obstacles), ``curve_distance`` (following
  distance), ``back_vs_side``; a curve figure is skipped when the store has no variation
  of its parameter;
* ``replays/<planner>.gif``: each planner's worst failure (earliest collision first, then
  planner errors, then losses), when episode logs were kept (``fb bench --logs``);
* ``index.html``: all of the above on one static page.

:func:`export_store` writes the store as CSV or Parquet, one column per metric.
"""

from __future__ import annotations

import csv
import html
import math
import zlib
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from followbench.bench.inputs import scene_params
from followbench.bench.store import COLUMN_NAMES, JSON_COLUMNS, ResultStore, StoreError
from followbench.errors import FollowbenchError

__all__ = ["REPORT_METRICS", "ReportResult", "build_report", "export_store", "load_rows"]

#: (metric name, column label, unit) of the report tables, in the paper's order.
REPORT_METRICS: tuple[tuple[str, str, str], ...] = (
    ("sr", "SR", "%"),
    ("asr", "ASR", "%"),
    ("tvr", "TVR", "%"),
    ("tin_tperson", "TinTPerson", "%"),
    ("tin_private", "TinPrivate", "%"),
    ("path_length", "PL", "m"),
    ("avg_velocity", "AvgVel", "m/s"),
    ("avg_acceleration", "AvgAcc", "m/s²"),
    ("jerk", "Jerk", "m/s³"),
    ("plan_time_mean_ms", "Plan time", "ms"),
)
FAMILY_ORDER = ("trajectory", "crowd", "layout", "extra")
OCCUPANCY_PARAMS = ("width", "gap", "obstacles")
_SKIP_VARY = ("follow", "distance", "side")


@dataclass(slots=True)
class ReportResult:
    """What :func:`build_report` wrote."""

    index: Path
    n_rows: int
    tables: list[Path] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    replays: dict[str, Path] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "index": str(self.index),
            "n_rows": self.n_rows,
            "tables": [str(p) for p in self.tables],
            "figures": [str(p) for p in self.figures],
            "replays": {k: str(v) for k, v in self.replays.items()},
            "warnings": self.warnings,
        }


# ---------------------------------------------------------------------- data


def load_rows(store_path: str | Path, profile: str | None = None) -> tuple[list[dict[str, Any]], str | None]:
    """Decoded rows of one metric profile (default: the store's only profile, else ``paper``).

    Rows run with ``compat`` other than ``followbench`` are labelled ``<planner> [<compat>]``, so
    that a store holding default and released runs reports them side by side, never pooled."""
    with ResultStore(store_path, create=False, readonly=True) as store:
        profiles = store.profiles()
        if profile is None:
            profile = (
                profiles[0]
                if len(profiles) == 1
                else ("paper" if "paper" in profiles else (profiles[0] if profiles else None))
            )
        elif profiles and profile not in profiles:
            raise StoreError(f"{store_path}: no rows with metric profile {profile!r} (it has: {', '.join(profiles)})")
        rows = store.rows(where="WHERE profile = ?", args=(profile,)) if profile is not None else []
    for r in rows:  # released-mode rows are their own planner in every table: never pooled with the defaults
        compat = r.get("compat")
        if compat not in (None, "followbench"):
            r["planner"] = f"{r['planner']} [{compat}]"
    return rows, profile


def _value(row: dict[str, Any], metric: str) -> float | None:
    v = row["metrics"].get(metric)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def _summary(rows: Sequence[dict[str, Any]], metric: str, label: str, n_boot: int) -> Any:
    import numpy as np

    from followbench.metrics.aggregate import summarize

    rng = np.random.default_rng(zlib.crc32(f"{label}|{metric}".encode()))
    return summarize([_value(r, metric) for r in rows], rng, n_boot=n_boot)


def _group(rows: Iterable[dict[str, Any]], key: Callable[[dict[str, Any]], Any]) -> dict[Any, list[dict[str, Any]]]:
    out: dict[Any, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        out[key(r)].append(r)
    return out


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    a = abs(x)
    if a >= 100:
        return f"{x:.1f}"
    if a >= 1:
        return f"{x:.2f}"
    return f"{x:.{digits}f}"


def _cell(s: Any) -> str:
    if s is None or s.mean is None:
        return "n/a"
    text = _fmt(s.mean)
    if s.std is not None:
        text += f" ± {_fmt(s.std)}"
    if s.ci_low is not None:
        text += f" [{_fmt(s.ci_low)}, {_fmt(s.ci_high)}]"
    return text


# ---------------------------------------------------------------------- tables


@dataclass(slots=True)
class _Table:
    name: str
    title: str
    group_cols: tuple[str, ...]
    groups: list[tuple[tuple[Any, ...], list[dict[str, Any]]]]
    summaries: dict[tuple[Any, ...], dict[str, Any]] = field(default_factory=dict)


def _table(
    name: str,
    title: str,
    cols: tuple[str, ...],
    rows: list[dict[str, Any]],
    key: Callable[[dict[str, Any]], tuple[Any, ...]],
    n_boot: int,
    order: Callable[[tuple[Any, ...]], Any] | None = None,
) -> _Table:
    grouped = _group(rows, key)
    keys = sorted(grouped, key=order or (lambda k: tuple(str(x) for x in k)))
    t = _Table(name, title, cols, [(k, grouped[k]) for k in keys])
    for k, rs in t.groups:
        label = "|".join(str(x) for x in k)
        t.summaries[k] = {m: _summary(rs, m, f"{name}|{label}", n_boot) for m, _, _ in REPORT_METRICS}
    return t


def _write_table(t: _Table, out_dir: Path) -> list[Path]:
    md = out_dir / f"{t.name}.md"
    lines = [f"# {t.title}", "", "Cells: mean ± std [95% bootstrap CI of the mean]; n = episodes.", ""]
    head = [*t.group_cols, "n", *(f"{lab} ({unit})" for _, lab, unit in REPORT_METRICS)]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "|".join("---" for _ in head) + "|")
    for k, rs in t.groups:
        cells = [*(str(x) for x in k), str(len(rs)), *(_cell(t.summaries[k][m]) for m, _, _ in REPORT_METRICS)]
        lines.append("| " + " | ".join(cells) + " |")
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    path_csv = out_dir / f"{t.name}.csv"
    with open(path_csv, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([*t.group_cols, "metric", "n", "n_valid", "mean", "std", "median", "ci_low", "ci_high"])
        for k, _rs in t.groups:
            for m, _, _ in REPORT_METRICS:
                s = t.summaries[k][m]
                w.writerow([*k, m, s.n, s.n_valid, s.mean, s.std, s.median, s.ci_low, s.ci_high])
    return [md, path_csv]


def _terminations(rows: list[dict[str, Any]], out_dir: Path) -> tuple[list[Path], list[str], list[list[Any]]]:
    kinds = sorted({str(r["termination"]) for r in rows})
    by = _group(rows, lambda r: r["planner"])
    table = [
        [p, len(rs), *(sum(1 for r in rs if str(r["termination"]) == k) for k in kinds)] for p, rs in sorted(by.items())
    ]
    head = ["planner", "n", *kinds]
    md = out_dir / "terminations.md"
    lines = ["# Why episodes ended", "", "| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in table]
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    path_csv = out_dir / "terminations.csv"
    with open(path_csv, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        w.writerows(table)
    return [md, path_csv], head, table


# ---------------------------------------------------------------------- figures


def _family_order(k: tuple[Any, ...]) -> tuple[Any, ...]:
    fam = k[1] if len(k) > 1 else k[0]
    rank = FAMILY_ORDER.index(fam) if fam in FAMILY_ORDER else (len(FAMILY_ORDER) + (fam == "all"))
    return (str(k[0]), rank, str(fam))


def _figure(ncols: int, nrows: int = 1, w: float = 4.2, h: float = 3.2) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w * ncols, h * nrows), dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _save(fig: Any, out_dir: Path, name: str) -> list[Path]:
    fig.tight_layout()
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.svg"]
    for p in paths:
        fig.savefig(p)
    return paths


def _colors(planners: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {p: cmap(i % 10) for i, p in enumerate(planners)}


def _bars(
    ax: Any,
    groups: Sequence[str],
    planners: Sequence[str],
    stats: dict[tuple[str, str], Any],
    colors: dict[str, Any],
    ylabel: str | None = None,
    title: str | None = None,
    *,
    error_lw: float | None = 0.8,
    rotate: bool = True,
) -> None:
    """Grouped bars of each planner's mean with its 95 % CI as error bars (``stats[(planner, group)]``);
    ``error_lw`` None: matplotlib's default error-bar width; ``rotate``: slant more than 4 labels."""
    import numpy as np

    n = max(1, len(planners))
    width = 0.8 / n
    x = np.arange(len(groups))
    for i, p in enumerate(planners):
        means, lo, hi = [], [], []
        for g in groups:
            s = stats.get((p, g))
            m = s.mean if s is not None and s.mean is not None else float("nan")
            means.append(m)
            lo.append(m - s.ci_low if s is not None and s.ci_low is not None else 0.0)
            hi.append(s.ci_high - m if s is not None and s.ci_high is not None else 0.0)
        ax.bar(
            x + (i - (n - 1) / 2) * width,
            means,
            width,
            yerr=[lo, hi],
            capsize=2,
            color=colors[p],
            label=p,
            **({} if error_lw is None else {"error_kw": {"lw": error_lw}}),
        )
    if rotate:
        ax.set_xticks(x, groups, rotation=20 if len(groups) > 4 else 0)
    else:
        ax.set_xticks(x, groups)
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    if title is not None:
        ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", color="0.9")
    ax.set_axisbelow(True)


def _bar_figures(fam: _Table, planners: list[str], out_dir: Path) -> list[Path]:
    colors = _colors(planners)
    families = [f for f in (*FAMILY_ORDER, "all") if any(k[1] == f for k, _ in fam.groups)]
    paths: list[Path] = []
    overview, axes = _figure(5, 2, w=3.6, h=3.0)
    for i, (m, lab, unit) in enumerate(REPORT_METRICS):
        stats = {(k[0], k[1]): fam.summaries[k][m] for k, _ in fam.groups}
        fig, ax = _figure(1, 1, w=max(5.0, 1.1 * len(families) * max(1, len(planners)) ** 0.5 + 2), h=3.4)
        _bars(ax[0][0], families, planners, stats, colors, f"{lab} [{unit}]", f"{lab} by planner and family")
        ax[0][0].legend(fontsize=7, ncols=min(4, len(planners)))
        paths += _save(fig, out_dir, f"bars_{m}")
        _bars(axes[i // 5][i % 5], families, planners, stats, colors, unit, lab)
    handles, labels = axes[0][0].get_legend_handles_labels()
    overview.legend(
        handles, labels, loc="upper center", ncols=min(8, len(planners)), fontsize=8, bbox_to_anchor=(0.5, 1.0)
    )
    overview.tight_layout(rect=(0, 0, 1, 0.94))
    for p in (out_dir / "bars_overview.png", out_dir / "bars_overview.svg"):
        overview.savefig(p)
        paths.append(p)
    return paths


def _param(row: dict[str, Any], name: str) -> Any:
    if name == "humans":
        return row.get("n_humans") if row.get("n_humans") is not None else row["scenario_params"].get("humans")
    return row["scenario_params"].get(name)


def _sweep_rows(rows: list[dict[str, Any]], var: str) -> list[dict[str, Any]]:
    """Of one scenario's rows, those of the largest set where only ``var`` varies (the
    other scenario parameters fixed; back and side are drawn as separate lines), so a
    curve is not confounded by another grid."""

    def others(r: dict[str, Any]) -> tuple[Any, ...]:
        skip = {var, "humans"} if var == "humans" else {var}
        return tuple(sorted((k, str(v)) for k, v in scene_params(r).items() if k not in skip and k not in _SKIP_VARY))

    best: list[dict[str, Any]] = []
    best_n = 1
    for rs in _group(rows, others).values():
        n = len({_param(r, var) for r in rs if _param(r, var) is not None})
        if n > best_n or (n == best_n and n > 1 and len(rs) > len(best)):
            best, best_n = rs, n
    return best


def _curve(
    ax: Any,
    rows: list[dict[str, Any]],
    var: str,
    metric: str,
    planners: list[str],
    colors: dict[str, Any],
    n_boot: int,
    title: str,
    xlabel: str,
    style_by_follow: bool = False,
) -> bool:
    drawn = False
    for p in planners:
        prs = [r for r in rows if r["planner"] == p]
        for follow, frs in sorted(
            _group(prs, lambda r: r["follow"] if style_by_follow else "").items(), key=lambda kv: str(kv[0])
        ):
            by_x = _group((r for r in frs if _param(r, var) is not None), lambda r: float(_param(r, var)))
            xs = sorted(by_x)
            if len(xs) < 2:
                continue
            ss = [_summary(by_x[x], metric, f"curve|{title}|{p}|{follow}|{x}", n_boot) for x in xs]
            ys = [s.mean if s.mean is not None else float("nan") for s in ss]
            lo = [s.ci_low if s.ci_low is not None else y for s, y in zip(ss, ys)]
            hi = [s.ci_high if s.ci_high is not None else y for s, y in zip(ss, ys)]
            ls = "--" if follow == "side" else "-"
            label = f"{p} ({follow})" if style_by_follow else p
            ax.plot(xs, ys, marker="o", ms=3, ls=ls, color=colors[p], label=label)
            ax.fill_between(xs, lo, hi, color=colors[p], alpha=0.12, lw=0)
            drawn = True
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.grid(True, color="0.9")
    return drawn


def _curve_figures(rows: list[dict[str, Any]], planners: list[str], out_dir: Path, n_boot: int) -> list[Path]:
    colors = _colors(planners)
    labels = {m: (lab, unit) for m, lab, unit in REPORT_METRICS}
    paths: list[Path] = []
    by_scenario = _group(rows, lambda r: r["scenario"])
    # over the number of humans and over occupancy: one panel per scenario with variation
    for variables, fname in ((("humans",), "curve_humans"), (OCCUPANCY_PARAMS, "curve_occupancy")):
        panels = []
        for scen, srs in sorted(by_scenario.items()):
            for var in variables:
                sel = _sweep_rows(srs, var)
                if sel:
                    panels.append((scen, var, sel))
        if not panels:
            continue
        metrics = ("sr", "tin_private") if fname == "curve_humans" else ("sr", "tvr")
        fig, axes = _figure(len(panels), len(metrics), w=3.6, h=2.9)
        for j, (scen, var, sel) in enumerate(panels):
            for i, m in enumerate(metrics):
                _curve(
                    axes[i][j],
                    sel,
                    var,
                    m,
                    planners,
                    colors,
                    n_boot,
                    f"{scen}: {labels[m][0]}",
                    var,
                    style_by_follow=True,
                )
                axes[i][j].set_ylabel(f"{labels[m][0]} [{labels[m][1]}]")
        axes[0][0].legend(fontsize=7)
        paths += _save(fig, out_dir, fname)
    # following distance, pooled over scenarios (back solid, side dashed)
    dist_rows = [r for srs in by_scenario.values() for r in _sweep_rows(srs, "distance")]
    if dist_rows:
        fig, axes = _figure(3, 1, w=4.0, h=3.1)
        for i, m in enumerate(("sr", "tvr", "tin_tperson")):
            _curve(
                axes[0][i],
                dist_rows,
                "distance",
                m,
                planners,
                colors,
                n_boot,
                labels[m][0],
                "following distance [m]",
                style_by_follow=True,
            )
            axes[0][i].set_ylabel(f"{labels[m][0]} [{labels[m][1]}]")
        axes[0][0].legend(fontsize=7)
        paths += _save(fig, out_dir, "curve_distance")
    # back vs side
    modes = sorted({str(r["follow"]) for r in rows if r["follow"]})
    if len(modes) >= 2:
        fig, axes = _figure(3, 1, w=4.0, h=3.1)
        mode_colors = _colors(modes)
        for i, m in enumerate(("sr", "tvr", "tin_tperson")):
            stats = {
                (mode, p): _summary(rs, m, f"follow|{p}|{mode}", n_boot)
                for (p, mode), rs in _group(rows, lambda r: (r["planner"], str(r["follow"]))).items()
            }
            _bars(
                axes[0][i],
                planners,
                modes,
                stats,
                mode_colors,
                f"{labels[m][0]} [{labels[m][1]}]",
                f"{labels[m][0]}: back vs side",
            )
        axes[0][0].legend(fontsize=7)
        paths += _save(fig, out_dir, "back_vs_side")
    return paths


# ---------------------------------------------------------------------- replays


_SEVERITY = {"collision": 0, "planner_error": 1, "lost": 2, "timeout": 3}


def worst_failures(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """planner -> its worst unsuccessful episode that has a log: collisions first (the
    earliest in the episode), then planner errors, losses, others; ties by lower TVR."""
    out: dict[str, dict[str, Any]] = {}
    for p, rs in _group(rows, lambda r: r["planner"]).items():
        fails = [r for r in rs if r["success"] == 0 and r.get("log_path") and Path(r["log_path"]).is_file()]
        if not fails:
            continue

        def score(r: dict[str, Any]) -> tuple[Any, ...]:
            frac = (r["steps"] or 0) / max(1, r["max_steps"] or r["steps"] or 1)
            tvr = _value(r, "tvr")
            return (_SEVERITY.get(str(r["termination"]), 4), frac, tvr if tvr is not None else 100.0, r["key"])

        out[p] = min(fails, key=score)
    return out


def _replays(rows: list[dict[str, Any]], out_dir: Path, warnings: list[str]) -> dict[str, tuple[Path, dict]]:
    from followbench.episode import EpisodeLog
    from followbench.replay import render_log

    out: dict[str, tuple[Path, dict]] = {}
    worst = worst_failures(rows)
    if not worst:
        unsuccessful = [r for r in rows if r["success"] == 0]
        logged = [r for r in unsuccessful if r.get("log_path")]
        if logged:
            warnings.append(
                f"no replays: the episode logs of the {len(logged)} unsuccessful episode(s) are not where the "
                f"store says (moved or deleted?), e.g. {logged[0]['log_path']}"
            )
        elif unsuccessful:
            warnings.append(
                f"no replays: none of the {len(unsuccessful)} unsuccessful episode(s) kept its episode log; "
                "run fb bench with --logs DIR to keep logs (into a new --store: episodes already in a store "
                "are not run again)"
            )
    if worst:
        (out_dir / "replays").mkdir(exist_ok=True)
    for p, r in sorted(worst.items()):
        try:
            log = EpisodeLog.load(r["log_path"])
            stride = max(1, math.ceil(log.n_samples / 80))
            path = render_log(log, out_dir / "replays" / f"{_safe(p)}.gif", fps=10, stride=stride)
            out[p] = (path, r)
        except FollowbenchError as exc:
            warnings.append(f"replay of {p}'s worst failure: {exc}")
    return out


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


# ---------------------------------------------------------------------- html


def _html_table(head: Sequence[str], body: Iterable[Sequence[Any]]) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in head)
    rows = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in body)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{rows}</tbody></table>"


def _html_stats(t: _Table) -> str:
    head = [*t.group_cols, "n", *(f"{lab} ({unit})" for _, lab, unit in REPORT_METRICS)]
    body = [[*k, len(rs), *(_cell(t.summaries[k][m]) for m, _, _ in REPORT_METRICS)] for k, rs in t.groups]
    return _html_table(head, body)


_CSS = """body{font-family:system-ui,sans-serif;margin:2em;max-width:1500px;color:#222}
table{border-collapse:collapse;font-size:12px;margin:0.5em 0 1.5em}th,td{border:1px solid #ccc;padding:3px 6px;
text-align:right}th{background:#f3f3f3}td:first-child,td:nth-child(2){text-align:left}
img{max-width:100%;border:1px solid #eee;margin:0.3em 0}figure{margin:1em 0}figcaption{font-size:12px;color:#555}
.small{color:#666;font-size:13px}"""


def _index(
    out_dir: Path,
    store_path: str,
    profile: str | None,
    rows: list[dict[str, Any]],
    tables: list[_Table],
    term: tuple[list[str], list[list[Any]]],
    figures: list[Path],
    replays: dict[str, tuple[Path, dict]],
) -> Path:
    planners = sorted({r["planner"] for r in rows})
    scenarios = sorted({r["scenario"] for r in rows})
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>followbench report</title>"
        f"<style>{_CSS}</style></head><body>",
        "<h1>followbench report</h1>",
        f"<p class='small'>store <code>{html.escape(store_path)}</code>, metric profile "
        f"<b>{html.escape(str(profile))}</b>, {len(rows)} episodes, {len(planners)} planner(s): "
        f"{html.escape(', '.join(planners))}; {len(scenarios)} scenario(s). Generated "
        f"{datetime.now(UTC).isoformat(timespec='seconds')}. Cells: mean ± std [95% bootstrap CI].</p>",
    ]
    for t in tables:
        parts.append(
            f"<h2>{html.escape(t.title)}</h2><p class='small'><a href='{t.name}.md'>Markdown</a> · "
            f"<a href='{t.name}.csv'>CSV</a></p>{_html_stats(t)}"
        )
    parts.append(
        "<h2>Why episodes ended</h2><p class='small'><a href='terminations.csv'>CSV</a></p>" + _html_table(*term)
    )
    parts.append("<h2>Figures</h2>")
    for f in figures:
        if f.suffix == ".png":
            svg = f.with_suffix(".svg").name
            parts.append(
                f"<figure><img src='{f.name}' alt='{f.stem}'><figcaption>{f.stem} "
                f"(<a href='{svg}'>SVG</a>)</figcaption></figure>"
            )
    parts.append("<h2>Worst failure of each planner</h2>")
    if replays:
        items = []
        for p, (path, r) in sorted(replays.items()):
            rel = path.relative_to(out_dir).as_posix()
            items.append(
                f"<li><a href='{rel}'>{html.escape(p)}</a>: {html.escape(str(r['termination']))} after "
                f"{r['steps']} steps in {html.escape(r['scenario'])} (seed {r['seed']}, {r['follow']} "
                f"{r['distance']} m)</li>"
            )
        parts.append("<ul>" + "".join(items) + "</ul>")
    else:
        parts.append(
            "<p class='small'>No replays: no failure with a kept episode log (run <code>fb bench "
            "--logs DIR</code> to keep logs).</p>"
        )
    parts.append("</body></html>")
    index = out_dir / "index.html"
    index.write_text("\n".join(parts), encoding="utf-8")
    return index


# ---------------------------------------------------------------------- entry points


def build_report(
    store_path: str | Path, out_dir: str | Path, *, profile: str | None = None, replays: bool = True, n_boot: int = 2000
) -> ReportResult:
    """Write tables, figures, replays and ``index.html`` for ``store_path`` into ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    rows, profile = load_rows(store_path, profile)
    if not rows:
        raise StoreError(f"{store_path}: no episodes to report")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    planners = sorted({r["planner"] for r in rows})
    fam_rows = rows + [dict(r, family="all") for r in rows]
    fam = _table(
        "table_family",
        "Per planner and scenario family",
        ("planner", "family"),
        fam_rows,
        lambda r: (r["planner"], str(r["family"] or "extra")),
        n_boot,
        order=_family_order,
    )
    scen = _table(
        "table_scenario",
        "Per planner and scenario",
        ("planner", "scenario"),
        rows,
        lambda r: (r["planner"], r["scenario"]),
        n_boot,
    )
    fol = _table(
        "table_follow",
        "Back vs side following",
        ("planner", "follow"),
        rows,
        lambda r: (r["planner"], str(r["follow"])),
        n_boot,
    )
    result = ReportResult(index=out / "index.html", n_rows=len(rows))
    for t in (fam, scen, fol):
        result.tables += _write_table(t, out)
    term_paths, term_head, term_body = _terminations(rows, out)
    result.tables += term_paths
    result.figures += _bar_figures(fam, planners, out)
    result.figures += _curve_figures(rows, planners, out, n_boot)
    rep = _replays(rows, out, result.warnings) if replays else {}
    result.replays = {p: path for p, (path, _) in rep.items()}
    result.index = _index(
        out, str(store_path), profile, rows, [fam, scen, fol], (term_head, term_body), result.figures, rep
    )
    return result


def export_store(store_path: str | Path, out_path: str | Path, fmt: str = "csv") -> int:
    """Write every row of the store to ``out_path`` (CSV or Parquet), metrics as
    ``metric.<name>`` columns; returns the number of rows."""
    if fmt not in ("csv", "parquet"):
        raise FollowbenchError(f"unknown export format {fmt!r} (known: csv, parquet)")
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
            import pyarrow.parquet  # noqa: F401
        except ImportError:
            raise FollowbenchError(
                "Parquet export needs pyarrow: pip install 'followbench-core[parquet]' (or use --format csv)"
            ) from None
    with ResultStore(store_path, create=False, readonly=True) as store:
        rows = store.rows()
    names: dict[str, None] = {}
    for r in rows:
        for k in r["metrics"]:
            names.setdefault(k, None)
    plain = [c for c in COLUMN_NAMES if c not in ("metrics", "not_available")]
    flat = []
    for r in rows:
        d: dict[str, Any] = {}
        for c in plain:
            v = r[c]
            if c in JSON_COLUMNS:
                from followbench.bench.jobs import dumps

                v = dumps(v)
            d[c] = v
        for k in names:
            v = r["metrics"].get(k)
            d[f"metric.{k}"] = v
        flat.append(d)
    columns = [*plain, *(f"metric.{k}" for k in names)]
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "csv":
        with open(out, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=columns)
            w.writeheader()
            w.writerows(flat)
    else:
        import pyarrow as pa
        import pyarrow.parquet as pq

        # metric columns mix numbers and labels (termination): labels as strings, numbers as float
        data: dict[str, list[Any]] = {c: [d[c] for d in flat] for c in columns}
        for c in columns:
            if c.startswith("metric.") and any(isinstance(v, str) for v in data[c]):
                data[c] = [None if v is None else str(v) for v in data[c]]
            elif c.startswith("metric."):
                data[c] = [None if v is None else float(v) for v in data[c]]
        pq.write_table(pa.table(data), out)
    return len(flat)
