"""A/B of the simulator's sensing and step against a baseline git revision, in one process.

    python benchmarks/ab_simulator.py --base-rev REV [--calls 20000] [--reps 20] [--rounds 7]

The baseline's ``sim/lidar.py``, ``sim/visibility.py`` and ``sim/simulator.py`` (read with
``git show REV:...``) are loaded under other module names, with their imports of each other
redirected to the baseline copies; everything else (world, crowd, robot, collisions, routes)
is the working tree's. Each comparison calls the baseline (A) and the working tree (B)
alternately on the same inputs, flipping the order every call, so that the host's noise
bursts hit both sides alike (on a loaded machine, separate runs of bench_simulator.py can
differ by 2x; these ratios are steady to 1-2 %):

* LiDAR and visibility on bench_simulator's sensing fixture (medians of ``--calls`` calls,
  and the median of the per-call ratios B/A);
* visibility on 300 states recorded from the plaza (ORCA), the following world and the plaza
  with the constant-velocity crowd (whose people walk through each other and the boxes): the
  mean over states of each state's best of ``--reps`` calls;
* the full step: both simulators stepped alternately on the same world (the commands do not
  depend on the sensing, so both see the same states), ``--rounds`` rounds of 300 steps after
  60 warm-up steps: medians, and the median of the per-step ratios B/A.

Nothing here is a pass/fail test.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from _sim_worlds import bench_world  # noqa: E402
from bench_simulator import follow_command, following_world, sensing_fixture  # noqa: E402

from followbench.sim import lidar as new_lidar  # noqa: E402
from followbench.sim import visibility as new_vis  # noqa: E402
from followbench.sim.simulator import ReferenceSimulator  # noqa: E402
from followbench.sim.world import compile_world  # noqa: E402

SIM = "followbench-core/src/followbench/sim/"


def load_base(rev: str) -> tuple[types.ModuleType, types.ModuleType, types.ModuleType]:
    """The baseline's lidar, visibility and simulator modules (see the module docstring)."""
    subs = [
        ("from followbench.sim.lidar import", "from _ab_base_lidar import"),
        ("from followbench.sim.visibility import", "from _ab_base_visibility import"),
    ]
    mods = []
    for name in ("lidar", "visibility", "simulator"):
        src = subprocess.run(
            ["git", "-C", str(ROOT), "show", f"{rev}:{SIM}{name}.py"], capture_output=True, text=True, check=True
        ).stdout
        for a, b in subs:
            src = src.replace(a, b)
        mod = types.ModuleType(f"_ab_base_{name}")
        mod.__file__ = f"{rev}:{SIM}{name}.py"
        sys.modules[mod.__name__] = mod
        exec(compile(src, mod.__file__, "exec"), mod.__dict__)  # noqa: S102 - the project's own source
        mods.append(mod)
    return mods[0], mods[1], mods[2]


def alternate(fa: Callable[[], object], fb: Callable[[], object], n: int) -> tuple[float, float, float]:
    """Medians (us) of ``n`` alternating calls of ``fa`` and ``fb`` and the median ratio b/a."""
    for _ in range(min(300, n)):
        fa()
        fb()
    ta, tb = np.empty(n), np.empty(n)
    pc = time.perf_counter
    for i in range(n):
        if i & 1:
            t0 = pc()
            fa()
            t1 = pc()
            fb()
            t2 = pc()
            ta[i], tb[i] = t1 - t0, t2 - t1
        else:
            t0 = pc()
            fb()
            t1 = pc()
            fa()
            t2 = pc()
            tb[i], ta[i] = t1 - t0, t2 - t1
    return float(np.median(ta) * 1e6), float(np.median(tb) * 1e6), float(np.median(tb / ta))


