"""Closed loop on the heart and pocket scenarios: plan, then drive the plan to the goal.

The heart scenarios are the whole grasp task (traverse to the approach configuration, grasp,
transport; "end" is then task_complete); the pockets have a goal configuration.

Per scenario: VMMP planning time (the execution stage included), key configurations Q*,
waypoints, reshapes planned, whether the execution stage fell back to interpolating Q*,
simulated time to the goal (or the budget), wall time, real-time factor, physical stiffness
transitions per segment, and the smallest clearance of the robot's footprint to the
un-inflated obstacles (wheels included, geometry.footprint_polygon) while its wheels turn, beside
the plan's expected_duration_s. For a grasp task the clearance counts the object (at its logged
pose) only before the final-contact phase, where the bridge starts pressing on it by design.

    .venv/bin/python benchmarks/heart_closed_loop.py [--budget-s 900] [--scenarios heart_1 pocket_3]
        [--noisy-seed 1000]

``--noisy-seed SEED`` drives every scenario on the measured noisy twin (``noise: {preset:
measured}``, ``random_seed`` SEED) instead of the nominal model.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import time
from pathlib import Path

import numpy as np
import shapely

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.geometry import footprint_polygon
from twosr_drake.noise import NoiseParams
from twosr_drake.planning import PlanningError
from twosr_drake.run_plan import prepare_run
from twosr_drake.scenario import load_scenario
from twosr_drake.task import TaskPhase

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def moving_clearance_m(scenario, log) -> float:
    """Smallest distance of the footprint to an obstacle (and to the object before the final
    contact) while any wheel turns (m)."""
    union = shapely.union_all(scenario.obstacle_polygons())
    moving = np.abs(log.wheel_velocities).max(axis=1) > 1e-9
    clearance = min(
        footprint_polygon(q, scenario.params.robot).distance(union)
        for q in log.configuration[moving]
    )
    if scenario.manipulandum is None:
        return clearance
    if not scenario.goal.grasp:
        return min(
            clearance,
            min(
                footprint_polygon(q, scenario.params.robot).distance(
                    scenario.manipulandum_polygon()
                )
                for q in log.configuration[moving]
            ),
        )
    outline = np.asarray(scenario.manipulandum.outline, dtype=float)
    before = moving & (np.round(log.task_phase[:, 0]) < int(TaskPhase.FINAL_CONTACT))
    for q, (x, y, theta) in zip(log.configuration[before], log.object_pose[before]):
        c, s = np.cos(theta), np.sin(theta)
        placed = shapely.Polygon(outline @ np.array([[c, s], [-s, c]]) + [x, y])
        clearance = min(clearance, footprint_polygon(q, scenario.params.robot).distance(placed))
    return clearance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--budget-s",
        type=float,
        default=None,
        help="simulated time budget (default: the scenario's duration_s)",
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=[*(f"heart_{i}" for i in range(1, 5)), *(f"pocket_{i}" for i in range(1, 5))],
    )
    parser.add_argument(
        "--noisy-seed",
        type=int,
        default=None,
        help="drive on the measured noisy twin (noise preset measured) with this random seed",
    )
    args = parser.parse_args()
    print(
        f"{'scenario':9s} {'plan s':>6s} {'Q*':>3s} {'wp':>3s} {'resh':>4s} {'exp s':>6s} "
        f"{'budget s':>8s} {'end':>12s} {'sim s':>6s} {'wall s':>6s} {'RTF':>5s} {'trans s1/s2':>11s} "
        f"{'min clr mm':>10s}"
    )
    for name in args.scenarios:
        scenario = load_scenario(SCENARIOS / f"{name}.yaml")
        if args.noisy_seed is not None:
            scenario = dc.replace(
                scenario, noise=NoiseParams(preset="measured"), random_seed=args.noisy_seed
            )
        clock = time.perf_counter()
        try:
            run = prepare_run(scenario, duration_s=args.budget_s)
            plan = run.vmmp_plan
        except PlanningError as error:
            print(
                f"{scenario.name:9s} {time.perf_counter() - clock:6.2f} planning failed: {error}",
                flush=True,
            )
            continue
        planning_s = time.perf_counter() - clock
        log = simulate(run)
        s1, s2 = log.stiffness_transitions()
        print(
            f"{scenario.name:9s} {planning_s:6.2f} {len(plan.key_configurations):3d} "
            f"{len(plan.waypoints):3d} {plan.execution.reshape_count:4d} "
            f"{plan.expected_duration_s:6.1f} {run.time_budget_s:8.1f} {log.termination:>12s} {log.simulated_s:6.1f} "
            f"{log.wall_time_s:6.1f} {log.realtime_factor:5.1f} {f'{s1}/{s2}':>11s} "
            f"{moving_clearance_m(scenario, log) * 1e3:10.1f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
