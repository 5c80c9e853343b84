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


def _value_job(job: tuple[int, str, str, str, float, int, int]) -> tuple[str, dict[str, Any], dict[str, Any]]:
    import torch

    from followbench_planners.rl.training import train_value

    torch.set_num_threads(1)
    j, kind, value_input, mode, distance, steps, seed = job

    def on_steps(n: int) -> None:
        if _COUNTERS is not None:
            _COUNTERS[j] = n

    state, record = train_value(
        kind, mode, distance, value_input=value_input, steps=steps, seed=seed, on_steps=on_steps
    )
    record = {"value_input": value_input, "mode": mode, "distance_m": distance, "seed": seed, **record}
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
    ap.add_argument("--steps", type=int, default=100_000, help="A2C steps per value network (release: 100000)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--prior-seeds", type=int, default=4, help="episodes per scenario recorded for the prior")
    ap.add_argument("--prior-steps", type=int, default=600, help="simulator steps per recorded episode")
    ap.add_argument("--prior-epochs", type=int, default=12)
    ap.add_argument("--prior-samples", type=int, default=40_000, help="histories the prior trains on (at most)")
    return ap


def main(argv: list[str] | None = None) -> int:
    import torch

    args = _parser().parse_args(argv)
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
        manifest["prior"] = {"file": PRIOR_FILE, "seed": args.seed, **record}
        print(
            f"prior: {record['samples']} samples, loss {record['initial_loss']:.4f} -> "
            f"{record['final_train_loss']:.4f} (val {record['final_val_loss']:.4f}, "
            f"accuracy {record['final_val_accuracy']:.3f})",
            file=sys.stderr,
        )
    if args.only in ("all", "value"):
        jobs: list[tuple[int, str, str, str, float, int, int]] = []
        for value_input in args.value_inputs.split(","):
            kind = args.value_env if value_input == "human_frame" else "abstract"
            for mode in args.modes.split(","):
                for dist in args.distances.split(","):
                    jobs.append((len(jobs), kind, value_input, mode, float(dist), args.steps, args.seed))
        ctx = mp.get_context("spawn")
        counters = ctx.Array("q", len(jobs), lock=False)
        bar = Progress(args.steps * len(jobs), f"value networks ({len(jobs)}): A2C steps")
        with ctx.Pool(max(1, args.workers), initializer=_init, initargs=(counters,)) as pool:
            pending = pool.map_async(_value_job, jobs, chunksize=1)
            while not pending.ready():
                pending.wait(0.5)
                bar.update(sum(counters[:]))
            results = pending.get()
        bar.update(args.steps * len(jobs), force=True)
        bar.close()
        for name, state, record in results:
            torch.save(state, out / name)
            manifest["values"][name] = record
            print(
                f"{name}: value loss {record['initial_value_loss']:.3f} -> {record['final_value_loss']:.3f}, "
                f"episode reward {record['final_episode_reward']:.1f}",
                file=sys.stderr,
            )
    run["seconds"] = round(time.monotonic() - t0, 1)
    runs.append(run)
    path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    print(f"wrote {out} in {run['seconds']} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
