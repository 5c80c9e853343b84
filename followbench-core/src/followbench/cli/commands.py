"""``fb list``, ``fb run``, ``fb show``, ``fb doctor``, ``fb render``."""

from __future__ import annotations

import importlib.util
import math
import platform
import sys
import textwrap
from pathlib import Path
from typing import Any

import click

from followbench import __version__
from followbench.cli.outcome import episode_outcome
from followbench.cli.output import ensure_dir, ensure_parent, is_tty, print_json, print_table, simulator_note
from followbench.errors import FollowbenchError, ParamError
from followbench.guard import DEFAULT_CALL_LIMIT_S, DEFAULT_EPISODE_LIMIT_S
from followbench.params import parse_assignments

_KIND_ALIASES = {
    "planners": "planner",
    "planner": "planner",
    "scenarios": "scenario",
    "scenario": "scenario",
    "metrics": "metric",
    "metric": "metric",
    "crowd-models": "crowd_model",
    "crowd_models": "crowd_model",
    "crowd": "crowd_model",
    "simulators": "simulator",
    "simulator": "simulator",
}


def _registry() -> Any:
    from followbench.plugins import get_registry

    return get_registry()


def _warn_failed(reg: Any) -> None:
    for p in reg.failed_plugins():
        click.echo(
            f"warning: plugin {p.name!r} ({p.dist} {p.version}) failed to load: {p.error} (see 'fb list plugins')",
            err=True,
        )


