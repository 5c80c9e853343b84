"""The figures of the results page, in the style of the paper's: tab:ciStats as bars beside the
paper's values, Fig. expAverage (families x metrics), Fig. expHumanOccupancy (SR, ASR, TVR over
the human number and occupancy levels, back solid and side dashed) and Fig. expFollowDist (over
the following distance). A figure is drawn only for a mode whose inputs have its episodes.
PNG without a software tag, so a figure depends only on the data and the matplotlib version."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

from followbench.bench.inputs import base_scenario
from followbench.bench.leaderboard import summary
from followbench.bench.report import _bars as _report_bars

__all__ = ["draw_figures", "figure_names"]

_AVG_METRICS = (
    ("sr", "SR (%)"),
    ("asr", "ASR (%)"),
    ("tvr", "TVR (%)"),
    ("tin_tperson", "TinTPerson (%)"),
    ("tin_private", "TinPrivate (%)"),
    ("path_length", "PL (m)"),
    ("avg_velocity", "AvgVel (m/s)"),
    ("avg_acceleration", "AvgAcc (m/s²)"),
    ("jerk", "Jerk (m/s³)"),
)
_CURVE_METRICS = (("sr", "SR (%)"), ("asr", "ASR (%)"), ("tvr", "TVR (%)"))


def _plan(ctx: Any) -> list[tuple[str, str, tuple[str, str]]]:
    from followbench.bench.results_doc import CISTATS, _mode_slug

    out = []
    for mode in ctx.modes:
        slug = _mode_slug(mode)
        mem = {n: ctx.full(mode, n) for n in ctx.members[mode]}
        if mem[CISTATS]:
            out.append((f"cistats{slug}", "cistats", mode))
        if mem["paper-table5"]:
            out.append((f"expAverage{slug}", "average", mode))
        if any(m.level is not None for s in ("dynamic-h", "layout-h", "layout-o") for m in mem[s]):
            out.append((f"expHumanOccupancy{slug}", "occupancy", mode))
        if any(m.level is not None for s in ("dynamic-f", "layout-f") for m in mem[s]):
            out.append((f"expFollowDist{slug}", "distance", mode))
    return out


def figure_names(ctx: Any) -> list[str]:
    """The names (without ``.png``) :func:`draw_figures` writes for these inputs."""
    return [name for name, _, _ in _plan(ctx)]


def _fig(ncols: int, nrows: int, w: float, h: float) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w * ncols, h * nrows), dpi=100)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _colors(planners: list[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    from followbench.bench.results_doc import PLANNER_ORDER

    return {p: cmap((PLANNER_ORDER.index(p) if p in PLANNER_ORDER else 9) % 10) for p in planners}


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    return path


def _bars(ax: Any, groups: list[str], planners: list[str], stats: dict[tuple[str, str], Any], colors: dict) -> None:
    """The report's grouped CI bars (:func:`followbench.bench.report._bars`), matplotlib's error bars
    and unslanted labels; the caller labels the axes."""
    _report_bars(ax, groups, planners, stats, colors, error_lw=None, rotate=False)


def draw_figures(ctx: Any, paper: dict[str, Any], out_dir: Path) -> dict[str, Path]:
    """Draw every figure of :func:`figure_names` into ``out_dir``; name -> path."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    out_dir.mkdir(parents=True, exist_ok=True)
    out: dict[str, Path] = {}
    plan = _plan(ctx)
    names = {f"{name}.png" for name, _, _ in plan}
    for old in sorted(out_dir.glob("*.png")):  # figures of an earlier run that these inputs no longer make
        if (
            old.name.startswith(("cistats", "expAverage", "expHumanOccupancy", "expFollowDist"))
            and old.name not in names
        ):
            old.unlink()
    for name, kind, mode in plan:
        path = out_dir / f"{name}.png"
        if kind == "cistats":
            out[name] = _cistats(ctx, mode, paper, path)
        elif kind == "average":
            out[name] = _average(ctx, mode, path)
        elif kind == "occupancy":
            out[name] = _curves(ctx, mode, ("dynamic-h", "layout-h", "layout-o"), path)
        else:
            out[name] = _curves(ctx, mode, ("dynamic-f", "layout-f"), path)
    return out


