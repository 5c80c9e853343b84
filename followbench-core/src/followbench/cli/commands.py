"""``fb list``, ``fb run``, ``fb show``, ``fb doctor``, ``fb render``."""

from __future__ import annotations

import importlib.util
import math
import platform
import sys
from pathlib import Path
from typing import Any

import click

from followbench import __version__
from followbench.cli.output import print_json, print_table
from followbench.errors import FollowbenchError, ParamError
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
    if kind == "scenario":
        columns = ["name", "family", "summary", "parameters", "dist", "status"]
    if any(r["status"] != "ok" for r in rows):
        for r in rows:
            r.setdefault("error", None)
            if not json_mode and r["error"] is None:
                r["error"] = "-"
        columns.append("error")
    _warn_failed(reg)
    print_table(rows, columns, title=what, json_mode=json_mode)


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
    help="released: every released behaviour (robot, N_min, planner options, metric profile; docs/fidelity.md); "
    "explicit -p values and --profile win.",
)
@click.option("--realtime", is_flag=True, help="Slow planners pay: overruns hold the last command.")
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
    realtime: bool,
    out_dir: str,
    json_mode: bool,
) -> None:
    """Run one episode of PLANNER in SCENARIO, print its metrics and write its log."""
    from followbench.runner import RunOptions, installed_versions, make_planner, make_world, planner_params_spec

    reg = _registry()
    assignments = parse_assignments(params)
    p_entry = reg.get("planner", planner_name)
    s_entry = reg.get("scenario", scenario_name)
    p_cls, s_cls = p_entry.load(), s_entry.load()
    p_params, s_params = _split_params(assignments, planner_params_spec(p_cls), getattr(s_cls, "params_spec", ()))
    if follow is not None:
        s_params["follow"] = follow
    if distance is not None:
        s_params["distance"] = str(distance)
    from followbench.compat import apply_compat
    from followbench.metrics import results_dict

    cp = apply_compat(
        compat,
        planner_cls=p_cls,
        scenario_cls=s_cls,
        planner_params=p_params,
        scenario_params=s_params,
        profile=_check_profile(profile) if profile is not None else None,
    )
    p_params, s_params, profile = cp.planner_params, cp.scenario_params, cp.profile
    planner = make_planner(f"{p_entry.dist}:{p_entry.name}", p_params, registry=reg)
    world = make_world(f"{s_entry.dist}:{s_entry.name}", s_params, seed, registry=reg)
    from followbench.runner import run_episode

    header = {"planner": planner.info, "scenario": world.info, "versions": installed_versions(reg), "compat": cp.compat}
    log = run_episode(
        planner.obj, world.obj, seed, options=RunOptions(max_steps=max_steps, realtime=realtime), header=header
    )
    stem = f"{p_entry.name}_{s_entry.name}_{world.obj.follow.mode}{world.obj.follow.distance_m:g}_s{seed}"
    path = log.save(Path(out_dir) / f"{stem}.npz")
    flat = results_dict(log, profile=profile)
    summary = {
        "planner": planner.info["name"],
        "scenario": world.info["name"],
        "seed": seed,
        "compat": cp.compat,
        "follow": world.obj.follow.mode,
        "distance_m": world.obj.follow.distance_m,
        "termination": log.termination,
        "error": log.header.get("error"),
        "steps": log.n_steps,
        "max_steps": log.header.get("max_steps"),
        "log": str(path),
    }
    if json_mode:
        print_json({"episode": summary, **flat})
        return
    rows = [
        {"metric": name, "value": value, "unit": flat["units"].get(name, "")} for name, value in flat["metrics"].items()
    ]
    print_table(
        rows,
        ["metric", "value", "unit"],
        title=f"{summary['planner']} on {summary['scenario']} (seed {seed}, {summary['follow']} "
        f"{summary['distance_m']:g} m, profile {profile}, compat {cp.compat}): {log.termination} after "
        f"{log.n_steps} steps",
    )
    if log.header.get("error"):
        click.echo(f"planner error: {log.header['error']}", err=True)
    click.echo(f"log: {path}")


def _check_profile(profile: str) -> str:
    from followbench.metrics import PROFILES

    if profile not in PROFILES:
        raise ParamError(f"unknown metric profile {profile!r} (known: {', '.join(sorted(PROFILES))})")
    return profile


# ---------------------------------------------------------------------- fb show


