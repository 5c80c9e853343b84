"""Times the authors' RDA solver (hanruihua/RDA-planner ``RDA_planner/rda_solver.py``, cvxpy
1.5.2 + ECOS) on problems recorded by ``bench_mpc.py``. Run with an interpreter that has cvxpy
and pathos (they are not followbench dependencies) and a checkout of the repository::

    python benchmarks/_rda_original.py --rda-src /path/to/RDA-planner problems.json out.json

The front end is a re-implementation of the released Follow-Bench one
(MedlarTea/follow-bench ``socialRPF/RDA_planner/mpc_chasing_point2.py``): the previous optimal
controls rolled out (forward Euler) from the current state as the nominal trajectory, the goal
pose repeated with its heading unwrapped, the obstacles as (A, b) half-spaces (polygons,
``Rpositive``) or second-order cones (disks, ``norm2``) sorted by their distance to the robot.
The solver is built once (``process_num=1``: one process, as our solver) with the released
Follow-Bench parameters (receding 10, max_edge_num 4, max_obs_num 5, iter_num 4, ws 10, wu 1,
slack_gain 10) and called on every problem in order (its multipliers persist across calls, the
released warm start). A second pass forces 4 ADMM iterations (iter_threshold -1).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import namedtuple

import numpy as np


def _halfspaces(vertex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) of a counter-clockwise polygon (2, n) with the released convention: the edge
    (dx, dy) gives the row (dy, -dx) (not normalised)."""
    n = vertex.shape[1]
    A = np.zeros((n, 2))
    b = np.zeros((n, 1))
    for i in range(n):
        p, q = vertex[:, i], vertex[:, (i + 1) % n]
        d = q - p
        A[i] = (d[1], -d[0])
        b[i, 0] = d[1] * p[0] - d[0] * p[1]
    return A, b


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rda-src", required=True)
    ap.add_argument("problems")
    ap.add_argument("out")
    args = ap.parse_args()
    sys.path.insert(0, args.rda_src)
    from RDA_planner.rda_solver import RDA_solver  # noqa: PLC0415

    with open(args.problems) as fh:
        data = json.load(fh)
    cfg = data["config"]
    car = namedtuple("car", "G h cone_type wheelbase max_speed max_acce dynamics")
    hx, hy = 0.5 * cfg["length_m"], 0.5 * cfg["width_m"]
    G = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    h = np.array([[hx], [hy], [hx], [hy]])
    rob = car(
        G,
        h,
        "Rpositive",
        0.5,
        [cfg["v_max_mps"], cfg["w_max_radps"]],
        [cfg["a_max_mps2"], cfg["alpha_max_radps2"]],
        "diff",
    )
    rdaobs = namedtuple("rdaobs", "A b cone_type center vertex")
    T, dt = int(cfg["horizon"]), float(cfg["dt_s"])
    out: dict[str, object] = {}
    t_build = time.perf_counter()
    solver = RDA_solver(
        T,
        rob,
        max_edge_num=4,
        max_obs_num=5,
        iter_num=4,
        step_time=dt,
        iter_threshold=0.2,
        process_num=1,
        accelerated=True,
        time_print=False,
        ws=10.0,
        wu=1.0,
        slack_gain=10.0,
    )
    out["build_s"] = time.perf_counter() - t_build
    count = {"n": 0}
    inner = solver.rda_solver

    def counted():  # type: ignore[no-untyped-def]
        count["n"] += 1
        return inner()

    solver.rda_solver = counted
    for name, threshold in (("released", 0.2), ("forced4", -1.0)):
        solver.iter_threshold = threshold
        times: list[float] = []
        cpu: list[float] = []
        iters: list[int] = []
        episode = None
        u = np.zeros((2, T))
        for pr in data["problems"]:
            if pr["episode"] != episode:
                episode = pr["episode"]
                solver.reset()
                u = np.zeros((2, T))
            x, y, th = pr["state"]
            s = np.array([[x], [y], [th]])
            nom = [s]
            goal = np.array(pr["goal"], float).reshape(3, 1)
            refs = [goal.copy()]
            for t in range(T):
                v, w = u[0, t], u[1, t]
                s = s + dt * np.array([[v * math.cos(s[2, 0])], [v * math.sin(s[2, 0])], [w]])
                nom.append(s)
                g = goal.copy()
                g[2, 0] = s[2, 0] + (g[2, 0] - s[2, 0] + math.pi) % (2 * math.pi) - math.pi
                refs.append(g)
            obs = []
            p0 = np.array([x, y])
            for verts, count_v, radius in zip(pr["vertices"], pr["counts"], pr["radii"], strict=True):
                vv = np.array(verts, float)[: int(count_v)]
                if int(count_v) == 1:
                    c = vv[0].reshape(2, 1)
                    A = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
                    b = np.vstack([c, -float(radius) * np.ones((1, 1))])
                    obs.append((float(np.hypot(*(vv[0] - p0))), rdaobs(A, b, "norm2", c, None)))
                else:
                    A, b = _halfspaces(vv.T)
                    obs.append((float(np.min(np.hypot(*(vv - p0).T))), rdaobs(A, b, "Rpositive", None, vv.T)))
            obs.sort(key=lambda o: o[0])
            count["n"] = 0
            t0 = time.perf_counter()
            c0 = time.thread_time()
            try:
                u_opt, _ = solver.iterative_solve(np.hstack(nom), u, refs, cfg["ref_speed_mps"], [o[1] for o in obs])
                u = np.asarray(u_opt)
            except Exception:  # noqa: BLE001 - the released planner catches everything too (zero command)
                u = np.zeros((2, T))
            times.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
            iters.append(count["n"])
        out[name] = {"times_s": times, "cpu_s": cpu, "iterations": iters}
    with open(args.out, "w") as fh:
        json.dump(out, fh)


if __name__ == "__main__":
    main()