def _cistats(ctx: Any, mode: tuple[str, str], paper: dict[str, Any], path: Path) -> Path:
    from followbench.bench.results_doc import CISTATS, _porder, mode_label

    rows = [m.row for m in ctx.full(mode, CISTATS)]
    by = defaultdict(list)
    for r in rows:
        by[(r["planner"], base_scenario(r["scenario"]))].append(r)
    planners = _porder([k[0] for k in by])
    scenes = [s for s in ("perpendicular", "cluttered") if any(k[1] == s for k in by)]
    colors = _colors(planners)
    ref = {(e["planner"], e["scene"]): e for e in paper.get("cistats", [])}
    fig, axes = _fig(3, 1, 4.6, 3.4)
    n = max(1, len(planners))
    for j, (m, lab) in enumerate((("sr", "SR (%)"), ("tin_tperson", "TinTPerson (%)"), ("jerk", "Jerk (m/s³)"))):
        ax = axes[0][j]
        stats = {(p, s): summary(by[(p, s)], m, f"fig|cistats|{mode}|{s}|{p}", ctx.n_boot) for p, s in by}
        _bars(ax, scenes, planners, stats, colors)
        for i, p in enumerate(planners):
            for k, s in enumerate(scenes):
                e = ref.get((p, s))
                if e is None:
                    continue
                v = float(e[m]) if m == "sr" else float(e[m][0])
                ax.plot([k + (i - (n - 1) / 2) * 0.8 / n], [v], marker="D", color="black", ms=5, ls="none")
        ax.set_title(lab, fontsize=10)
    axes[0][-1].plot([], [], marker="D", color="black", ls="none", label="paper")
    # beside the last panel, where it covers no bar
    axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(f"tab:ciStats, {mode_label(mode)} (95 % bootstrap CIs)", fontsize=10)
    return _save(fig, path)


def _average(ctx: Any, mode: tuple[str, str], path: Path) -> Path:
    from followbench.bench.results_doc import FAMILIES, _porder, mode_label

    rows = [m.row for m in ctx.full(mode, "paper-table5")]
    fams = [f for f in FAMILIES if any(r.get("family") == f for r in rows)]
    planners = _porder([r["planner"] for r in rows])
    colors = _colors(planners)
    by = defaultdict(list)
    for r in rows:
        by[(r["planner"], r.get("family"))].append(r)
    fig, axes = _fig(len(_AVG_METRICS), len(fams), 2.3, 2.4)
    for i, fam in enumerate(fams):
        for j, (m, lab) in enumerate(_AVG_METRICS):
            ax = axes[i][j]
            stats = {(p, fam): summary(by[(p, fam)], m, f"fig|avg|{mode}|{fam}|{p}", ctx.n_boot) for p in planners}
            _bars(ax, [fam], planners, stats, colors)
            ax.set_xticks([])
            ax.set_title(f"{fam}: {lab}", fontsize=8)
    axes[0][0].legend(fontsize=6)
    fig.suptitle(f"Fig. expAverage style, {mode_label(mode)}", fontsize=10)
    return _save(fig, path)


def _curves(ctx: Any, mode: tuple[str, str], suites: tuple[str, ...], path: Path) -> Path:
    from followbench.bench.results_doc import DIMENSIONS, _porder, mode_label

    titles = {s: t for s, t, _ in DIMENSIONS}
    used = [s for s in suites if any(m.level is not None for m in ctx.full(mode, s))]
    planners = _porder([m.row["planner"] for s in used for m in ctx.full(mode, s)])
    colors = _colors(planners)
    fig, axes = _fig(len(used), len(_CURVE_METRICS), 3.6, 2.7)
    for j, s in enumerate(used):
        mem = [m for m in ctx.full(mode, s) if m.level is not None]
        # Dynamic (H) over the human number, the layouts over their levels 1-4, (F) over the distance
        xkey = (lambda m: m.x) if s in ("dynamic-h", "dynamic-f", "layout-f") else (lambda m: float(m.level))
        xlabel = {"dynamic-h": "humans", "dynamic-f": "following distance (m)", "layout-f": "following distance (m)"}
        by = defaultdict(list)
        for m in mem:
            by[(m.row["planner"], str(m.row.get("follow")), xkey(m))].append(m.row)
        for i, (metric, lab) in enumerate(_CURVE_METRICS):
            ax = axes[i][j]
            for p in planners:
                for follow, ls in (("back", "-"), ("side", "--")):
                    xs = sorted({k[2] for k in by if k[0] == p and k[1] == follow})
                    if not xs:
                        continue
                    ss = [
                        summary(by[(p, follow, x)], metric, f"fig|{s}|{mode}|{p}|{follow}|{x}", ctx.n_boot) for x in xs
                    ]
                    ys = [v.mean if v.mean is not None else float("nan") for v in ss]
                    ax.plot(xs, ys, marker="o", ms=3, ls=ls, color=colors[p], label=f"{p} ({follow})")
            ax.set_title(f"{titles[s]}: {lab}", fontsize=9)
            ax.set_xlabel(xlabel.get(s, "level"), fontsize=8)
            ax.grid(True, color="0.9")
    axes[0][0].legend(fontsize=6, ncols=2)
    fig.suptitle(f"{mode_label(mode)}: back solid, side dashed", fontsize=10)
    return _save(fig, path)