def _fmt_value(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _params_text(specs: Any) -> str:
    parts = []
    for s in specs:
        if s.choices is not None:
            allowed = "|".join(str(c) for c in s.choices)
        elif s.low is not None or s.high is not None:
            lo = "" if s.low is None else f"{s.low:g}"
            hi = "" if s.high is None else f"{s.high:g}"
            allowed = f"{lo}..{hi}"
        else:
            allowed = s.type
        parts.append(f"{s.name}={_fmt_value(s.default)} ({allowed})")
    return ", ".join(parts)


# ---------------------------------------------------------------------- fb list


@click.command("list")
@click.argument(
    "what", type=click.Choice(["planners", "scenarios", "metrics", "crowd-models", "simulators", "plugins"])
)
@click.option("--json", "json_mode", is_flag=True, help="Print JSON instead of a table.")
def list_cmd(what: str, json_mode: bool) -> None:
    """List the registered WHAT, with their providing distribution and status."""
    reg = _registry()
    if what == "plugins":
        rows = []
        for p in reg.plugins:
            d = p.as_dict()
            d["provides"] = ", ".join(f"{len(v)} {k}" for k, v in sorted(p.contributions.items())) or "-"
            if not json_mode and d["error"] is None:
                d["error"] = "-"
            rows.append(d)
        print_table(
            rows, ["name", "dist", "version", "status", "provides", "error"], title="plugins", json_mode=json_mode
        )
        return
    kind = _KIND_ALIASES[what]
    rows = []
    for e in reg.entries_of(kind):
        row = e.as_dict()
        row["status"] = "ok"
        reason = e.unavailable_reason()
        if reason is not None:
            row["status"] = "unavailable"
            row["error"] = reason
        elif kind in ("scenario", "planner", "crowd_model"):
            try:
                obj = e.load()
                specs = getattr(obj, "params_spec", None) or getattr(obj, "params", ()) or ()
                row["params"] = [s.to_dict() for s in specs]
                row["parameters"] = _params_text(specs)
                if kind == "scenario":
                    row["family"] = getattr(obj, "family", None)
            except FollowbenchError as exc:
                row["status"] = "failed"
                row["error"] = str(exc)
        rows.append(row)
    columns = ["name", "summary", "dist", "version", "status"]
    if kind == "scenario":  # the parameters: fb show scenario NAME
        columns = ["name", "family", "summary"]
    if any(r["status"] != "ok" for r in rows):
        for r in rows:
            r.setdefault("error", None)
            if not json_mode and r["error"] is None:
                r["error"] = "-"
        if "status" not in columns:
            columns.append("status")
        columns.append("error")
    _warn_failed(reg)
    title = f"{what} (parameters: fb show {kind} NAME)" if kind in ("scenario", "planner") else what
    print_table(rows, columns, title=title, json_mode=json_mode, wrap=("summary", "error"))


# ---------------------------------------------------------------------- fb run


def _split_params(assignments: dict[str, str], planner_specs: Any, scenario_specs: Any) -> tuple[dict, dict]:
    """``-p`` values: ``planner.k=v`` / ``scenario.k=v``, or bare ``k=v`` resolved by which
    component declares ``k``."""
    planner: dict[str, str] = {}
    scenario: dict[str, str] = {}
    pnames = {s.name for s in planner_specs}
    snames = {s.name for s in scenario_specs}
    for key, value in assignments.items():
        if key.startswith("planner."):
            planner[key[len("planner.") :]] = value
        elif key.startswith("scenario."):
            scenario[key[len("scenario.") :]] = value
        elif key in pnames and key in snames:
            raise ParamError(
                f"parameter {key!r} is declared by both the planner and the scenario; "
                f"write planner.{key}=... or scenario.{key}=..."
            )
        elif key in pnames:
            planner[key] = value
        elif key in snames:
            scenario[key] = value
        else:
            from followbench.params import unknown_param_message

            raise ParamError(unknown_param_message(key, sorted(pnames | snames), owner=""))
    return planner, scenario


def _positive_distance(ctx: click.Context, param: click.Parameter, value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and 0 < value <= 10):
        raise click.BadParameter(f"must be a following distance in (0, 10] m, got {value:g}")
    return value


def _set_once(params: dict[str, Any], key: str, value: Any, flag: str) -> None:
    """``--follow`` / ``--distance`` and ``-p follow=`` / ``-p distance=`` set the same
    parameter: the same value twice is fine, two different ones are an error."""
    if value is None:
        return
    if key in params:
        given = params[key]
        try:
            same = float(given) == float(value) if key == "distance" else str(given).strip() == str(value)
        except ValueError:
            same = False
        if not same:
            shown = f"{value:g}" if isinstance(value, float) else value
            raise ParamError(f"{flag} {shown} conflicts with -p {key}={given}; give the {key} once")
    params[key] = str(value)


def timeout_options(f: Any) -> Any:
    """``--call-timeout`` and ``--episode-timeout`` (shared by fb run and fb bench)."""
    f = click.option(
        "--episode-timeout",
        type=click.FloatRange(min=0),
        default=None,
        metavar="S",
        help=f"Wall-time limit of one episode in s (default {DEFAULT_EPISODE_LIMIT_S:g}; 0: none): timeout.",
    )(f)
    return click.option(
        "--call-timeout",
        type=click.FloatRange(min=0),
        default=None,
        metavar="S",
        help=f"Wall-time limit of each plan() call in s (default {DEFAULT_CALL_LIMIT_S:g}; 0: none): planner_error.",
    )(f)


@click.command("run")
@click.option("--planner", "planner_name", required=True, help="Planner name (fb list planners).")
@click.option("--scenario", "scenario_name", required=True, help="Scenario name, e.g. corridor or corridor-v1.")
@click.option(
    "-p",
    "--param",
    "params",
    multiple=True,
    metavar="KEY=VALUE",
    help="Planner or scenario parameter; prefix with planner. or scenario. when both declare it.",
)
@click.option("--follow", type=click.Choice(["back", "side"]), default=None, help="Following mode.")
@click.option(
    "--distance", type=float, default=None, callback=_positive_distance, help="Following distance in m (paper: 1.5)."
)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--max-steps", type=click.IntRange(min=1), default=None, help="Override N_max.")
@click.option(
    "--profile",
    default=None,
    help="Metric profile: paper (default), followbench or followbench-v1 (default with --compat released).",
)
@click.option(
    "--compat",
    type=click.Choice(["followbench", "released"]),
    default="followbench",
    show_default=True,
    help="released: every released behaviour (robot, N_min, crowds, planner options, simulator, metric profile; "
    "docs/fidelity.md); explicit -p values, --profile and --simulator win.",
)
@click.option(
    "--simulator",
    default=None,
    help="Registered simulator (fb list simulators). Default: reference; released-sim with --compat released.",
)
@click.option("--realtime", is_flag=True, help="Slow planners pay: overruns hold the last command.")
@timeout_options
@click.option(
    "--inline",
    is_flag=True,
    help="Run the planner in this process (for debuggers); the time limits then only interrupt Python code.",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False),
    default="fb-out",
    show_default=True,
    help="Folder for the episode log.",
)
@click.option("--json", "json_mode", is_flag=True, help="Print JSON instead of a table.")
def run_cmd(
    planner_name: str,
    scenario_name: str,
    params: tuple[str, ...],
    follow: str | None,
    distance: float | None,
    seed: int,
    max_steps: int | None,
    profile: str | None,
    compat: str,
    simulator: str | None,
    realtime: bool,
    call_timeout: float | None,
    episode_timeout: float | None,
    inline: bool,
    out_dir: str,
    json_mode: bool,
) -> None:
    """Run one episode of PLANNER in SCENARIO, print its metrics and write its log.

    The episode runs in a child process that enforces the time limits whatever the
    planner does (--inline: in this process). Exit code 1 when it ends in planner_error
    or timeout.
    """
    from followbench.bench.jobs import JobFactory
    from followbench.guard import TimeLimits
    from followbench.runner import planner_params_spec

    reg = _registry()
    assignments = parse_assignments(params)
    p_entry = reg.get("planner", planner_name)
    s_entry = reg.get("scenario", scenario_name)
    p_cls, s_cls = p_entry.load(), s_entry.load()
    p_params, s_params = _split_params(assignments, planner_params_spec(p_cls), getattr(s_cls, "params_spec", ()))
    _set_once(s_params, "follow", follow, "--follow")
    _set_once(s_params, "distance", distance, "--distance")
    from followbench.metrics import results_dict

    job = JobFactory(reg).make(
        f"{p_entry.dist}:{p_entry.name}",
        f"{s_entry.dist}:{s_entry.name}",
        seed,
        planner_params=p_params,
        scenario_params=s_params,
        profile=_check_profile(profile) if profile is not None else None,
        compat=compat,
        simulator=simulator,
        realtime=realtime,
        max_steps=max_steps,
    )
    profile = job.profile
    limits = TimeLimits.merge({"call_s": call_timeout, "episode_s": episode_timeout})
    sp = dict(job.scenario_params)
    mode, dist = sp.get("follow", "back"), float(sp.get("distance", 1.5))
    path = ensure_dir(out_dir, "--out") / f"{p_entry.name}_{s_entry.name}_{mode}{dist:g}_s{seed}.npz"
    row = _run_one(job, limits, path, inline)
    if row["termination"] == "scenario_error":
        raise FollowbenchError(str(row["error"]))
    if row["termination"] == "error":
        raise _EpisodeFailed(f"the episode could not run: {row['error']}")
    log = None
    if row.get("log_path"):
        from followbench.episode import EpisodeLog

        log = EpisodeLog.load(row["log_path"])
    termination = log.termination if log is not None else str(row["termination"])
    error = log.header.get("error") if log is not None else row["error"]
    summary = {
        "planner": job.planner,
        "scenario": job.scenario,
        "seed": seed,
        "compat": job.compat,
        "simulator": job.simulator,
        "follow": mode,
        "distance_m": dist,
        "termination": termination,
        "error": error,
        "steps": log.n_steps if log is not None else row["steps"],
        "max_steps": log.header.get("max_steps") if log is not None else row["max_steps"],
        "log": str(row["log_path"]) if row.get("log_path") else None,
    }
    if log is not None:
        flat = results_dict(log, profile=profile, details=True)
        details = flat.pop("details", {})
        outcome = episode_outcome(log, {**flat, "details": details})
    else:  # the planner failed before its episode had a log, or the log could not be written
        import json

        flat = {"metrics": json.loads(row["metrics"] or "{}"), "units": {}}
        outcome = _outcome_without_log(termination, error, flat["metrics"])
    summary["outcome"] = outcome["text"]
    summary["success"] = outcome["success"]
    if json_mode:
        print_json({"episode": summary, "outcome": outcome, **flat})
    else:
        rows = [
            {"metric": name, "value": value, "unit": flat["units"].get(name, "")}
            for name, value in flat["metrics"].items()
        ]
        print_table(
            rows,
            ["metric", "value", "unit"],
            title=f"{summary['planner']} on {summary['scenario']} (seed {seed}, {mode} "
            f"{dist:g} m, profile {profile}, compat {job.compat}{simulator_note([job.simulator])}): "
            f"{termination} after {summary['steps']} steps",
        )
        if summary["log"]:
            click.echo(f"log: {summary['log']}")
        click.echo(f"outcome: {outcome['text']}")
    if error:
        click.echo(f"planner error: {' '.join(str(error).split())}", err=True)
    if termination in ("planner_error", "timeout"):
        sys.exit(1)


