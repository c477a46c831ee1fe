"""VMMP planning time: the heart scenarios (median of 5) and random arenas of 10, 100, 1000 boxes.

    .venv/bin/python benchmarks/planning.py [--repeats 5] [--seed 0]

Heart scenarios: whole-plan wall time (all seven stages) and the per-stage medians.
Random arenas: boxes of the experiments' size (0.16 x 0.10 m, random position and heading) at
a fixed floor coverage, in a square arena that grows with their number; the start sits in the
lower-left corner and the goal in the upper-right one. Reported per arena: total time, stage
times, or the stage that raised PlanningError (a random arena may have no passage).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np
from shapely.affinity import rotate, translate
from shapely.geometry import box

from twosr_drake.geometry import robot_geometry
from twosr_drake.planning import PlanningError, plan_vmmp
from twosr_drake.planning.pipeline import STAGES
from twosr_drake.scenario import Goal, Obstacle, Scenario, Workspace, load_scenario

ROOT = Path(__file__).resolve().parents[1]
BOX_SIZE_M = (0.16, 0.10)
COVERAGE = 0.08  # fraction of the floor the boxes cover (the heart scenarios: about 0.07)
CORNER_MARGIN_M = 0.3  # start and goal middle points sit this far from their corners


def random_arena(count: int, rng: np.random.Generator) -> Scenario:
    """A square arena with count random boxes that keep clear of the start and goal robots."""
    side = math.sqrt(count * BOX_SIZE_M[0] * BOX_SIZE_M[1] / COVERAGE) + 2 * CORNER_MARGIN_M
    start = np.array([CORNER_MARGIN_M, CORNER_MARGIN_M, math.pi / 4, 0.0, 0.0])
    goal = np.array([side - CORNER_MARGIN_M, side - CORNER_MARGIN_M, math.pi / 4, 0.0, 0.0])
    keep_out = [robot_geometry(q).footprint().buffer(0.1) for q in (start, goal)]
    template = box(-BOX_SIZE_M[0] / 2, -BOX_SIZE_M[1] / 2, BOX_SIZE_M[0] / 2, BOX_SIZE_M[1] / 2)
    obstacles = []
    while len(obstacles) < count:
        x, y = rng.uniform(0.0, side, 2)
        poly = translate(rotate(template, rng.uniform(0.0, 180.0)), x, y)
        if not any(poly.intersects(k) for k in keep_out):
            obstacles.append(Obstacle(vertices=[list(p) for p in np.asarray(poly.exterior.coords)[:-1]]))
    return Scenario(name=f"random_{count}", workspace=Workspace(0.0, side, 0.0, side),
                    obstacles=obstacles, initial_configuration=start.tolist(),
                    goal=Goal(configuration=goal.tolist()))


def time_plan(scenario: Scenario):
    clock = time.perf_counter()
    try:
        plan = plan_vmmp(scenario)
    except PlanningError as e:
        return time.perf_counter() - clock, None, e
    return time.perf_counter() - clock, plan, None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    print(f"heart scenarios, median of {args.repeats} (ms)")
    print(f"{'scenario':<10} {'total':>7} " + " ".join(f"{s:>12}" for s in STAGES)
          + "  samples  keys  max residual (mm)")
    for i in range(1, 5):
        scenario = load_scenario(ROOT / "scenarios" / f"heart_{i}.yaml")
        runs = [time_plan(scenario) for _ in range(args.repeats)]
        plans = [p for _, p, _ in runs]
        if any(p is None for p in plans):
            print(f"heart_{i:<4} failed: {next(e for _, _, e in runs if e is not None)}")
            continue
        total = statistics.median(t for t, _, _ in runs)
        stages = [statistics.median(p.timings_s[s] for p in plans) for s in STAGES]
        plan = plans[0]
        print(f"heart_{i:<4} {total * 1e3:7.1f} " + " ".join(f"{t * 1e3:12.1f}" for t in stages)
              + f"  {len(plan.configurations):7d}  {len(plan.key_configurations):4d}"
              f"  {plan.fit_residuals_m.max() * 1e3:.1f}")

    print("\nrandom arenas (one plan each, ms)")
    rng = np.random.default_rng(args.seed)
    for count in (10, 100, 1000):
        scenario = random_arena(count, rng)
        elapsed, plan, error = time_plan(scenario)
        side = scenario.workspace.x_max
        if plan is None:
            print(f"{count:5d} boxes, {side:5.2f} m arena: {elapsed * 1e3:8.1f} ms until "
                  f"PlanningError in stage {error.stage!r}: {error.reason}")
            continue
        stages = ", ".join(f"{s} {plan.timings_s[s] * 1e3:.1f}" for s in STAGES)
        print(f"{count:5d} boxes, {side:5.2f} m arena: total {elapsed * 1e3:8.1f} ms "
              f"({len(plan.configurations)} samples; {stages})")


if __name__ == "__main__":
    main()
