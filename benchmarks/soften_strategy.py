"""Time to target of each shape strategy (ControlParams.shape_strategy), closed loop.

The full closed-loop diagram of twosr_drake.diagrams.simulation (plant, thermal bridge,
stiffness FSM, Motion & Morphology controller, mode-switched MPC) on an open floor. The
targets need both segments shaped: some lie on mode 11's reachable curve (similar
curvatures), some do not (opposite signs). The robot starts straight and cold.

    .venv/bin/python benchmarks/soften_strategy.py [--budget 600]
"""

from __future__ import annotations

import argparse

import numpy as np

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.scenario import Goal, Scenario, Workspace

TARGETS = {
    "on-curve (8, 8)": [0.10, 0.05, 0.3, 8.0, 8.0],
    "on-curve (-12, -10)": [-0.05, 0.10, -0.5, -12.0, -10.0],
    "off-curve (10, -10)": [0.10, -0.05, 0.2, 10.0, -10.0],
    "off-curve (-6, 14)": [0.0, 0.15, 1.0, -6.0, 14.0],
}
STRATEGIES = ("sequential", "pipelined", "simultaneous", "auto")


def run(strategy: str, goal, budget_s: float):
    """Simulate the scenario diagram from the straight cold robot at the origin to ``goal``."""
    scenario = Scenario(
        name=strategy,
        workspace=Workspace(-1.0, 1.0, -1.0, 1.0),
        goal=Goal(configuration=list(goal)),
        duration_s=budget_s,
    )
    scenario.params.control.shape_strategy = strategy
    return simulate(scenario)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=600.0, help="simulated time budget (s)")
    parser.add_argument("--strategies", nargs="*", default=list(STRATEGIES))
    args = parser.parse_args()
    print(
        f"{'target':22s} {'strategy':13s} {'reached':>7s} {'t (s)':>7s} {'transitions':>11s} "
        f"{'max |w|':>7s} {'wall (s)':>8s}"
    )
    totals = {s: 0.0 for s in args.strategies}
    for name, goal in TARGETS.items():
        for strategy in args.strategies:
            log = run(strategy, goal, args.budget)
            totals[strategy] += log.time[-1]
            reached = log.termination == "goal_reached"
            transitions = "/".join(str(n) for n in log.stiffness_transitions())
            print(
                f"{name:22s} {strategy:13s} {str(reached):>7s} {log.time[-1]:7.1f} "
                f"{transitions:>11s} {np.abs(log.wheel_velocities).max():7.2f} "
                f"{log.wall_time_s:8.2f}",
                flush=True,
            )
    print(
        "total time to target over the targets:",
        ", ".join(f"{s} {t:.0f} s" for s, t in totals.items()),
    )


if __name__ == "__main__":
    main()
