"""Tight fields (issue 16): plan and drive the tight family, nominal and on the measured noisy twin.

    .venv/bin/python benchmarks/tight_fields.py --seeds tuning --count 4     # tune on these
    nice -n 10 .venv/bin/python benchmarks/tight_fields.py --seeds test --count 10 \\
        --out out/tight_fields_test.jsonl                                    # the figure

Cases: ``twosr_drake.planning.fields.tight_field(seed, kind)`` for the first ``--count`` seeds
of TUNING_SEEDS or TEST_SEEDS (``--seeds``) and each kind of ``--kinds`` (curved dead-end
bays, narrow curved channels, hairpin pockets). Each case is planned once with the public
``plan_scenario`` (CPU time, ``time.process_time``) and driven in closed loop with the public
``simulate`` on each twin of ``--twins``: ``nominal`` (the ideal model) and ``noisy``
(``noise: {preset: measured}``, the noisy twin of benchmarks/sweep.py, seeded by the field's
seed).

Per case and twin it prints: planned?, the run's termination, reached?, the minimum
wheel-inclusive clearance over EVERY logged sample (an independent shapely check:
``geometry.footprint_polygon`` of each logged configuration against the un-inflated obstacles
and the walls, none of the planner's clearance code), CPU planning time, the plan's reshapes
and the stiffness transitions the run made. A case succeeds (issue 16's rule) when it was
planned and driven to the goal with at least ``--min-clearance-m`` (2 mm) at every logged
sample; a touch is a failure. Each row also says what the plan kept and assumed
(``VmmpPlan.min_clearance_m``, ``margin_m``, ``ExecutionPlan.envelope_fraction``) and, for a
driven run, where it came closest (``worst_sample``: the time, the waypoint it was heading
for and its move's planned clearance, moving / at rest / reshaping, the position, heading and
curvature errors against the plan there). The summary gives the success rate per twin with its 95 %
Wilson interval and the failure classes (unplanned, not reached, touched, under the
clearance). ``--plan-only`` plans each case without driving it (twin ``plan``, success =
planned): the quick loop for tuning the planner. Rows go to ``--out`` (JSON lines); ``--summarize FILE`` prints the summary of a
finished file again.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import shapely

REPO = Path(__file__).resolve().parents[1]
MIN_CLEARANCE_M = 0.002
"""Issue 16's success rule: at least this much wheel-inclusive clearance at every sample."""


def logged_clearances(log, scenario) -> np.ndarray:
    """Per logged sample: footprint_clearances of the logged configuration."""
    return footprint_clearances(log.configuration, scenario)


def footprint_clearances(configurations, scenario) -> np.ndarray:
    """Per configuration: the wheel-inclusive footprint's distance to the nearest obstacle or
    wall (m), 0 when it touches or crosses one (shapely, independent of the planner)."""
    from twosr_drake.geometry import footprint_polygon

    ws = scenario.workspace
    floor = shapely.box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    obstacles = shapely.union_all(list(scenario.obstacle_polygons()))
    shapely.prepare(obstacles)
    footprints = np.array(
        [footprint_polygon(q, scenario.params.robot) for q in np.asarray(configurations, float)],
        dtype=object,
    )
    inside = shapely.contains(floor, footprints) & ~shapely.intersects(obstacles, footprints)
    distance = np.minimum(
        shapely.distance(obstacles, footprints), shapely.distance(floor.exterior, footprints)
    )
    return np.where(inside, distance, 0.0)


def worst_sample(log, plan, clearances: np.ndarray, scenario) -> dict:
    """Where the run came closest (the sample of least ``clearances``) and why: its time, the
    waypoint the controller was heading for (``reference_configuration``) and the plan's
    clearance of the move into it (``ExecutionPlan.waypoint_clearances_m``), whether the robot
    was driving there (a commanded speed above ``control.position_tolerance_m`` per second),
    at rest, or reshaping (a segment not rigid), and its errors against the plan's nearest
    configuration on the straight move into that waypoint (position, heading, each segment's
    curvature) with that planned configuration's own clearance (footprint_clearances)."""
    from twosr_drake.geometry import interpolate_configurations, wrap_angle

    params = scenario.params
    k = int(np.argmin(clearances))
    q = np.asarray(log.configuration, float)[k]
    waypoints = np.asarray(plan.execution.waypoints, float)
    # The first sample is logged before the trajectory source's first output (zeros).
    reference = np.asarray(log.reference_configuration, float)[max(k, 1)]
    w = int(np.argmin(np.linalg.norm(waypoints - reference, axis=1)))
    move = interpolate_configurations(
        waypoints[max(w - 1, 0) : w + 1], params.robot, params.planning.execution.check_step_m
    )
    near = move[int(np.argmin(np.linalg.norm(move[:, :2] - q[:2], axis=1)))]
    command = np.asarray(log.velocity_command, float)[k]
    if np.any(np.asarray(log.stiffness, float)[k] > 0.5):  # 0 rigid, 1 flexible
        state = "reshaping"
    elif np.hypot(command[0], command[1]) > params.control.position_tolerance_m:
        state = "moving"
    else:
        state = "rest"
    return dict(
        worst_t_s=float(log.time[k]),
        worst_waypoint=w,
        waypoint_count=len(waypoints),
        worst_state=state,
        worst_position_error_m=float(np.linalg.norm(q[:2] - near[:2])),
        worst_heading_error_rad=float(wrap_angle(q[2] - near[2])),
        worst_curvature_error_per_m=[float(e) for e in q[3:5] - near[3:5]],
        worst_configuration=[float(v) for v in q],
        planned_configuration=[float(v) for v in near],
        planned_clearance_m=float(footprint_clearances(near[None], scenario)[0]),
        plan_move_clearance_m=float(plan.execution.waypoint_clearances_m[w]),
    )


