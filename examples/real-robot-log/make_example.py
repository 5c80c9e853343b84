"""Generate the example real-robot log (follow.json, follow.csv) in this folder.

A 30 s, 10 Hz recording of a differential-drive robot following 1.5 m behind a target who
walks along a gentle S-curve at 0.7-1.4 m/s. The robot (capped at 1.1 m/s) falls behind while
the target walks briskly; a passer-by crosses the gap between them around t = 9 s (a short
occlusion, about 1 s); a second one walks past the robot in the opposite direction around
t = 20 s. Odometry and tracker noise are a few centimetres.
Deterministic (fixed seed). Run: ``python examples/real-robot-log/make_example.py``.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DT = 0.1
T = 301  # 30 s
GAP = 1.5
R_PERSON = 0.3


def target_path(t: np.ndarray) -> np.ndarray:
    """The target's walk: 1.0 m/s along x, a brisk 1.4 m/s stretch (t in [4, 9) s) during
    which the robot (capped at 1.1 m/s) falls behind, then 0.7 m/s while it catches up."""
    speed = np.where((t >= 4.0) & (t < 9.0), 1.4, np.where((t >= 9.0) & (t < 15.0), 0.7, 1.0))
    x = 2.0 + np.concatenate(([0.0], np.cumsum(speed[:-1] * DT)))
    y = 5.0 + 0.8 * np.sin(2.0 * math.pi * t / 20.0)
    return np.column_stack((x, y))


def occluded(robot: np.ndarray, target: np.ndarray, person: np.ndarray, r: float) -> bool:
    """The segment robot -> target passes through the person's disk."""
    d = target - robot
    f = np.clip(np.dot(person - robot, d) / np.dot(d, d), 0.0, 1.0)
    return bool(np.linalg.norm(robot + f * d - person) < r)


def main() -> None:
    rng = np.random.default_rng(7)
    t = DT * np.arange(T)
    target = target_path(t)
    # passers-by: (start time, start xy, velocity)
    walkers = [
        (6.0, np.array([10.6, 8.73]), np.array([0.3, -1.1])),
        (16.0, np.array([26.0, 6.2]), np.array([-1.2, 0.0])),
    ]
    humans = np.full((T, 2, 2), np.nan)
    for j, (t0, p0, v) in enumerate(walkers):
        active = (t >= t0) & (t <= t0 + 9.0)
        humans[active, j] = p0 + (t[active] - t0)[:, None] * v

    th0 = math.atan2(target[1, 1] - target[0, 1], target[1, 0] - target[0, 0])
    pose = np.zeros((T, 3))
    pose[0] = (target[0, 0] - GAP * math.cos(th0), target[0, 1] - GAP * math.sin(th0), th0)
    vel = np.zeros((T, 2))
    vel[0] = (1.0, 0.0)
    for k in range(1, T):
        x, y, th = pose[k - 1]
        goal = target[k - 1]
        dx, dy = goal[0] - x, goal[1] - y
        dist = math.hypot(dx, dy)
        err = (math.atan2(dy, dx) - th + math.pi) % (2 * math.pi) - math.pi
        v_cmd = float(np.clip(1.0 + 1.2 * (dist - GAP), 0.0, 1.1))
        w_cmd = float(np.clip(2.0 * err, -1.5, 1.5))
        v = vel[k - 1, 0] + float(np.clip(v_cmd - vel[k - 1, 0], -0.15, 0.15))  # 1.5 m/s^2
        w = w_cmd
        pose[k] = (
            x + v * DT * math.cos(th + 0.5 * w * DT),
            y + v * DT * math.sin(th + 0.5 * w * DT),
            (th + w * DT + math.pi) % (2 * math.pi) - math.pi,
        )
        vel[k] = (v, w)

    noisy_pose = pose + np.column_stack((rng.normal(0, 0.01, (T, 2)), rng.normal(0, 0.005, T)))
    noisy_vel = vel + rng.normal(0, 0.01, (T, 2))
    noisy_target = target + rng.normal(0, 0.03, (T, 2))
    visible = np.ones(T, bool)
    for k in range(T):
        for j in range(humans.shape[1]):
            if not np.isnan(humans[k, j, 0]) and occluded(pose[k, :2], target[k], humans[k, j], R_PERSON):
                visible[k] = False

    samples = []
    rows = []
    for k in range(T):
        s = {
            "t": round(float(t[k]), 3),
            "x": round(float(noisy_pose[k, 0]), 4),
            "y": round(float(noisy_pose[k, 1]), 4),
            "theta": round(float(noisy_pose[k, 2]), 4),
            "v": round(float(noisy_vel[k, 0]), 4),
            "w": round(float(noisy_vel[k, 1]), 4),
            "target_x": round(float(noisy_target[k, 0]), 4),
            "target_y": round(float(noisy_target[k, 1]), 4),
            "target_visible": bool(visible[k]),
            "collision": False,
        }
        rows.append(dict(s))
        s["humans"] = [
            {"id": j + 1, "x": round(float(humans[k, j, 0]), 4), "y": round(float(humans[k, j, 1]), 4), "r": R_PERSON}
            for j in range(humans.shape[1])
            if not np.isnan(humans[k, j, 0])
        ]
        samples.append(s)
    doc = {
        "dt_s": DT,
        "n_min_steps": 300,
        "follow": {"mode": "back", "distance_m": GAP, "side": "left"},
        "robot": {"length_m": 0.70, "width_m": 0.55},
        "target_radius_m": R_PERSON,
        "termination": "completed",
        "meta": {
            "description": "synthetic example: back-following at 1.5 m, one occlusion, two passers-by",
            "generator": "examples/real-robot-log/make_example.py",
            "seed": 7,
        },
        "samples": samples,
    }
    (HERE / "follow.json").write_text(json.dumps(doc, indent=None, separators=(",", ":")) + "\n", encoding="utf-8")
    with open(HERE / "follow.csv", "w", newline="", encoding="utf-8") as fh:
        fields = ["t", "x", "y", "theta", "v", "w", "target_x", "target_y", "target_visible", "collision"]
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for r in rows:
            writer.writerow({**r, "target_visible": int(r["target_visible"]), "collision": int(r["collision"])})
    print(f"wrote {HERE / 'follow.json'} and {HERE / 'follow.csv'}: {T} samples, {int((~visible).sum())} invisible")


if __name__ == "__main__":
    main()