def _outcome_without_log(termination: str, error: Any, metrics: dict[str, Any]) -> dict[str, Any]:
    """The outcome of an episode that has no log (the planner failed before its first step)."""
    sr = metrics.get("sr")
    what = {"planner_error": "planner error", "timeout": "timeout"}.get(termination, termination)
    reasons = [f"{what} before the first step: {' '.join(str(error or 'no message').split())}"]
    if termination == "completed" and sr is not None and float(sr) >= 100.0 - 1e-9:
        return {"success": True, "text": "success", "termination": termination, "reasons": []}
    return {
        "success": None if sr is None else float(sr) >= 100.0 - 1e-9,
        "text": "failed — " + "; ".join(reasons),
        "termination": termination,
        "reasons": reasons,
    }


class _EpisodeFailed(FollowbenchError):
    """The episode could not run for a reason that is not the user's input."""

    exit_code = 1


def _run_one(job: Any, limits: Any, path: Path, inline: bool) -> dict[str, Any]:
    if inline:
        from followbench.bench.jobs import run_job

        return run_job(job, limits=limits, log_path=path)
    from followbench.bench.pool import run_isolated

    return run_isolated(job, limits=limits, log_path=path)


def _check_profile(profile: str) -> str:
    from followbench.metrics import PROFILES

    if profile not in PROFILES:
        raise ParamError(f"unknown metric profile {profile!r} (known: {', '.join(sorted(PROFILES))})")
    return profile


