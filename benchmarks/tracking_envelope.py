"""The closed loop's tracking envelope: how far the driven robot strays from its VMMP plan.

    nice -n 10 .venv/bin/python benchmarks/tracking_envelope.py --seeds 10      # ~40 runs, a few min

Per run (a generated field of ``twosr_drake.planning.fields``, TUNING_SEEDS only, both start
headings of START_HEADINGS_RAD, planned once, then driven nominal and on the measured noisy twin
``noise: {preset: measured}`` with the field's seed as noise seed), the errors of the simulated
(true) configuration against the plan; also ``--tight-seeds`` fields of ``tight_field`` (bays,
channels, hairpins; one the planner cannot plan is left out and named). The real-kind fields
plan rigid moves only, so the shape errors come from the tight fields and ``bent_goal_case``: the same TUNING seeds on an open floor, a bent goal
the robot reshapes into before it drives there: its shape errors count, its pose errors do
not (its one leg start -> goal is no planned path: the planner's legs are planning.waypoint.step_m /
planning.waypoint.step_rad short; and without a plan the source stops it at the loose tolerances).

- moving: every logged sample while the supervisor drives rigid (phase MOVE) toward waypoint
  i (not a reshape's waypoint: there the robot drives back from the planned swing of {B},
  which the reshape's check covers, 50 mm and 0.45 rad in a hairpin): the distance of {B} from the planned path there, the nearer of the legs
  waypoints[i-1] -> waypoints[i] and the one before it (segments in the plane: the source
  moves on within the arrival tolerance, so leg i may start short of its start), and the
  heading and curvature errors against that leg interpolated at {B}'s projection onto it;
- at rest: where the robot stands (control.tracking.stops: the goal, a reshape's station and
  the reshape's own waypoint): the pose errors of the first sample of each reshape (phase
  TRANSITION, the wheels held; a later transition of the same reshape comes after a bend
  swung {B} as planned) against its station, each arrival (the sample where the
  controller's target_reached rises) at a stop against that waypoint, and the run's last
  sample against the goal. An arrival at a waypoint the robot passes is no rest: the robot
  enters the tolerance circle moving and the source moves on (counted so, the "rest" error
  was the tolerance circle itself, 15.4 mm); its path error is in the moving figures.

It prints, per condition (nominal, noisy) and over both, the max and the 99th / 95th
percentiles of each error, and the six numbers of ``TrackingEnvelopeParams`` as the
``params: tracking:`` YAML: the statistic they take is the MAX over every run of both
conditions (the envelope the planning margin must cover, not a typical error).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import math
import os
import time

import numpy as np

from twosr_drake.control.supervisor import Phase
from twosr_drake.control.tracking import stops
from twosr_drake.diagrams.simulation import simulate
from twosr_drake.geometry import wrap_angle
from twosr_drake.noise import NoiseParams
from twosr_drake.params import Params
from twosr_drake.planning import PlanningError, fields
from twosr_drake.planning.execution import needs_reshape
from twosr_drake.run_plan import plan_scenario
from twosr_drake.scenario import Goal, Scenario, Workspace, validate_scenario

ERRORS = ("position_m", "heading_rad", "curvature_per_m")
BUDGET_S = 300.0
"""Simulated time budget per run (s), the 200-run sweep's (the noisy twin's slip halves the speed)."""
TIGHT_BUDGET_S = 900.0
"""A tight field's budget (s): one or two reshapes of up to 200 s each on the noisy twin."""


BENT_GOAL_DISTANCE_M = (0.2, 0.4)
"""Range of a bent goal's distance from the straight start at the origin."""
BENT_GOAL_CURVATURE = (2.0, 0.8)
"""A bent goal's curvature magnitudes are uniform between this multiple of dkappa_min (so the
supervisor reshapes both segments) and this fraction of the chain's limit, signs at random."""


