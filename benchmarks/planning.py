"""VMMP planning time: the heart scenarios (median of 5) and random arenas of 10, 100, 1000 boxes.

    .venv/bin/python benchmarks/planning.py [--repeats 5] [--seed 0]

Heart scenarios: whole-plan wall time (all seven stages) and the per-stage medians.
Random arenas (twosr_drake.planning.fields.open_box_arena, seed --seed): boxes of the
experiments' size (0.16 x 0.10 m, random position and heading) at 8 % floor coverage, in a
square arena that grows with their number; the start sits in the lower-left corner and the
goal in the upper-right one. Success rates over many seeds and the OMPL comparison:
benchmarks/planning_fields.py. Reported per arena: total time, stage
times, or the stage that raised PlanningError (a random arena may have no passage).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from twosr_drake.planning import PlanningError, fields, plan_vmmp
from twosr_drake.planning.pipeline import STAGES
from twosr_drake.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]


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
    print(
        f"{'scenario':<10} {'total':>7} "
        + " ".join(f"{s:>12}" for s in STAGES)
        + "  samples  keys  max residual (mm)"
    )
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
        print(
            f"heart_{i:<4} {total * 1e3:7.1f} "
            + " ".join(f"{t * 1e3:12.1f}" for t in stages)
            + f"  {_fit_samples(plan):>7}  {len(plan.key_configurations):4d}"
            f"  {_fit_residual_mm(plan)}"
        )

    print("\nrandom arenas (one plan each, ms)")
    for count in (10, 100, 1000):
        scenario = fields.open_box_arena(count, args.seed)
        elapsed, plan, error = time_plan(scenario)
        side = scenario.workspace.x_max
        if plan is None:
            print(
                f"{count:5d} boxes, {side:5.2f} m arena: {elapsed * 1e3:8.1f} ms until "
                f"PlanningError in stage {error.stage!r}: {error.reason}"
            )
            continue
        stages = ", ".join(f"{s} {plan.timings_s[s] * 1e3:.1f}" for s in STAGES)
        print(
            f"{count:5d} boxes, {side:5.2f} m arena: total {elapsed * 1e3:8.1f} ms "
            f"({_fit_samples(plan)} samples; {stages})"
        )


def _fit_samples(plan) -> str:
    """The fitted configurations' count, or "-" for a plan the guide did not fit (a plan of
    passage shapes only has no fit)."""
    return "-" if plan.configurations is None else str(len(plan.configurations))


def _fit_residual_mm(plan) -> str:
    return "-" if plan.fit_residuals_m is None else f"{plan.fit_residuals_m.max() * 1e3:.1f}"


if __name__ == "__main__":
    main()