# ---------------------------------------------------------------------- fb show


@click.command("show")
@click.argument("what", type=click.Choice(["scenario", "planner"]))
@click.argument("name")
@click.option("-p", "--param", "params", multiple=True, metavar="KEY=VALUE", help="Scenario parameter (scenario).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Scenario seed (scenario).")
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="PNG of the scenario instance (default: <name>_s<seed>.png).",
)
@click.option("--no-picture", is_flag=True, help="Scenario: list the parameters only; draw nothing.")
@click.option(
    "--json",
    "json_mode",
    is_flag=True,
    help="Print JSON (the parameters; a scenario's with its world spec) instead of text; draw nothing.",
)
def show_cmd(
    what: str,
    name: str,
    params: tuple[str, ...],
    seed: int,
    out_path: str | None,
    no_picture: bool,
    json_mode: bool,
) -> None:
    """Show a planner's or scenario's parameters: default, allowed values, the released
    value where ours differs, and help (unit and source). A scenario instance is also drawn
    to a PNG: layout, target route, human routes, robot start.

    \b
      fb show planner dwa
      fb show scenario corridor -p humans=28 --seed 3 --out fb-out/corridor.png
    """
    entry = _registry().get(what, name)
    if what == "planner":
        for given, flag in ((params, "-p"), (out_path, "--out"), (no_picture, "--no-picture")):
            if given:
                raise ParamError(f"{flag} is for 'fb show scenario'; 'fb show planner' takes only NAME and --json")
        from followbench.runner import planner_params_spec

        specs = planner_params_spec(entry.load())
        info = {**_entry_info(entry), "parameters": [s.to_dict() for s in specs]}
        if json_mode:
            print_json(info)
            return
        _print_params(info, specs, how="fb run --planner NAME -p KEY=VALUE, or a suite's planner params")
        return
    _show_scenario(entry, params, seed, out_path, no_picture, json_mode)