def failure_class(row: dict, min_clearance_m: float) -> str:
    """ "ok", or why a case failed: unplanned, not reached (its termination), touched, close."""
    if not row["planned"]:
        return "unplanned"
    if row["min_clearance_m"] <= 0.0:
        return "touched"
    if not row["reached"]:
        return f"not reached ({row['termination']})"
    if row["min_clearance_m"] < min_clearance_m:
        return "under clearance"
    return "ok"


def run_case(kind: str, seed: int, twins, min_clearance_m: float) -> list[dict]:
    """Plan one tight field and drive it on each twin; one row per twin."""
    from twosr_drake.diagrams.simulation import simulate
    from twosr_drake.noise import NoiseParams
    from twosr_drake.planning import fields
    from twosr_drake.planning.errors import PlanningError
    from twosr_drake.run_plan import plan_scenario

    scenario = fields.tight_field(seed, kind)
    clock = time.process_time()
    try:
        plan, error = plan_scenario(scenario), ""
    except PlanningError as failure:
        plan, error = None, str(failure)
    plan_cpu_s = time.process_time() - clock
    rows = []
    for twin in twins:
        row = dict(
            case=scenario.name,
            kind=kind,
            seed=seed,
            twin=twin,
            planned=plan is not None,
            plan_cpu_s=plan_cpu_s,
            planning_error=error[:400],
            reshapes=None if plan is None else plan.execution.reshape_count,
            expected_s=None if plan is None else plan.expected_duration_s,
            plan_min_clearance_m=None if plan is None else plan.min_clearance_m,
            margin_m=None if plan is None else plan.margin_m,
            envelope_fraction=None if plan is None else plan.execution.envelope_fraction,
            termination="",
            reached=False,
            min_clearance_m=0.0,
            transitions=None,
            simulated_s=None,
            drive_cpu_s=None,
        )
        if plan is not None and twin != "plan":
            run = (
                scenario
                if twin == "nominal"
                else dc.replace(scenario, noise=NoiseParams(preset="measured"))
            )
            clock = time.process_time()
            log = simulate(run, plan=plan)
            drive_cpu_s = time.process_time() - clock
            clearances = logged_clearances(log, run)
            row.update(
                drive_cpu_s=drive_cpu_s,
                termination=log.termination,
                reached=log.termination == "goal_reached",
                min_clearance_m=float(clearances.min()),
                transitions=int(log.stiffness_transitions().sum()),
                simulated_s=float(log.time[-1]),
                **worst_sample(log, plan, clearances, run),
            )
        row["result"] = (
            ("ok" if plan is not None else "unplanned")
            if twin == "plan"
            else failure_class(row, min_clearance_m)
        )
        row["success"] = row["result"] == "ok"
        rows.append(row)
    return rows


def print_row(row: dict) -> None:
    reshapes = "-" if row["reshapes"] is None else row["reshapes"]
    print(
        f"{row['case']:<22} {row['twin']:<8} planned={'yes' if row['planned'] else 'no ':<3} "
        f"reached={'yes' if row['reached'] else 'no ':<3} "
        f"min_clear={row['min_clearance_m'] * 1e3:6.2f} mm  plan_cpu={row['plan_cpu_s']:6.2f} s  "
        f"reshapes={reshapes}  {row['result']}"
        + (f"  [{row['planning_error'][:160]}]" if row["planning_error"] else ""),
        flush=True,
    )
    if row["planned"]:
        print(
            f"{'':<31} plan keeps {row['plan_min_clearance_m'] * 1e3:.2f} mm, margin "
            f"{row['margin_m'] * 1e3:.2f} mm at envelope share {row['envelope_fraction']:g}",
            flush=True,
        )
    if row["termination"]:
        e = row["worst_curvature_error_per_m"]
        print(
            f"{'':<31} closest at {row['worst_t_s']:.1f} s, {row['worst_state']}, toward "
            f"waypoint {row['worst_waypoint']} of {row['waypoint_count'] - 1} (its move keeps "
            f"{row['plan_move_clearance_m'] * 1e3:.2f} mm, the plan there "
            f"{row['planned_clearance_m'] * 1e3:.2f} mm); off by "
            f"{row['worst_position_error_m'] * 1e3:.1f} mm, "
            f"{row['worst_heading_error_rad']:+.3f} rad, ({e[0]:+.2f}, {e[1]:+.2f}) 1/m",
            flush=True,
        )