def bent_goal_case(seed: int) -> Scenario:
    """An open floor, the straight robot at the origin, a bent goal drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    scenario = Scenario(
        name=f"bent_{seed}",
        random_seed=int(seed),
        workspace=Workspace(-0.7, 0.7, -0.7, 0.7),
        duration_s=BUDGET_S,
    )
    low = BENT_GOAL_CURVATURE[0] * scenario.params.control.dkappa_min_per_m
    high = BENT_GOAL_CURVATURE[1] * scenario.params.robot.curvature_limit_per_m
    distance, direction = rng.uniform(*BENT_GOAL_DISTANCE_M), rng.uniform(-math.pi, math.pi)
    goal = [
        distance * math.cos(direction),
        distance * math.sin(direction),
        rng.uniform(-math.pi, math.pi),
        *(rng.uniform(low, high, 2) * rng.choice([-1.0, 1.0], 2)),
    ]
    scenario = dc.replace(scenario, goal=Goal(configuration=[round(float(v), 5) for v in goal]))
    validate_scenario(scenario)
    return scenario


def leg_errors(q, leg_from, leg_to) -> np.ndarray:
    """(n, 3) errors of configurations q (n, 5) against the leg leg_from -> leg_to (5 each):
    distance of {B} to the segment, heading error against the leg's heading interpolated at
    {B}'s projection onto it, and the largest curvature error against leg_to's shape (the
    rigid robot drives a leg in the shape it reshaped into at its start)."""
    q = np.atleast_2d(q)
    a, b = np.asarray(leg_from, float), np.asarray(leg_to, float)
    d = b[:2] - a[:2]
    length2 = float(d @ d)
    s = np.zeros(len(q)) if length2 == 0.0 else np.clip((q[:, :2] - a[:2]) @ d / length2, 0.0, 1.0)
    nearest = a[:2] + s[:, None] * d
    heading = a[2] + s * wrap_angle(b[2] - a[2])
    return np.column_stack(
        [
            np.hypot(*(q[:, :2] - nearest).T),
            np.abs(wrap_angle(q[:, 2] - heading)),
            np.abs(q[:, 3:5] - b[3:5]).max(axis=1),
        ]
    )


def point_errors(q, target) -> np.ndarray:
    """(n, 3) errors of configurations q (n, 5) against one configuration."""
    return leg_errors(q, target, target)


def run_errors(log, waypoints, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(moving (m, 3), at rest (r, 3)) errors of one closed-loop run against its waypoints
    (the run's params: its control tolerances say which waypoints are stops)."""
    q = log.configuration
    # A run without a plan (a bent goal) drives its one leg from the start.
    index = (
        np.round(log.waypoint_index[:, 0]).astype(int)
        if "waypoint_index" in log.signals
        else np.ones(len(q), dtype=int)
    )
    phase = np.round(log.phase[:, 0]).astype(int)
    moving = []
    for i in range(1, len(waypoints)):
        rows = (index == i) & (phase == int(Phase.MOVE))
        if "waypoint_index" in log.signals and needs_reshape(
            waypoints[i - 1][3:5], waypoints[i][3:5], params
        ):
            # A reshape's waypoint: the robot drives back from where the planned swing took
            # {B} (the swing is checked with the reshape), and before the reshape starts it
            # is still in the old shape: no leg to track.
            continue
        if rows.any():
            # The source moves on within the arrival tolerance, so a robot starting leg i may
            # still be short of its start, on leg i - 1: the nearer of the two legs counts.
            legs = [
                leg_errors(q[rows], waypoints[j - 1], waypoints[j])
                for j in range(max(i - 1, 1), i + 1)
            ]
            nearest = np.argmin([e[:, 0] for e in legs], axis=0)
            moving.append(np.choose(nearest[:, None], legs))
    at_stop = stops(waypoints, params)
    reached = log.target_reached[:, 0] > 0.5
    rises = np.flatnonzero(reached[1:] & ~reached[:-1]) + 1
    # The waypoint an arrival is at: the supervisor's goal when it judged it reached (its
    # logged reference, written by the same update; pose and shape, as a reshape's waypoint
    # has its station's pose), the source's index or the one before it. On the noisy twin's
    # 0.21 s loop the source's move to the next waypoint falls in the arrival's own logged
    # sample, so the index alone put every arrival at the next waypoint (54 mm, 0.27 rad and
    # the whole reshape as "rest" errors, on a9cfe85 as after it).
    arrived = [
        min(
            (w for w in (index[k] - 1, index[k]) if 0 <= w < len(waypoints)),
            key=lambda w: float(np.abs(waypoints[w] - log.reference_configuration[k]).sum()),
        )
        for k in rises
    ]
    rest = [point_errors(q[k], waypoints[w]) for k, w in zip(rises, arrived) if at_stop[w]]
    held = phase == int(Phase.TRANSITION)
    for i in range(1, len(waypoints)):
        rows = np.flatnonzero(held & (index == i))
        if len(rows) and needs_reshape(waypoints[i - 1][3:5], waypoints[i][3:5], params):
            # The reshape's first sample, where the robot stopped for it (later transitions
            # of the same reshape come after a bend has swung {B}): the pose against the
            # station, the shape not yet due.
            errors = point_errors(q[rows[0]], waypoints[i - 1])
            errors[:, 2] = np.nan
            rest.append(errors)
    rest.append(point_errors(q[-1], waypoints[-1]))
    if "waypoint_index" not in log.signals:
        # No plan: the source's default (loose) tolerances, no stop a plan asks for.
        for errors in moving + rest:
            errors[:, :2] = np.nan
    return (np.vstack(moving) if moving else np.zeros((0, 3))), np.vstack(rest)