def _entry_info(entry: Any) -> dict[str, Any]:
    d = entry.as_dict()
    return {k: d[k] for k in ("kind", "name", "summary", "dist", "version", "target")}


def _allowed_short(s: Any) -> str:
    if s.choices is not None:
        return "|".join(_fmt_value(c) for c in s.choices)
    if s.low is not None or s.high is not None:
        lo = "" if s.low is None else f"{s.low:g}"
        hi = "" if s.high is None else f"{s.high:g}"
        return f"{lo}..{hi}"
    return "true|false" if s.type == "bool" else "any"


def _print_params(info: dict[str, Any], specs: Any, *, how: str) -> None:
    """The parameters as a list that fits the terminal: one line per parameter (name, type,
    default, allowed values, released value), its help wrapped below it."""
    from followbench.cli.output import terminal_width

    width = max(40, terminal_width() or 100)
    head = (
        f"{info['kind']} {info['name']}: {info['summary']}" if info.get("summary") else f"{info['kind']} {info['name']}"
    )
    for line in textwrap.wrap(head, width) or [head]:
        click.echo(line)
    fam = f", family {info['family']}" if info.get("family") else ""
    for line in textwrap.wrap(f"from {info['dist']} {info['version']}{fam} ({info['target']})", width):
        click.echo(line)
    if not specs:
        click.echo("no parameters")
        return
    n_rel = sum(1 for s in specs if s.has_released)
    rel = (
        f"; {n_rel} differ from the authors' release (their released value is shown; --compat released sets them all)"
        if n_rel
        else ""
    )
    for line in textwrap.wrap(f"{len(specs)} parameters, set with {how}{rel}", width):
        click.echo(line)
    cols = ["parameter", "type", "default", "allowed"] + (["released"] if n_rel else [])
    rows = [
        [s.name, s.type, _fmt_value(s.default), _allowed_short(s)]
        + ([_fmt_value(s.released) if s.has_released else "-"] if n_rel else [])
        for s in specs
    ]
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    # the allowed and released values move under the name when the columns do not fit
    n_cols = len(cols) if sum(widths) + 2 * (len(cols) - 1) <= width else 3
    click.echo("")
    click.echo("  ".join(c.ljust(w) for c, w in zip(cols[:n_cols], widths, strict=False)).rstrip())
    for s, r in zip(specs, rows, strict=True):
        line = "  ".join(v.ljust(w) for v, w in zip(r[:n_cols], widths, strict=False)).rstrip()
        click.echo(click.style(s.name, bold=True) + line[len(s.name) :] if is_tty() else line)
        below = []
        if n_cols == 3:
            below.append(f"allowed: {r[3]}" + (f"; released: {r[4]}" if n_rel and s.has_released else "") + ".")
        if s.help:
            below.append(" ".join(s.help.split()))
        for h in textwrap.wrap(" ".join(below), width - 4, break_on_hyphens=False):
            click.echo(f"    {h}")


def _show_scenario(
    entry: Any, params: tuple[str, ...], seed: int, out_path: str | None, no_picture: bool, json_mode: bool
) -> None:
    from followbench.guard import stdout_to_stderr
    from followbench.runner import make_world
    from followbench.serialize import to_jsonable

    cls = entry.load()
    specs = tuple(getattr(cls, "params_spec", ()) or ())
    info = {**_entry_info(entry), "family": getattr(cls, "family", None), "parameters": [s.to_dict() for s in specs]}
    draw = not (json_mode or no_picture)
    if out_path is not None and draw:
        ensure_parent(out_path, "--out")
    with stdout_to_stderr():  # scenario code prints to stderr: stdout is ours
        built = make_world(f"{entry.dist}:{entry.name}", parse_assignments(params), seed)
    world = built.obj
    if json_mode:
        print_json({**info, "scenario": built.info, "world": to_jsonable(world)})
        return
    _print_params(info, specs, how="-p KEY=VALUE (fb run, fb show) or a suite's params")
    if not draw:
        return
    from followbench.sim.render import render_png
    from followbench.sim.simulator import ReferenceSimulator

    sim = ReferenceSimulator()
    res = sim.reset(world, seed)
    out = Path(out_path or f"{built.info['name']}_s{seed}.png")
    render_png(out, world, state=res.state, routes=sim.routes_xy, title=picture_title(built.info, specs, seed))
    click.echo("")
    click.echo(f"wrote {out}")


