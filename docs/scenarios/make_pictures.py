"""Draw one instance of each scenario type to docs/scenarios/<name>.png.

Usage (from the repository root, with followbench-core and followbench-scenarios installed)::

    python docs/scenarios/make_pictures.py            # all 19 types, seed 0, back following
    python docs/scenarios/make_pictures.py corridor --seed 3 --follow side

Each picture shows the layout, the people's A* routes (as the simulator plans them), the
target, the humans and the robot's start pose, via ``followbench.sim.render.render_png``.
(``fb show scenario NAME -p k=v --seed N --out FILE.png`` draws the same for one instance.)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from followbench.scenario import build_instance
from followbench.sim.render import render_png
from followbench.sim.simulator import ReferenceSimulator
from followbench_scenarios import ALL_SCENARIOS

HERE = Path(__file__).resolve().parent


def main() -> None:
    by_name = {c.name: c for c in ALL_SCENARIOS}
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"scenario types (default: all): {', '.join(by_name)}")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--follow", choices=("back", "side"), default="back")
    ap.add_argument("--out", type=Path, default=HERE)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.names or list(by_name):
        cls = by_name[name]
        world = build_instance(cls, {"follow": args.follow}, args.seed)
        sim = ReferenceSimulator()
        sim.reset(world, args.seed)
        title = f"{cls.versioned_name()}  (seed {args.seed}, {args.follow} following, defaults)"
        path = render_png(args.out / f"{name}.png", world, state=sim.state, routes=sim.routes_xy, title=title, dpi=80)
        print(path)


if __name__ == "__main__":
    main()
