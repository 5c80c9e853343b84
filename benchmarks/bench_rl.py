"""Per-call timings of the RL-based planner (``rl``) at its default budget, beside the paper's.

The observations of closed-loop episodes in the reference simulator (the planner driving)
are replayed through fresh planners, ``--rounds`` times; every ``plan()`` call is timed. The
planner replans every 0.2 s (every other 0.1 s step) and holds its action in between, like
the release, so we report the median of all calls (the issue's measure), the mean +- std of
all calls (the paper's 73.3 +- 75.4 ms is that: a 0.15 s search every other step), and the
median and p95 of the replanning calls alone (a search of ``simulations`` leaf expansions).

    python benchmarks/bench_rl.py [--rounds 3] [--steps 300] [--simulations 200]
    python benchmarks/bench_rl.py --training     # CPU per step of the value-network trainers
    python benchmarks/bench_rl.py --budgets      # search cost and decisions at other budgets and waves

``--budgets`` replays every third search of the recorded episodes (the planner's own inputs:
root, tree configuration, prior, costmap) at other budgets and wave sizes and reports the
median thread CPU time of a search and how often its chosen move equals the default search's
and that of a deep sequential search (800 simulations, waves of 1), a proxy for decision
quality that needs no closed-loop run (docs/planners-rl.md, "Timings").

``--training`` times (process time) our vectorised A2C on the abstract task, and, where
stable-baselines3 and gymnasium are installed, stable-baselines3's A2C on the abstract task and
on ``followbench/Follow-v0`` (docs/planners-rl.md, "Training environment").

Paper (i9-12900K, released code, 0.15 s wall-time budget): 73.3 +- 75.4 ms per step.
Target (2-core CI machine): <= 10 ms median per plan() at the default budget.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from followbench.runner import make_world
from followbench.sim.simulator import ReferenceSimulator
from followbench.types import Observation
from followbench_planners.rl.planner import RLPlanner

PAPER = (73.3, 75.4)
TARGET_MS = 10.0
SCENES = (
    ("corridor", {"humans": 12, "follow": "back"}),
    ("random", {"humans": 10, "follow": "side"}),
    ("figure-eight", {"follow": "back"}),
)


def record(name: str, params: dict, steps: int, simulations: int) -> tuple[list[Observation], object]:
    world = make_world(name, params, 0).obj
    sim = ReferenceSimulator()
    res = sim.reset(world, 0)
    planner = RLPlanner(simulations=simulations)
    planner.reset(sim.context, np.random.default_rng(0))
    obs = []
    for _ in range(steps):
        obs.append(res.observation)
        cmd = planner.plan(res.observation)
        res = sim.step(cmd.v, cmd.w)
        if res.state.collisions:
            break
    return obs, sim.context


def budgets(steps: int) -> None:
    import dataclasses

    from followbench_planners.rl import mcts
    from followbench_planners.rl import planner as planner_mod

    captured: list[tuple[np.ndarray, mcts.TreeConfig, dict]] = []
    original = planner_mod.search

    def spy(root: np.ndarray, cfg: mcts.TreeConfig, **kw: object) -> mcts.SearchResult:
        captured.append((root.copy(), cfg, kw))
        return original(root, cfg, **kw)

    planner_mod.search = spy  # type: ignore[assignment]
    try:
        for n, p in SCENES:
            record(n, p, steps, next(q.default for q in RLPlanner.params if q.name == "simulations"))
    finally:
        planner_mod.search = original  # type: ignore[assignment]
    calls = captured[::3]

    class Float64Value:
        """The task's value network in float64 (the reference of the search's float32 network)."""

        def __init__(self, task_value: object) -> None:
            self.net = task_value.net  # type: ignore[attr-defined]
            self.right = task_value.right  # type: ignore[attr-defined]

        def __call__(self, states: np.ndarray) -> np.ndarray:  # pragma: no cover - the search uses from_errors
            raise NotImplementedError

        def from_errors(self, errors: tuple[np.ndarray, ...]) -> np.ndarray:
            _, _, lon, lat, yaw = errors
            if self.right:
                lat, yaw = -lat, -yaw
            return self.net.float64(np.stack((lon, lat, yaw), axis=-1))

    def run(float64: bool = False, **change: object) -> tuple[float, list[int | None]]:
        times, actions = [], []
        for root, cfg, kw in calls:
            if float64:
                kw = {**kw, "value_fn": Float64Value(kw["value_fn"])}
            c0 = time.thread_time()
            res = mcts.search(root, dataclasses.replace(cfg, **change), **kw)  # type: ignore[arg-type]
            times.append(1e3 * (time.thread_time() - c0))
            actions.append(res.action)
        return statistics.median(times), actions

    _, deep = run(simulations=800, wave=1)
    base_ms, base = run()

    def same(a: list[int | None], b: list[int | None]) -> int:
        return sum(x == y for x, y in zip(a, b, strict=True))

    print(f"{len(calls)} searches of the recorded episodes; thread CPU per search, chosen move equal to")
    print("  budget            ms     default  deep (800 simulations, waves of 1)")
    print(f"  200, waves of 8   {base_ms:6.1f}   {len(calls):3d}      {same(base, deep):3d}   (default)")
    for sims, wave in ((200, 1), (200, 4), (200, 16), (200, 32), (100, 8), (100, 4), (100, 1)):
        ms, acts = run(simulations=sims, wave=wave)
        print(f"  {sims}, waves of {wave:<3d} {ms:6.1f}   {same(acts, base):3d}      {same(acts, deep):3d}")
    ms, acts = run(float64=True)
    print(f"  200, waves of 8   {ms:6.1f}   {same(acts, base):3d}      {same(acts, deep):3d}   (float64 value network)")
    print(f"  load average at the end: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")


def training_costs() -> None:
    import torch

    from followbench_planners.rl.training import train_value_a2c

    torch.set_num_threads(1)
    c = time.process_time()
    train_value_a2c("back", 1.5, steps=32000, seed=0)
    print(f"ours, abstract task, 32 copies:        {(time.process_time() - c) / 32000 * 1e3:.3f} ms CPU per step")
    try:
        from stable_baselines3 import A2C
        from stable_baselines3.common.monitor import Monitor

        from followbench_planners.rl.envs import AbstractFollowEnv, SimFollowEnv
    except ImportError:
        print("stable-baselines3 / gymnasium not installed: pip install './followbench-planners[train]'")
        return
    for label, env in (
        ("stable-baselines3, abstract task, 1 env", AbstractFollowEnv("back", 1.5)),
        ("stable-baselines3, Follow-v0, 1 env", SimFollowEnv("back", 1.5)),
    ):
        kw = {"net_arch": [128, 128]}
        model = A2C("MlpPolicy", Monitor(env), n_steps=5, learning_rate=3e-4, seed=0, device="cpu", policy_kwargs=kw)
        model.learn(300)
        c = time.process_time()
        model.learn(2000)
        print(f"{label + ':':39s}{(time.process_time() - c) / 2000 * 1e3:.3f} ms CPU per step")
    env = SimFollowEnv("back", 1.5)
    env.reset(seed=0)
    c = time.process_time()
    for _ in range(1000):
        _, _, term, trunc, _ = env.step(5)
        if term or trunc:
            env.reset()
    print(f"{'Follow-v0 environment step alone:':39s}{(time.process_time() - c):.3f} ms CPU per step")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--simulations", type=int, default=None, help="default: the planner's default budget")
    ap.add_argument("--training", action="store_true", help="time the value-network trainers instead")
    ap.add_argument("--budgets", action="store_true", help="search cost and decisions at other budgets and waves")
    args = ap.parse_args()
    if args.training:
        training_costs()
        return
    if args.budgets:
        budgets(args.steps)
        return
    default = next(p.default for p in RLPlanner.params if p.name == "simulations")
    sims = args.simulations if args.simulations is not None else default
    episodes = [record(n, p, args.steps, sims) for n, p in SCENES]
    all_ms: list[float] = []
    replan_ms: list[float] = []
    replan_cpu_ms: list[float] = []
    all_cpu_ms: list[float] = []
    round_medians: list[float] = []
    n_sims: list[float] = []
    for _ in range(args.rounds):
        this: list[float] = []
        for obs, ctx in episodes:
            planner = RLPlanner(simulations=sims)
            planner.reset(ctx, np.random.default_rng(0))  # type: ignore[arg-type]
            for o in obs:
                c0 = time.thread_time()
                t0 = time.perf_counter()
                cmd = planner.plan(o)
                dt = 1e3 * (time.perf_counter() - t0)
                dc = 1e3 * (time.thread_time() - c0)
                this.append(dt)
                all_cpu_ms.append(dc)
                info = cmd.debug.info if cmd.debug is not None else {}
                if info.get("replanned"):
                    replan_ms.append(dt)
                    replan_cpu_ms.append(dc)
                    n_sims.append(info.get("simulations", 0.0))
        all_ms.extend(this)
        round_medians.append(statistics.median(this))
    med = statistics.median(all_ms)
    mean, std = statistics.fmean(all_ms), statistics.pstdev(all_ms)
    rmed = statistics.median(replan_ms)
    p95 = float(np.percentile(replan_ms, 95))
    print(f"rl planner, {sims} simulations per replanning, {len(all_ms)} plan() calls over {args.rounds} rounds")
    print(f"  scenes: {', '.join(n + ' ' + p['follow'] for n, p in SCENES)}")
    lo, hi = min(round_medians), max(round_medians)
    print(f"  plan(), all calls:   median {med:.2f} ms (round medians {lo:.2f}-{hi:.2f})")
    print(f"                       mean +- std {mean:.1f} +- {std:.1f} ms   paper {PAPER[0]} +- {PAPER[1]} ms")
    print(f"  replanning calls:    median {rmed:.2f} ms, p95 {p95:.2f} ms, {statistics.fmean(n_sims):.0f} simulations")
    cpu = statistics.median(replan_cpu_ms)
    cpu95 = float(np.percentile(replan_cpu_ms, 95))
    print(f"                       thread CPU time median {cpu:.2f} ms, p95 {cpu95:.2f} ms (less load-sensitive)")
    verdict = "met" if cpu <= TARGET_MS else "NOT met"
    print(f"  target: replanning call <= {TARGET_MS} ms thread CPU (median) -> {verdict}")
    all_cpu = statistics.median(all_cpu_ms)
    print(f"  plan(), all calls:   median thread CPU time {all_cpu:.2f} ms")
    print(f"  load average at the end: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"  target: median plan() <= {TARGET_MS} ms -> {'met' if med <= TARGET_MS else 'NOT met'}")


if __name__ == "__main__":
    main()