def record_states(world: object, follow: bool, steps: int = 360, skip: int = 60) -> list[tuple]:
    """Visibility inputs (sensor pose, people, spec) of ``steps - skip`` simulator states."""
    sim = ReferenceSimulator()
    res = sim.reset(world, seed=0)  # type: ignore[arg-type]
    out = []
    for i in range(steps):
        res = sim.step(*(follow_command(res.state) if follow else (0.6, 0.1)))
        if i >= skip:
            st = res.state
            rb = st.robot
            pos = np.vstack(([st.target.x, st.target.y], st.humans.positions))
            radii = np.concatenate(([st.target.radius], st.humans.radii))
            out.append(((rb.x, rb.y), rb.theta, pos, radii))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base-rev", required=True, help="git revision of the baseline (e.g. a commit or main)")
    ap.add_argument("--calls", type=int, default=20000, help="alternating calls per sensing fixture")
    ap.add_argument("--reps", type=int, default=20, help="calls per recorded state and side (best taken)")
    ap.add_argument("--rounds", type=int, default=7, help="rounds of 300 alternating steps per world")
    args = ap.parse_args()
    b_lidar, b_vis, b_sim = load_base(args.base_rev)

    world, _, people, radii = sensing_fixture()
    _, _, people_c, radii_c = sensing_fixture(clear=True)
    spec = world.visibility
    pose = (10.0, 10.0, 0.3)
    swa, swb, swa_c, swb_c = compile_world(world), compile_world(world), compile_world(world), compile_world(world)
    la, lb = b_lidar.Lidar(world.lidar), new_lidar.Lidar(world.lidar)
    rows = [
        (
            "lidar scan, sensing fixture",
            lambda: la.scan(pose, swa, people, radii),
            lambda: lb.scan(pose, swb, people, radii),
        ),
        (
            "visibility, sensing fixture (4 people overlap boxes)",
            lambda: b_vis.visible_fractions(pose[:2], pose[2], people, radii, swa, spec),
            lambda: new_vis.visible_fractions(pose[:2], pose[2], people, radii, swb, spec),
        ),
        (
            "visibility, people clear of the boxes",
            lambda: b_vis.visible_fractions(pose[:2], pose[2], people_c, radii_c, swa_c, spec),
            lambda: new_vis.visible_fractions(pose[:2], pose[2], people_c, radii_c, swb_c, spec),
        ),
    ]
    for name, fa, fb in rows:
        a, b, r = alternate(fa, fb, args.calls)
        print(f"{name}: A {a:.2f} us, B {b:.2f} us, per-call ratio B/A {r:.3f}")

    worlds = [
        ("plaza, ORCA", lambda: bench_world(30), False),
        ("following", lambda: following_world(30), True),
        ("plaza, constant-velocity crowd", lambda: bench_world(30, model="cv"), False),
    ]
    pc = time.perf_counter
    for name, make, follow in worlds:
        w = make()
        states = record_states(w, follow)
        swa, swb = compile_world(w), compile_world(w)
        ca = [(s, th, p, r, b_lidar.disk_terms(s[0], s[1], p, r)) for s, th, p, r in states]
        cb = [(s, th, p, r, new_lidar.disk_terms(s[0], s[1], p, r)) for s, th, p, r in states]
        best = np.full((2, len(states)), np.inf)
        for rep in range(args.reps):
            for i, (a, b) in enumerate(zip(ca, cb, strict=True)):
                order = ((0, a, b_vis, swa), (1, b, new_vis, swb))
                for side, c, mod, sw_ in order if (i + rep) & 1 else order[::-1]:
                    t0 = pc()
                    mod.visible_fractions(c[0], c[1], c[2], c[3], sw_, w.visibility, people_terms=c[4])
                    best[side, i] = min(best[side, i], pc() - t0)
        a, b = best.mean(axis=1) * 1e6
        print(f"visibility, {len(states)} recorded states, {name}: A {a:.2f} us, B {b:.2f} us, ratio B/A {b / a:.3f}")

    for name, make, follow in worlds:
        meds_a, meds_b, ratios = [], [], []
        for _ in range(args.rounds):
            w = make()
            sa, sb = b_sim.ReferenceSimulator(), ReferenceSimulator()
            ra, rb = sa.reset(w, seed=0), sb.reset(w, seed=0)
            ta, tb = np.empty(300), np.empty(300)
            for i in range(360):
                ca_, cb_ = (follow_command(ra.state), follow_command(rb.state)) if follow else ((0.6, 0.1), (0.6, 0.1))
                if i & 1:
                    t0 = pc()
                    ra = sa.step(*ca_)
                    t1 = pc()
                    rb = sb.step(*cb_)
                    t2 = pc()
                    da, db = t1 - t0, t2 - t1
                else:
                    t0 = pc()
                    rb = sb.step(*cb_)
                    t1 = pc()
                    ra = sa.step(*ca_)
                    t2 = pc()
                    db, da = t1 - t0, t2 - t1
                if i >= 60:
                    ta[i - 60], tb[i - 60] = da, db
            meds_a.append(np.median(ta) * 1e3)
            meds_b.append(np.median(tb) * 1e3)
            ratios.append(np.median(tb / ta))
        print(
            f"full step, {name}: A {np.median(meds_a):.4f} ms, B {np.median(meds_b):.4f} ms (medians of {args.rounds} "
            f"rounds of 300 steps), per-step ratio B/A {np.median(ratios):.3f} "
            f"(rounds {' '.join(f'{x:.3f}' for x in ratios)})"
        )


if __name__ == "__main__":
    main()