@click.command("show")
@click.argument("what", type=click.Choice(["scenario"]))
@click.argument("name")
@click.option("-p", "--param", "params", multiple=True, metavar="KEY=VALUE", help="Scenario parameter.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="PNG to write (default: <name>_s<seed>.png).",
)
@click.option("--json", "json_mode", is_flag=True, help="Print the world spec as JSON instead of drawing.")
def show_cmd(what: str, name: str, params: tuple[str, ...], seed: int, out_path: str | None, json_mode: bool) -> None:
    """Draw a scenario instance: layout, target route, human routes, robot start."""
    from followbench.runner import make_world
    from followbench.serialize import to_jsonable

    built = make_world(name, parse_assignments(params), seed)
    world = built.obj
    if json_mode:
        print_json({"scenario": built.info, "world": to_jsonable(world)})
        return
    from followbench.sim.render import render_png
    from followbench.sim.simulator import ReferenceSimulator

    sim = ReferenceSimulator()
    res = sim.reset(world, seed)
    out = Path(out_path or f"{built.info['name']}_s{seed}.png")
    render_png(
        out,
        world,
        state=res.state,
        routes=sim.routes_xy,
        title=f"{built.info['name']} seed {seed}: {_short(built.info['params'])}",
    )
    click.echo(f"wrote {out}")


def _short(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items())


# ---------------------------------------------------------------------- fb render


@click.command("render")
@click.argument("log_path", type=click.Path(dir_okay=False))
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False),
    required=True,
    help="Output file: .png (one frame), .gif or .mp4 (replay).",
)
@click.option("--step", type=click.IntRange(min=0), default=None, help="Step to draw for a PNG (default: last).")
@click.option("--fps", type=click.IntRange(1, 60), default=10, show_default=True)
@click.option("--stride", type=click.IntRange(min=1), default=1, show_default=True, help="Draw every Nth step.")
def render_cmd(log_path: str, out_path: str, step: int | None, fps: int, stride: int) -> None:
    """Render an episode log: obstacles, robot, target, humans, LiDAR, planned path."""
    from followbench.episode import EpisodeLog
    from followbench.replay import render_log

    log = EpisodeLog.load(log_path)
    suffix = Path(out_path).suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise ParamError(f"--out must end in .png, .gif or .mp4, got {out_path!r}")
    written = render_log(log, Path(out_path), step=step, fps=fps, stride=stride)
    click.echo(f"wrote {written}")


# ---------------------------------------------------------------------- fb doctor

_OPTIONAL = {
    "imageio": "GIF/MP4 replays (followbench-core[render])",
    "imageio_ffmpeg": "MP4 replays (followbench-core[render])",
    "ray": "Ray executor (followbench-core[ray])",
    "pyarrow": "Parquet export (followbench-core[parquet])",
    "gymnasium": "Gymnasium environment followbench/Follow-v0 (followbench-core[rl])",
    "pyrvo": "RVO2 reference ORCA engine",
    "filterpy": "Kalman filters (followbench-planners)",
    "sklearn": "DBSCAN (followbench-planners)",
    "osqp": "MPC planners",
    "casadi": "MPC planners",
    "torch": "RL planner",
}


@click.command("doctor")
@click.option("--json", "json_mode", is_flag=True, help="Print JSON.")
def doctor_cmd(json_mode: bool) -> None:
    """Versions of core and every plugin; optional dependencies present or missing."""
    from importlib.metadata import PackageNotFoundError, version

    reg = _registry()
    plugins = [p.as_dict() for p in reg.plugins]
    optional = []
    for mod, purpose in _OPTIONAL.items():
        present = importlib.util.find_spec(mod) is not None
        ver = None
        if present:
            try:
                ver = version({"sklearn": "scikit-learn", "imageio_ffmpeg": "imageio-ffmpeg"}.get(mod, mod))
            except PackageNotFoundError:
                ver = "?"
        optional.append({"module": mod, "present": present, "version": ver, "for": purpose})
    info = {
        "followbench-core": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "plugins": plugins,
        "optional": optional,
    }
    if json_mode:
        print_json(info)
        return
    click.echo(f"followbench-core {__version__} on Python {info['python']} ({info['platform']})")
    shown = [{**p, "error": p["error"] or "-"} for p in plugins]
    print_table(shown, ["name", "dist", "version", "status", "error"], title="plugins")
    print_table(optional, ["module", "present", "version", "for"], title="optional dependencies")
    if reg.failed_plugins():
        raise FollowbenchError(f"{len(reg.failed_plugins())} plugin(s) failed to load (see above)")