def _short(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={_fmt_value(v)}" for k, v in params.items())


#: Characters per line of a picture title: fits the axes of the narrowest picture render_png
#: draws (a square world: about 6 in wide at 12 pt).
TITLE_CHARS = 60


def picture_title(info: dict[str, Any], specs: Any, seed: int) -> str:
    """``NAME, seed N`` and the parameters that differ from their defaults, wrapped to
    :data:`TITLE_CHARS` per line (fb show scenario lists them all)."""
    values = dict(info.get("params") or {})
    defaults = {s.name: s.default for s in specs}
    changed = {k: v for k, v in values.items() if k not in defaults or v != defaults[k]}
    head = f"{info['name']}, seed {seed}"
    if not changed:
        return f"{head}, default parameters"
    return "\n".join(textwrap.wrap(f"{head}: {_short(changed)}", TITLE_CHARS, break_on_hyphens=False))


# ---------------------------------------------------------------------- fb render


@click.command("render")
@click.argument("log_path", type=click.Path(dir_okay=False))
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Output file: .png (one frame), .gif or .mp4 (replay). Default: beside the log, .mp4 when "
    "imageio-ffmpeg is installed (followbench-core[render]), else .gif; .png with --step.",
)
@click.option(
    "--step", type=click.IntRange(min=0), default=None, help="Draw this step to a PNG (default: a PNG shows the last)."
)
@click.option("--fps", type=click.IntRange(1, 60), default=10, show_default=True, help="Frames per second.")
@click.option(
    "--stride",
    type=click.IntRange(min=1),
    default=None,
    help="Draw every Nth step (default: 2, i.e. twice real time at 10 fps; more for episodes over "
    "800 steps, so that a replay has at most 400 frames). --stride 1 --fps 10 plays in real time.",
)
def render_cmd(log_path: str, out_path: str | None, step: int | None, fps: int, stride: int | None) -> None:
    """Render an episode log: obstacles, robot, target, humans, LiDAR, planned path."""
    import time

    from followbench.episode import EpisodeLog
    from followbench.replay import default_stride, frame_steps, mp4_available, render_log

    t0 = time.perf_counter()
    log = EpisodeLog.load(log_path)
    if out_path is None:
        suffix = ".png" if step is not None else (".mp4" if mp4_available() else ".gif")
        out = Path(log_path).with_suffix(suffix)
    else:
        out = Path(out_path)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise ParamError(f"--out must end in .png, .gif or .mp4, got {str(out)!r}")
    if step is not None and suffix != ".png":
        raise ParamError(f"--step draws one frame: give a .png --out (got {str(out)!r})")
    ensure_parent(str(out), "--out")
    stride = default_stride(log.n_samples) if stride is None else stride
    n_frames = 1 if suffix == ".png" else len(frame_steps(log.n_samples, stride))
    with _RenderProgress(n_frames, out.name) as bar:
        written = render_log(log, out, step=step, fps=fps, stride=stride, progress=bar)
    size = written.stat().st_size
    elapsed = time.perf_counter() - t0
    if suffix == ".png":
        shown = log.n_samples - 1 if step is None else step
        click.echo(f"wrote {written} (step {shown} of {log.n_steps}, {_fmt_bytes(size)}) in {elapsed:.1f} s")
        return
    speed = stride * fps * log.dt_s
    nth = "every step" if stride == 1 else f"every {_ordinal(stride)} step"
    click.echo(
        f"wrote {written}: {n_frames} frames ({nth}, {n_frames / fps:.1f} s at {fps} fps, {speed:g}x real time), "
        f"{_fmt_bytes(size)}, in {elapsed:.1f} s"
    )


