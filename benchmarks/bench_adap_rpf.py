"""Adap-RPF (``adap-rpf``): median per-call timings of plan() and of its MPPI, backend by backend.

Scene (as benchmarks/bench_planners.py): a 6 m corridor, the target walking ahead, 20 humans in
view, an exact 200-beam scan. Figures, all in one process:

1. ``plan()`` of the planner at its defaults (500 samples x horizon 20), with the shared
   perception, the candidate selection (every 3rd call) and the MPPI solve timed inside the same
   calls; median of every call over ``--rounds`` fresh planners (10 warm-up calls each not counted)
   and the p95;
2. the MPPI core on the problems recorded from that episode, by backend: ours (torch float32,
   one intra-op thread), the same algorithm in numpy (float32 and float64; checked to give the
   torch update on the same noise), ``pytorch_mppi.MPPI`` with the same dynamics and cost as
   per-step callbacks (when pytorch-mppi is installed), and the released controller
   ``MPPILocalController.control`` (MedlarTea/follow-bench ``socialRPF/Adap_RPF/mppi_local_control.py``)
   on the same robot pose, goal path and predictions, when ``--released-src`` points at a checkout's
   ``socialRPF`` folder (it needs pytorch-mppi and matplotlib).

    python benchmarks/bench_adap_rpf.py [--steps 300] [--humans 20] [--rounds 5] [--released-src DIR]

Target (2-core machine, one process): plan() <= 8 ms median at 500 x 20.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planners import WARMUP, context, episode  # noqa: E402

from followbench_planners.adap_rpf.mppi import BatchedMPPI, MPPIConfig, MPPIProblem  # noqa: E402
from followbench_planners.adap_rpf.planner import AdapRPFPlanner  # noqa: E402

TARGET_MS = 8.0


def ms(ts: list[float]) -> str:
    return f"{1e3 * statistics.median(ts):7.3f}"


def p95(ts: list[float]) -> str:
    return f"{1e3 * float(np.percentile(ts, 95)):7.3f}"


# --------------------------------------------------------------------------- plan()


def timed_plan(obs: list[Any], **params: Any) -> tuple[dict[str, list[float]], list[MPPIProblem]]:
    planner = AdapRPFPlanner(**params)
    planner.reset(context(), np.random.default_rng(0))
    parts: dict[str, list[float]] = {"plan": [], "plan_cpu": [], "perceive": [], "select": [], "solve": []}
    sel_steps: list[int] = []
    problems: list[MPPIProblem] = []
    step = [0]

    def wrap(obj: Any, name: str, key: str, record: bool = False) -> None:
        inner = getattr(obj, name)

        def timed(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            out = inner(*a, **k)
            parts[key].append(time.perf_counter() - t0)
            if key == "select":
                sel_steps.append(step[0])
            if record:
                problems.append(a[0])
            return out

        setattr(obj, name, timed)

    wrap(planner, "perceive", "perceive")
    wrap(planner, "select_point", "select")
    wrap(planner.mppi, "solve", "solve", record=True)
    for k, o in enumerate(obs):
        step[0] = k
        c0 = time.process_time()
        t0 = time.perf_counter()
        planner.plan(o)
        parts["plan"].append(time.perf_counter() - t0)
        parts["plan_cpu"].append(time.process_time() - c0)
    out = {
        "plan": parts["plan"][WARMUP:],
        "plan_cpu": parts["plan_cpu"][WARMUP:],
        "perceive": parts["perceive"][WARMUP:],
        "solve": parts["solve"][WARMUP:],
        "select": [t for t, k in zip(parts["select"], sel_steps) if k >= WARMUP],
    }
    return out, problems[WARMUP:]


# --------------------------------------------------------------------------- numpy twin


def numpy_solve(cfg: MPPIConfig, U: np.ndarray, eps: np.ndarray, prob: MPPIProblem, dtype: Any) -> np.ndarray:
    """One MPPI update in numpy, the same arithmetic as BatchedMPPI.solve (given its noise ``eps``,
    (K, T, 2)); returns the updated nominal sequence (T, 2)."""
    K, T = eps.shape[:2]
    dt = cfg.dt_s
    origin = np.array(prob.pose[:2])
    U = np.roll(U.astype(dtype), -1, axis=0)
    U[-1] = 0.0
    lo, hi = np.array(cfg.u_min, dtype), np.array(cfg.u_max, dtype)
    pa = np.clip(U + eps.astype(dtype), lo, hi)
    eps = pa - U
    if cfg.accel_max is None:
        ex = pa
    else:
        ex = np.empty_like(pa)
        cur = np.broadcast_to(np.array(prob.velocity, dtype), (K, 2))
        dmax = np.array(cfg.accel_max, dtype) * dt
        for t in range(T):
            cur = np.minimum(np.maximum(pa[:, t], cur - dmax), cur + dmax)
            ex[:, t] = cur
    v, w = ex[..., 0], ex[..., 1]
    th_after = np.cumsum(w, 1) * dtype(dt) + dtype(prob.pose[2])
    th_before = th_after - w * dtype(dt)
    px = np.cumsum(v * dtype(dt) * np.cos(th_before), 1)
    py = np.cumsum(v * dtype(dt) * np.sin(th_before), 1)
    goal = np.asarray(prob.goal_path, float).reshape(-1, 2)
    g = (goal[np.minimum(np.arange(T), goal.shape[0] - 1)] - origin).astype(dtype)
    cost = cfg.w_goal * ((px - g[:, 0]) ** 2 + (py - g[:, 1]) ** 2)
    cost += cfg.w_control * np.sqrt(pa[..., 0] ** 2 + pa[..., 1] ** 2)
    hits = np.zeros((K, T), dtype)
    R = cfg.robot_radius_m
    safe2 = cfg.safe_dist_m**2
    if prob.people is not None and np.asarray(prob.people).shape[0]:
        c = (np.asarray(prob.people, float)[:, :T] - origin).transpose(1, 0, 2).astype(dtype)
        d = np.sqrt((px[..., None] - c[..., 0]) ** 2 + (py[..., None] - c[..., 1]) ** 2)
        clear = d - (np.asarray(prob.people_radii, float) + R).astype(dtype)
        hits += (clear < 0).sum(-1)
        cost += cfg.w_obstacle * np.maximum(safe2 - np.maximum(clear, 0.0) ** 2, 0.0).sum(-1)
    if prob.points is not None and np.asarray(prob.points).shape[0]:
        q = (np.asarray(prob.points, float) - origin).astype(dtype)
        s = np.stack((px.reshape(-1), py.reshape(-1)), 1)
        d2 = (s * s).sum(1)[:, None] - 2.0 * s @ q.T + (q * q).sum(1)[None, :]
        clear = (np.sqrt(np.maximum(d2.min(1), 0.0)) - R).reshape(K, T)
        hits += clear < 0
        cost += cfg.w_obstacle * np.maximum(safe2 - np.maximum(clear, 0.0) ** 2, 0.0)
    if prob.target is not None:
        c = (np.asarray(prob.target, float)[:T] - origin).astype(dtype)
        hits += (px - c[:, 0]) ** 2 + (py - c[:, 1]) ** 2 < (R + prob.target_radius + cfg.target_clearance_m) ** 2
    cost += cfg.collision_cost * hits
    lam = prob.lambda_
    inv_var = (1.0 / np.array(cfg.noise_var)).astype(dtype)
    total = cost.sum(1) + lam * (eps * (U * inv_var)).sum((1, 2))
    wts = np.exp((total - total.min()) / -lam)
    wts /= wts.sum()
    return U + np.einsum("k,ktn->tn", wts, eps)


def bench_backends(problems: list[MPPIProblem], cfg: MPPIConfig, released_src: str | None) -> None:
    n = len(problems)
    print(f"\nMPPI core on the {n} recorded problems ({cfg.samples} samples x horizon {cfg.horizon}), ms per call:")
    print(f"{'backend':58s} {'median':>8s} {'p95':>8s}")
    gen = torch.Generator().manual_seed(0)
    ours = BatchedMPPI(cfg, gen)
    ts = []
    for pr in problems:
        t0 = time.perf_counter()
        ours.solve(pr)
        ts.append(time.perf_counter() - t0)
    print(f"{'ours: torch float32, batched (BatchedMPPI.solve)':58s} {ms(ts):>8s} {p95(ts):>8s}")

    # the numpy twin: same update on the same noise (checked), then timed with numpy's own noise
    chk = BatchedMPPI(cfg, torch.Generator().manual_seed(1))
    U0 = chk.U.clone()
    state = chk.gen.get_state()
    chk.solve(problems[0])
    g2 = torch.Generator()
    g2.set_state(state)
    eps = (torch.randn(cfg.samples, cfg.horizon, 2, generator=g2) * torch.tensor(cfg.noise_var).sqrt()).numpy()
    twin = numpy_solve(cfg, U0.numpy(), eps, problems[0], np.float64)
    diff = float(np.abs(twin - chk.U.double().numpy()).max())
    rng = np.random.default_rng(0)
    std = np.sqrt(np.array(cfg.noise_var))
    for dtype in (np.float32, np.float64):
        U = np.zeros((cfg.horizon, 2))
        ts = []
        for pr in problems:
            t0 = time.perf_counter()
            e = (rng.standard_normal((cfg.samples, cfg.horizon, 2)) * std).astype(dtype)
            U = numpy_solve(cfg, U, e, pr, dtype)
            ts.append(time.perf_counter() - t0)
        label = f"numpy {np.dtype(dtype).name}, same algorithm"
        print(f"{label:58s} {ms(ts):>8s} {p95(ts):>8s}")
    print(f"  (numpy float64 twin vs torch update on the same noise: max |dU| = {diff:.1e})")

    if importlib.util.find_spec("pytorch_mppi") is not None:
        bench_pytorch_mppi(problems, cfg)
    else:
        print(f"{'pytorch_mppi.MPPI (not installed: pip install pytorch-mppi)':58s} {'-':>8s} {'-':>8s}")
    if released_src:
        bench_released(problems, cfg, released_src)


def bench_pytorch_mppi(problems: list[MPPIProblem], cfg: MPPIConfig) -> None:
    """pytorch_mppi.MPPI with the same (kinematic) dynamics and running cost, as per-step callbacks."""
    import pytorch_mppi

    dt, R, safe2 = cfg.dt_s, cfg.robot_radius_m, cfg.safe_dist_m**2
    ctx: dict[str, Any] = {}

    def dynamics(s: torch.Tensor, u: torch.Tensor, t: int) -> torch.Tensor:
        out = torch.empty_like(s)
        out[:, 0] = s[:, 0] + u[:, 0] * torch.cos(s[:, 2]) * dt
        out[:, 1] = s[:, 1] + u[:, 0] * torch.sin(s[:, 2]) * dt
        out[:, 2] = s[:, 2] + u[:, 1] * dt
        return out

    def cost(s: torch.Tensor, u: torch.Tensor, t: int) -> torch.Tensor:
        g = ctx["goal"][min(t, ctx["goal"].shape[0] - 1)]
        c = cfg.w_goal * ((s[:, :2] - g) ** 2).sum(1) + cfg.w_control * torch.norm(u, dim=1)
        if ctx["people"] is not None:
            d = torch.cdist(s[:, :2], ctx["people"][t]) - ctx["contact"]
            c = (
                c
                + cfg.w_obstacle * torch.relu(safe2 - d.clamp(min=0) ** 2).sum(1)
                + cfg.collision_cost * (d < 0).sum(1)
            )
        if ctx["points"] is not None:
            d = torch.cdist(s[:, :2], ctx["points"]).min(1).values - R
            c = c + cfg.w_obstacle * torch.relu(safe2 - d.clamp(min=0) ** 2) + cfg.collision_cost * (d < 0)
        return c

    torch.manual_seed(0)  # pytorch_mppi samples from torch's global generator
    ctrl = pytorch_mppi.MPPI(
        dynamics,
        cost,
        nx=3,
        noise_sigma=torch.diag(torch.tensor(cfg.noise_var)),
        num_samples=cfg.samples,
        horizon=cfg.horizon,
        lambda_=1.0,
        u_min=torch.tensor(cfg.u_min),
        u_max=torch.tensor(cfg.u_max),
        step_dependent_dynamics=True,
    )
    ts = []
    for pr in problems:
        t0 = time.perf_counter()
        ctx["goal"] = torch.as_tensor(np.asarray(pr.goal_path, np.float32))
        pp = np.asarray(pr.people, np.float32) if pr.people is not None and len(pr.people) else None
        ctx["people"] = None if pp is None else torch.from_numpy(pp.transpose(1, 0, 2).copy())
        ctx["contact"] = None if pp is None else torch.from_numpy((np.asarray(pr.people_radii) + R).astype(np.float32))
        pts = pr.points if pr.points is not None and len(pr.points) else None
        ctx["points"] = None if pts is None else torch.from_numpy(np.asarray(pts, np.float32))
        ctrl.lambda_ = pr.lambda_
        ctrl.command(torch.tensor(pr.pose, dtype=torch.float32))
        ts.append(time.perf_counter() - t0)
    print(f"{'pytorch_mppi.MPPI 0.9.1, same cost as per-step callbacks':58s} {ms(ts):>8s} {p95(ts):>8s}")


def bench_released(problems: list[MPPIProblem], cfg: MPPIConfig, src: str) -> None:
    """The released MPPILocalController.control on the same pose, goal path and predictions."""
    sys.path.insert(0, str(Path(src).resolve()))
    try:
        from Adap_RPF.mppi_local_control import MPPILocalController
    except Exception as exc:  # noqa: BLE001
        print(f"released controller: cannot import from {src}: {type(exc).__name__}: {exc}")
        return
    ctrl = MPPILocalController(dt=cfg.dt_s, prediction_horizon=cfg.horizon * cfg.dt_s)
    torch.manual_seed(0)
    ts = []
    for pr in problems:
        people = np.asarray(pr.people, float) if pr.people is not None else np.zeros((0, cfg.horizon, 2))
        vel = np.gradient(people, cfg.dt_s, axis=1) if people.shape[0] else np.zeros_like(people)
        tgt = np.asarray(pr.target, float)[: cfg.horizon] if pr.target is not None else np.zeros((cfg.horizon, 2))
        # (H, 1 + N, 4): the target first, then the humans, positions and velocities (the released layout)
        pred = np.concatenate(
            [
                np.concatenate([tgt, np.gradient(tgt, cfg.dt_s, axis=0)], 1)[:, None],
                np.concatenate([people, vel], 2).transpose(1, 0, 2),
            ],
            axis=1,
        )
        goal = np.asarray(pr.goal_path, np.float32)
        pose = np.array(pr.pose, float).reshape(3, 1)
        t0 = time.perf_counter()
        ctrl.control(pose, goal, pred)
        ts.append(time.perf_counter() - t0)
    print(f"{'released MPPILocalController.control (pytorch_mppi, CPU)':58s} {ms(ts):>8s} {p95(ts):>8s}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--humans", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=5, help="fresh planners (default 5)")
    ap.add_argument("--released-src", default=None, help="a MedlarTea/follow-bench checkout's socialRPF folder")
    args = ap.parse_args()
    torch.set_num_threads(1)
    obs = episode(args.steps, args.humans)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{args.steps} steps, {args.humans} humans in view, torch {torch.__version__} with "
        f"{torch.get_num_threads()} intra-op thread; load average {load:.1f} on {os.cpu_count()} CPUs"
    )
    runs = [timed_plan(obs) for _ in range(args.rounds)]
    allp = {k: [t for r, _ in runs for t in r[k]] for k in runs[0][0]}
    meds = [statistics.median(r["plan"]) for r, _ in runs]
    print(f"\n{'adap-rpf (500 x 20)':34s} {'median ms':>10s} {'p95 ms':>8s}")
    print(f"{'plan()':34s} {ms(allp['plan']):>10s} {p95(allp['plan']):>8s}   (target <= {TARGET_MS} ms)")
    print(f"{'plan(), CPU time of the process':34s} {ms(allp['plan_cpu']):>10s} {p95(allp['plan_cpu']):>8s}")
    print(f"{'  shared perception + prediction':34s} {ms(allp['perceive']):>10s} {p95(allp['perceive']):>8s}")
    print(f"{'  candidate selection (1 call in 3)':34s} {ms(allp['select']):>10s} {p95(allp['select']):>8s}")
    print(f"{'  MPPI solve':34s} {ms(allp['solve']):>10s} {p95(allp['solve']):>8s}")
    print(f"  round medians of plan(): {1e3 * min(meds):.3f}-{1e3 * max(meds):.3f} ms")
    problems = runs[0][1]
    planner = AdapRPFPlanner()
    planner.reset(context(), np.random.default_rng(0))
    bench_backends(problems, planner.mppi_config, args.released_src)
    print("\nmedian of every call over all rounds; the released figures use pytorch_mppi's per-step loop and its ")
    print("numpy->torch conversions inside the cost, as released (CPU: torch.cuda is not available here)")


if __name__ == "__main__":
    main()