def summarize(rows: list[dict], min_clearance_m: float) -> list[str]:
    from twosr_drake.diagrams.sweep_report import wilson_interval

    lines = []
    for twin in sorted({r["twin"] for r in rows}, key=["plan", "nominal", "noisy"].index):
        mine = [r for r in rows if r["twin"] == twin]
        wins = sum(r["success"] for r in mine)
        low, high = wilson_interval(wins, len(mine))
        classes: dict = {}
        for r in mine:
            classes[r["result"]] = classes.get(r["result"], 0) + 1
        driven = [r for r in mine if r["termination"]]
        touched = sum(r["min_clearance_m"] <= 0.0 for r in driven)
        clear = [r["min_clearance_m"] for r in driven]
        cpu = [r["plan_cpu_s"] for r in mine if r["planned"]]
        lines.append(
            f"{twin}: {wins}/{len(mine)} succeed ({100.0 * wins / len(mine):.1f} %, "
            f"Wilson 95 % {100 * low:.1f}-{100 * high:.1f} %); touched {touched}; "
            f"min clearance of the driven runs: "
            + (
                f"min {min(clear) * 1e3:.2f} mm, median {np.median(clear) * 1e3:.2f} mm"
                if clear
                else "none"
            )
            + (f"; plan CPU median {np.median(cpu):.2f} s, max {max(cpu):.2f} s" if cpu else "")
        )
        lines.append("  classes: " + ", ".join(f"{k} {v}" for k, v in sorted(classes.items())))
        for kind in sorted({r["kind"] for r in mine}):
            kr = [r for r in mine if r["kind"] == kind]
            lines.append(f"  {kind}: {sum(r['success'] for r in kr)}/{len(kr)}")
    lines.append(
        f"(success: planned, goal_reached, >= {min_clearance_m * 1e3:.1f} mm at every "
        "logged sample)"
    )
    return lines


def main(argv=None) -> None:
    from twosr_drake.planning import fields

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", choices=["test", "tuning"], default="tuning")
    parser.add_argument("--count", type=int, default=4, help="seeds per kind")
    parser.add_argument("--first", type=int, default=0, help="skip this many seeds of the set")
    parser.add_argument(
        "--kinds", nargs="+", choices=fields.TIGHT_KINDS, default=list(fields.TIGHT_KINDS)
    )
    parser.add_argument(
        "--twins", nargs="+", choices=["nominal", "noisy"], default=["nominal", "noisy"]
    )
    parser.add_argument(
        "--plan-only",
        action="store_true",
        help="plan each case and print the plan row only (no closed loop): to tune the planner",
    )
    parser.add_argument("--min-clearance-m", type=float, default=MIN_CLEARANCE_M)
    parser.add_argument("--out", type=Path, default=None, help="JSON lines, one per case and twin")
    parser.add_argument("--summarize", type=Path, default=None, metavar="JSONL")
    args = parser.parse_args(argv)
    if args.summarize is not None:
        rows = [
            json.loads(line) for line in args.summarize.read_text().splitlines() if line.strip()
        ]
        print("\n".join(summarize(rows, args.min_clearance_m)))
        return
    seeds = fields.TEST_SEEDS if args.seeds == "test" else fields.TUNING_SEEDS
    seeds = list(seeds[args.first : args.first + args.count])
    print(
        f"# tight fields, {args.seeds} seeds {seeds[0]}..{seeds[-1]}, kinds {args.kinds}, twins "
        f"{args.twins}; load {' '.join(f'{v:.2f}' for v in os.getloadavg())}",
        flush=True,
    )
    out = open(args.out, "w") if args.out is not None else None
    rows = []
    for seed in seeds:
        for kind in args.kinds:
            twins = ["plan"] if args.plan_only else args.twins
            for row in run_case(kind, seed, twins, args.min_clearance_m):
                rows.append(row)
                print_row(row)
                if out is not None:
                    out.write(json.dumps(row) + "\n")
                    out.flush()
    if out is not None:
        out.close()
    print("\n".join(summarize(rows, args.min_clearance_m)))
    print(f"# load at the end {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    main()
