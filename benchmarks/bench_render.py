"""Benchmark of episode replays (``fb render``).

Times ``fb render`` end to end, as a user runs it (a fresh ``fb`` process: start-up, log
loading, drawing, encoding), on a full-length episode: the SFM planner on ``corridor`` seed 1
(726 steps, 72.6 s), with default settings (every second step, 10 fps: 364 frames) to GIF, to
MP4 when imageio-ffmpeg is installed, and one PNG frame. Reports the median wall and CPU
time (the ``fb`` process and its ffmpeg child) of ``--reps`` runs, the output size and the
frames, beside the target: a 700-step episode to GIF in under 20 s. For reference, before the
replay reused its artists (every frame redrawn in full, every step drawn) the same episode
took about 3 minutes and wrote 13 MB.

Run: ``python benchmarks/bench_render.py [--reps N]`` (``nox -s bench``). Needs
followbench-planners and followbench-scenarios.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_GIF_S = 20.0


def _load() -> str:
    try:
        return f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    except OSError:
        return "load unknown"


def make_log(folder: Path) -> Path:
    """The benchmark episode's log: sfm on corridor, seed 1 (726 steps)."""
    from followbench.runner import RunOptions, make_planner, make_world, run_episode
    from followbench.sim.simulator import ReferenceSimulator

    planner = make_planner("sfm", {})
    world = make_world("corridor", {}, 1)
    header = {"planner": planner.info, "scenario": world.info}
    log = run_episode(planner.obj, world.obj, 1, simulator=ReferenceSimulator(), options=RunOptions(), header=header)
    return log.save(folder / "sfm_corridor_s1.npz")


def _fb() -> list[str]:
    exe = shutil.which("fb", path=str(Path(sys.executable).parent)) or shutil.which("fb")
    return [exe] if exe else [sys.executable, "-m", "followbench.cli.main"]


def time_render(log: Path, out: Path, reps: int) -> tuple[list[float], list[float], str]:
    """Wall and CPU seconds of ``fb render LOG --out OUT`` (default settings), and its last output line."""
    walls, cpus, line = [], [], ""
    for _ in range(reps):
        out.unlink(missing_ok=True)
        c0 = os.times()
        t0 = time.perf_counter()
        res = subprocess.run([*_fb(), "render", str(log), "--out", str(out)], capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        c1 = os.times()
        cpus.append((c1.children_user - c0.children_user) + (c1.children_system - c0.children_system))
        if res.returncode != 0:
            raise SystemExit(f"fb render failed ({res.returncode}): {res.stderr.strip()}")
        line = res.stdout.strip().splitlines()[-1]
    return walls, cpus, line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    args, _ = ap.parse_known_args()  # nox passes its posargs to every benchmark script
    from followbench.episode import EpisodeLog
    from followbench.replay import mp4_available

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        log_path = make_log(folder)
        log = EpisodeLog.load(log_path)
        print(
            f"fb render of sfm on corridor seed 1 ({log.n_steps} steps, {log.n_steps * log.dt_s:.1f} s), "
            f"default settings, median of {args.reps} runs ({_load()}):"
        )
        outputs = [("gif", TARGET_GIF_S)]
        if mp4_available():
            outputs.append(("mp4", None))
        else:
            print("  mp4: skipped (pip install 'followbench-core[render]' for imageio-ffmpeg)")
        outputs.append(("png", None))
        for ext, target in outputs:
            out = folder / f"replay.{ext}"
            walls, cpus, line = time_render(log_path, out, args.reps)
            wall, cpu = statistics.median(walls), statistics.median(cpus)
            frames = re.search(r"(\d+) frames", line)
            n = frames.group(1) if frames else "1"
            verdict = ""
            if target is not None:
                verdict = f"   target < {target:.0f} s: {'met' if wall < target else 'NOT MET'}"
            print(
                f"  {ext}: {wall:5.1f} s wall (runs {', '.join(f'{w:.1f}' for w in walls)}), {cpu:5.1f} s CPU, "
                f"{n} frames, {out.stat().st_size / 1e6:.2f} MB{verdict}"
            )


if __name__ == "__main__":
    main()