def _stats(values: np.ndarray) -> str:
    values = values[~np.isnan(values)]
    if len(values) == 0:
        return "-"
    return " / ".join(
        f"{v:.4f}" for v in (values.max(), np.percentile(values, 99), np.percentile(values, 95))
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seeds", type=int, default=10, help="TUNING_SEEDS used (x 2 headings x 2 conditions)"
    )
    parser.add_argument("--generator", default="real_field")
    parser.add_argument(
        "--tight-seeds",
        type=int,
        default=3,
        help="TUNING_SEEDS of fields.tight_field also driven (their reshapes in a bay)",
    )
    args = parser.parse_args()
    print(f"load {' '.join(f'{v:.2f}' for v in os.getloadavg())}", flush=True)
    errors = {"nominal": ([], []), "noisy": ([], [])}
    outcomes = {"nominal": {}, "noisy": {}}
    cpu = time.process_time()
    cases = []
    for seed in fields.TUNING_SEEDS[: args.seeds]:
        cases += [
            dc.replace(
                getattr(fields, args.generator)(seed, start_heading_rad=heading),
                duration_s=BUDGET_S,
            )
            for heading in fields.START_HEADINGS_RAD
        ]
        cases.append(bent_goal_case(seed))
    cases += [
        dc.replace(fields.tight_field(seed), duration_s=TIGHT_BUDGET_S)
        for seed in fields.TUNING_SEEDS[: args.tight_seeds]
    ]
    for scenario in cases:
        plan = None
        waypoints = np.array([scenario.initial_configuration, scenario.goal.configuration])
        if scenario.obstacles:
            try:
                plan = plan_scenario(scenario)
            except PlanningError as error:
                print(f"{scenario.name}: no plan ({error})", flush=True)
                continue
            waypoints = plan.waypoints
        for condition, noise in (
            ("nominal", NoiseParams()),
            ("noisy", NoiseParams(preset="measured")),
        ):
            log = simulate(dc.replace(scenario, noise=noise), plan=plan)
            moving, rest = run_errors(log, waypoints, scenario.params)
            errors[condition][0].append(moving)
            errors[condition][1].append(rest)
            outcomes[condition][log.termination] = outcomes[condition].get(log.termination, 0) + 1
            print(
                f"{scenario.name} {condition}: {log.termination} at {log.simulated_s:.1f} s; "
                f"moving max {np.round(np.nanmax(moving, axis=0), 4) if len(moving) else '-'}, "
                f"at rest max {np.round(np.nanmax(rest, axis=0), 4)}",
                flush=True,
            )
    print(
        f"\nCPU {time.process_time() - cpu:.0f} s, load {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    )
    print("max / p99 / p95; position m, heading rad, curvature 1/m")
    envelope = {}
    pooled = {
        kind: np.vstack([e for c in errors.values() for e in c[k]])
        for k, kind in enumerate(("moving", "rest"))
    }
    for condition, (moving, rest) in errors.items():
        print(f"{condition} ({outcomes[condition]}):")
        for kind, parts in (("moving", moving), ("rest", rest)):
            values = np.vstack(parts)
            print(
                f"  {kind:6s} "
                + "; ".join(f"{name} {_stats(values[:, j])}" for j, name in enumerate(ERRORS))
            )
    for kind, values in pooled.items():
        for j, name in enumerate(ERRORS):
            unit = name.split("_", 1)[1]
            envelope[f"{name.split('_')[0]}_{kind}_{unit}"] = float(np.nanmax(values[:, j]))
    print(
        "\nparams:\n  tracking: {"
        + ", ".join(f"{k}: {math.ceil(v * 1e4) / 1e4:g}" for k, v in envelope.items())
        + "}"
    )


if __name__ == "__main__":
    main()