class _RenderProgress:
    """A rich progress bar on stderr when it is a terminal; silent otherwise."""

    def __init__(self, total: int, label: str) -> None:
        self.total, self.label = total, label
        self._bar: Any = None
        self._task: Any = None

    def __enter__(self) -> _RenderProgress:
        if self.total > 1 and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("frames, ETA"),
                TimeRemainingColumn(),
                transient=True,
                console=Console(stderr=True),
            )
            self._bar.__enter__()
            self._task = self._bar.add_task(f"rendering {self.label}", total=self.total)
        return self

    def __call__(self, done: int, total: int) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=total)

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(None, None, None)


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def _fmt_bytes(n: int) -> str:
    if n >= 1_000_000:
        return f"{n / 1e6:.1f} MB"
    return f"{n / 1e3:.0f} kB"


# ---------------------------------------------------------------------- fb doctor

# optional or heavy modules and what they are for; the planners (or other entries) that need a
# module are added from the registry (`requires=` of each registration), so no name here can go stale
_OPTIONAL = {
    "imageio": "MP4 replays, with imageio_ffmpeg (followbench-core[render]); GIFs need only Pillow",
    "imageio_ffmpeg": "MP4 replays (followbench-core[render])",
    "ray": "Ray executor (followbench-core[ray])",
    "pyarrow": "Parquet export (followbench-core[parquet])",
    "gymnasium": "Gymnasium environment followbench/Follow-v0 (followbench-core[rl])",
    "pyrvo": "RVO2 reference ORCA engine",
    "filterpy": "reference Kalman filter (followbench-planners)",
    "sklearn": "reference DBSCAN, dbscan_backend=sklearn (followbench-planners)",
    "osqp": "QP solver (followbench-planners)",
    "casadi": "nonlinear solver with IPOPT (followbench-planners)",
    "torch": "learned planners (followbench-planners[torch])",
}
_DIST_NAMES = {"sklearn": "scikit-learn", "imageio_ffmpeg": "imageio-ffmpeg"}


def _needed_by(reg: Any) -> dict[str, list[str]]:
    """module -> the registered names (``kind name``) that declare it in ``requires``."""
    out: dict[str, list[str]] = {}
    for kind, entries in reg.entries.items():
        for e in entries:
            for mod in e.requires:
                out.setdefault(mod, []).append(f"{kind.replace('_', ' ')} {e.name}")
    return out


@click.command("doctor")
@click.option("--json", "json_mode", is_flag=True, help="Print JSON.")
def doctor_cmd(json_mode: bool) -> None:
    """Versions of core and every plugin; optional dependencies present or missing."""
    from importlib.metadata import PackageNotFoundError, version

    reg = _registry()
    plugins = [p.as_dict() for p in reg.plugins]
    optional = []
    needed = _needed_by(reg)
    for mod in [*_OPTIONAL, *sorted(set(needed) - set(_OPTIONAL))]:
        try:
            present = importlib.util.find_spec(mod) is not None
        except (ImportError, ValueError):
            present = False
        ver = None
        if present:
            try:
                ver = version(_DIST_NAMES.get(mod, mod))
            except PackageNotFoundError:
                ver = "?"
        purpose = _OPTIONAL.get(mod, "")
        if needed.get(mod):
            purpose = "; ".join(p for p in (purpose, "needed by " + ", ".join(sorted(needed[mod]))) if p)
        optional.append({"module": mod, "present": present, "version": ver, "for": purpose or "-"})
    from followbench import _numerics

    info = {
        "followbench-core": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numerics": _numerics.status(),
        "plugins": plugins,
        "optional": optional,
    }
    if json_mode:
        print_json(info)
        return
    click.echo(f"followbench-core {__version__} on Python {info['python']} ({info['platform']})")
    click.echo(f"numerics: {info['numerics']} (docs/sweeps.md, 'Portable numerics')")
    shown = [{**p, "error": p["error"] or "-"} for p in plugins]
    print_table(shown, ["name", "dist", "version", "status", "error"], title="plugins")
    print_table(optional, ["module", "present", "version", "for"], title="optional dependencies")
    if reg.failed_plugins():
        raise FollowbenchError(f"{len(reg.failed_plugins())} plugin(s) failed to load (see above)")
