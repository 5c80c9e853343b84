"""Train every model the ``rl`` planner ships, from a seed:

    pip install './followbench-planners[train]'      # stable-baselines3, gymnasium
    python -m followbench_planners.rl.train --out followbench-planners/src/followbench_planners/rl/weights

Writes ``prior_lstm.pt`` (the human-action prior), one ``value_{input}_{mode}_{1p5}.pt`` per
value network and ``manifest.json`` (this command, the seed, the library versions, every
model's final losses, the time taken). ``--only prior`` / ``--only value`` and the
``--modes``/``--distances``/``--steps`` options make smaller runs. Value networks train in
``--workers`` processes (one torch thread each); a progress bar shows the steps done.
See docs/planners-rl.md.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import platform
import signal
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from followbench_planners.rl.models import DISTANCES, PRIOR_FILE, VALUE_MODES, value_file

__all__ = ["main"]

_COUNTERS: Any = None


def _init(counters: Any) -> None:
    global _COUNTERS
    _COUNTERS = counters


Job = tuple[int, str, str, str, float, int, int, int, float, str]


def _value_job(job: Job) -> tuple[str, dict[str, Any], dict[str, Any]]:
    import torch

    from followbench_planners.rl.training import train_value, train_value_a2c

    torch.set_num_threads(1)
    j, kind, value_input, mode, distance, steps, seed, n_envs, lr, trainer = job
    cpu0, wall0 = time.process_time(), time.monotonic()

    def on_steps(n: int) -> None:
        if _COUNTERS is not None:
            _COUNTERS[j] = n

    if kind == "abstract" and trainer == "followbench":
        state, record = train_value_a2c(
            mode,
            distance,
            value_input=value_input,
            steps=steps,
            seed=seed,
            n_envs=n_envs,
            learning_rate=lr,
            on_steps=on_steps,
        )
    else:
        state, record = train_value(
            kind,
            mode,
            distance,
            value_input=value_input,
            steps=steps,
            seed=seed,
            n_envs=n_envs,
            learning_rate=lr,
            on_steps=on_steps,
        )
    record = {
        "value_input": value_input,
        "mode": mode,
        "distance_m": distance,
        "seed": seed,
        **record,
        "cpu_seconds": round(time.process_time() - cpu0, 1),
        "wall_seconds": round(time.monotonic() - wall0, 1),
    }
    return value_file(value_input, mode, distance), state, record


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("numpy", "torch", "stable-baselines3", "gymnasium", "followbench-core", "followbench-planners"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m followbench_planners.rl.train", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the weights and manifest.json")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=("all", "prior", "value"), default="all")
    ap.add_argument(
        "--value-env",
        choices=("abstract", "sim"),
        default="abstract",
        help="environment of the human-frame value networks (world-frame ones always train on abstract)",
    )
    ap.add_argument("--value-inputs", default="human_frame,world_frame")
    ap.add_argument("--modes", default=",".join(VALUE_MODES))
    ap.add_argument("--distances", default=",".join(str(d) for d in DISTANCES))
    ap.add_argument(
        "--steps",
        type=int,
        default=200_000,
        help="A2C steps per human-frame value network (release: 100000 in one environment)",
    )
    ap.add_argument(
        "--world-frame-steps", type=int, default=100_000, help="A2C steps per world-frame (compat) value network"
    )
    ap.add_argument("--n-envs", type=int, default=32, help="abstract-task copies stepped together (release: 1)")
    ap.add_argument(
        "--trainer",
        choices=("followbench", "sb3"),
        default="followbench",
        help="A2C of the abstract task: ours (vectorised torch) or stable-baselines3's (the sim env always uses sb3)",
    )
    ap.add_argument("--learning-rate", type=float, default=7e-4, help="A2C learning rate (release: 3e-4)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--prior-seeds", type=int, default=4, help="episodes per scenario recorded for the prior")
    ap.add_argument("--prior-steps", type=int, default=600, help="simulator steps per recorded episode")
    ap.add_argument("--prior-epochs", type=int, default=12)
    ap.add_argument("--prior-samples", type=int, default=40_000, help="histories the prior trains on (at most)")
    return ap


def main(argv: list[str] | None = None) -> int:
    import torch

    args = _parser().parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so that the worker pool is terminated too
    argv_used = sys.argv[1:] if argv is None else argv
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    t0 = time.monotonic()
    path = out / "manifest.json"
    manifest: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
    manifest.setdefault("values", {})
    runs = manifest.setdefault("runs", [])
    run = {
        "command": "python -m followbench_planners.rl.train " + " ".join(argv_used),
        "seed": args.seed,
        "versions": _versions(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    from followbench_planners.rl.training import Progress, prior_dataset, record_trajectories, train_prior

    if args.only in ("all", "prior"):
        from followbench_planners.rl.training import PRIOR_SCENARIOS

        cpu0 = time.process_time()
        seeds = range(args.seed, args.seed + args.prior_seeds)
        bar = Progress(len(PRIOR_SCENARIOS) * len(seeds), "prior: recording episodes")
        trajs = record_trajectories(PRIOR_SCENARIOS, seeds, steps=args.prior_steps, on_episode=bar.update)
        bar.close()
        x, y = prior_dataset(trajs, max_samples=args.prior_samples, rng=np.random.default_rng(args.seed))
        bar = Progress(args.prior_epochs, "prior: training epochs")
        state, record = train_prior(
            x, y, seed=args.seed, epochs=args.prior_epochs, batch=512, on_epoch=lambda e, *_: bar.update(e)
        )
        bar.close()
        torch.save(state, out / PRIOR_FILE)
        record.update(
            {
                "tracks": len(trajs),
                "scenarios": [n for n, _ in PRIOR_SCENARIOS],
                "episodes_per_scenario": args.prior_seeds,
                "steps": args.prior_steps,
            }
        )
        record["cpu_seconds"] = round(time.process_time() - cpu0, 1)
        manifest["prior"] = {"file": PRIOR_FILE, "seed": args.seed, **record}
        print(
            f"prior: {record['samples']} samples, loss {record['initial_loss']:.4f} -> "
            f"{record['final_train_loss']:.4f} (val {record['final_val_loss']:.4f}, "
            f"accuracy {record['final_val_accuracy']:.3f})",
            file=sys.stderr,
        )
    if args.only in ("all", "value"):
        jobs: list[Job] = []
        for value_input in args.value_inputs.split(","):
            kind = args.value_env if value_input == "human_frame" else "abstract"
            for mode in args.modes.split(","):
                for dist in args.distances.split(","):
                    jobs.append(
                        (
                            len(jobs),
                            kind,
                            value_input,
                            mode,
                            float(dist),
                            args.steps if value_input == "human_frame" else args.world_frame_steps,
                            args.seed,
                            args.n_envs,
                            args.learning_rate,
                            args.trainer,
                        )
                    )
        ctx = mp.get_context("spawn")
        counters = ctx.Array("q", len(jobs), lock=False)
        total = sum(j[5] for j in jobs)
        bar = Progress(total, f"value networks ({len(jobs)}): A2C steps")
        lines: list[str] = []
        with ctx.Pool(max(1, args.workers), initializer=_init, initargs=(counters,)) as pool:
            results = pool.imap_unordered(_value_job, jobs, chunksize=1)
            left = len(jobs)
            while left:
                try:
                    name, state, record = results.next(timeout=0.5)
                except mp.TimeoutError:
                    bar.update(sum(counters[:]))
                    continue
                left -= 1
                # saved as soon as each network is done, so an interrupted run keeps what it made
                torch.save(state, out / name)
                manifest["values"][name] = record
                path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
                lines.append(
                    f"{name}: value loss {record['initial_value_loss']:.3f} -> {record['final_value_loss']:.3f}, "
                    f"episode reward {record['final_episode_reward']:.1f}, {record['cpu_seconds']} s CPU"
                )
        bar.update(total, force=True)
        bar.close()
        for line in sorted(lines):
            print(line, file=sys.stderr)
    run["seconds"] = round(time.monotonic() - t0, 1)
    run["cpu_seconds_main"] = round(time.process_time(), 1)
    runs.append(run)
    path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    print(f"wrote {out} in {run['seconds']} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
