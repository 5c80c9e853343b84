"""Where the robot follows: the robot-target gap of every step, against the personal zone.

    fb bench paper-cistats --planners mpc,mpc-traj,mpc-ds,bso-hfc --seeds 10 --logs LOGS --store S
    python benchmarks/following_gap.py LOGS [LOGS ...] [--profile paper]

For every episode log (``.npz``, searched recursively) the gap d_k to the target under the metric
profile's radius convention (followbench.metrics; the paper profile: centre distance minus the
robot's circumradius and the target's radius) is taken at every step, and the steps are split as
TinTPerson splits them: inside the private zone (d <= lo), in the personal zone (lo < d < hi:
what TinTPerson counts) and beyond it (d >= hi, trailing). Printed per planner, compat mode,
scenario and following mode: the share of the episodes' steps in each band (pooled steps), the
median and 90th percentile of the gap, and the episodes' mean TinTPerson as the metric reports
it (of N_max; these shares are of the steps run). This is the measurement behind
docs/results-why.md's "The MPC family trails its following pose".
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from followbench.episode import EpisodeLog
from followbench.metrics.geometry import robot_dims, robot_disk_gap, target_radius
from followbench.metrics.profiles import profile_constants


def gaps(log: EpisodeLog, consts: dict) -> np.ndarray:  # type: ignore[type-arg]
    length, width = robot_dims(log)
    g = robot_disk_gap(
        log.robot_pose,
        log.target_pos,
        target_radius(log, consts["target_radius_m"]),
        mode=consts["robot_radius"],
        length_m=length,
        width_m=width,
    )
    return np.asarray(g, float)[1:]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--profile", default="paper")
    a = ap.parse_args(argv)
    consts = profile_constants(a.profile)
    lo, hi = (float(v) for v in consts["personal_zone_m"])
    pooled: dict[tuple[str, ...], list[np.ndarray]] = defaultdict(list)
    for folder in a.folders:
        paths = sorted(Path(folder).rglob("*.npz"))
        if not paths:
            print(f"error: no episode logs (.npz) under {folder}", file=sys.stderr)
            return 2
        for p in paths:
            log = EpisodeLog.load(p)
            h = log.header
            key = (
                str(h["planner"]["name"]),
                str(h.get("compat", "followbench")),
                str(h.get("scenario", {}).get("name", "?")),
                str(h["follow"]["mode"]),
            )
            pooled[key].append(gaps(log, consts))
    print(f"profile {a.profile}: private zone d <= {lo} m, personal zone {lo} < d < {hi} m (TinTPerson)")
    print("planner   compat       scenario           follow  episodes  steps  private%  zone%  beyond%  median  p90")
    for key in sorted(pooled):
        g = np.concatenate(pooled[key])
        print(
            f"{key[0]:<9} {key[1]:<12} {key[2]:<18} {key[3]:<7} {len(pooled[key]):>8} {g.size:>6} "
            f"{100 * np.mean(g <= lo):>8.1f} {100 * np.mean((g > lo) & (g < hi)):>6.1f} {100 * np.mean(g >= hi):>8.1f} "
            f"{np.median(g):>7.2f} {np.quantile(g, 0.9):>5.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
