"""Planner success and time over generated fields, side by side with OMPL RRTConnect in q.

Cases (twosr_drake.planning.fields, seeds from ``--seeds test`` (TEST_SEEDS, the recorded
figures) or ``--seeds tuning`` (TUNING_SEEDS, for tuning parameters)):

- ``real``: 40 fields of the real kind x 2 start headings (fields.START_HEADINGS_RAD);
- ``arenas``: random box arenas of 20, 60 and 100 boxes x 20 seeds (fields.box_arena);
- ``big``: 1000-box arenas x 5 seeds, planning time (OMPL is not run on them).

Per case, in one worker process (``--jobs`` of them run cases side by side):

- **VMMP** (``plan_vmmp``): whole-plan wall and CPU time (``time.process_time`` of the
  worker); success = a plan is returned *and* its waypoints are collision-free by an
  independent dense check: consecutive waypoints interpolated in q (heading wrapped) so that
  no point of the body moves more than ``--check-step-m`` between checks, each footprint
  ``geometry.footprint_polygon`` (wheels included) tested with shapely against the
  un-inflated obstacles and the walls; clearance = the smallest distance over those
  footprints; ``expected_duration_s`` when the plan has it.
- **OMPL RRTConnect in q** = [x, y, theta, k1, k2] (ompl's Python bindings), the same
  wheel-inclusive footprint check as validity checker, motions checked every
  ``--resolution-m`` of body travel (the q axes scaled by geometry.body_travel_scales),
  seeded per case (``--ompl-seed``), run twice with two roles:
  - the **feasibility verdict**: a case is feasible when RRTConnect solves it within
    ``--ompl-time-s`` (60 s); success rates count the feasible cases. These verdicts are
    cached in ``benchmarks/feasibility_cache.json`` keyed by a hash of the scenario, the
    robot and the OMPL settings (``--rerun-ompl`` recomputes them);
  - the **race**, always in this run, right after VMMP in the same worker: RRTConnect in q
    again with a limit of ``--race-time-s`` (10 s) of CPU time (VMMP is bounded by work, so
    a CPU limit keeps the race fair at any load): solved, wall and CPU time, clearance of
    its densely interpolated path. Success and times side by side come from this run only.
  RRTConnect is not run on the 1000-box arenas (VMMP's time there is the figure).

    nice -n 10 .venv/bin/python benchmarks/planning_fields.py      # everything, test seeds (~10 min)
    .venv/bin/python benchmarks/planning_fields.py --suite real --count 5   # a quick subset
    .venv/bin/python benchmarks/planning_fields.py --seeds tuning --suite real arenas
    .venv/bin/python benchmarks/planning_fields.py --suite arenas --boxes 20 --no-ompl

Results per case are also written as JSON lines to ``--out`` (default
``out/planning_fields.jsonl``).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import hashlib
import json
import math
import multiprocessing
import os
import time
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import box

from twosr_drake.geometry import (
    body_travel_scales,
    footprint_corners,
    footprint_polygon,
    interpolate_configurations,
)
from twosr_drake.planning import fields, pipeline
from twosr_drake.planning.errors import PlanningError
from twosr_drake.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]
CACHE = REPO / "benchmarks" / "feasibility_cache.json"


class FootprintCheck:
    """The wheel-inclusive footprint against a scenario's obstacles and walls (shapely).

    ``is_free`` (OMPL's validity checker) tests the footprint's parts: the LU squares and
    wheel rectangles as polygons (``intersects``) and the bridge as its centreline within half
    the bridge width (``dwithin``, round ends: a hair more conservative than the flat-ended
    bridge), against an STRtree of the obstacles, and every part's vertices against the walls;
    the parts come from geometry.footprint_corners (the footprint's one definition).
    ``clearance`` measures the one-polygon geometry.footprint_polygon.
    """

    def __init__(self, scenario: Scenario):
        ws = scenario.workspace
        self.robot = scenario.params.robot
        self.half_width = self.robot.bridge_width_m / 2
        self.bounds = (ws.x_min, ws.y_min, ws.x_max, ws.y_max)
        self.obstacles = pipeline.scenario_obstacles(scenario)
        self.tree = shapely.STRtree(self.obstacles) if self.obstacles else None
        self.floor = box(*self.bounds)
        self.walls = self.floor.exterior

    def _inside(self, points, margin: float) -> bool:
        x0, y0, x1, y1 = self.bounds
        return bool(
            points[..., 0].min() - margin >= x0
            and points[..., 0].max() + margin <= x1
            and points[..., 1].min() - margin >= y0
            and points[..., 1].max() + margin <= y1
        )

    def is_free(self, q) -> bool:
        corners, centreline = footprint_corners(np.asarray(q, dtype=float), self.robot)
        corners, centreline = corners[0], centreline[0]
        if not (self._inside(corners, 0.0) and self._inside(centreline, self.half_width)):
            return False
        if self.tree is None:
            return True
        if len(self.tree.query(shapely.polygons(corners), predicate="intersects")[0]):
            return False
        return (
            len(
                self.tree.query(
                    shapely.linestrings(centreline), predicate="dwithin", distance=self.half_width
                )
            )
            == 0
        )

    def clearance(self, q) -> float:
        """Distance of footprint_polygon(q) to the nearest obstacle or wall (m), 0 touching."""
        fp = footprint_polygon(np.asarray(q, dtype=float), self.robot)
        if not self.floor.contains(fp):
            return 0.0
        d = fp.distance(self.walls)
        if self.tree is not None:
            near = self.tree.query_nearest(fp, return_distance=True)[1]
            d = min(d, float(near.min()))
        return float(d)


def path_clearance(check: FootprintCheck, configurations) -> float:
    return min(check.clearance(q) for q in configurations)


def run_vmmp(scenario: Scenario, step_m: float) -> dict:
    check = FootprintCheck(scenario)
    clock, cpu = time.perf_counter(), time.process_time()
    try:
        plan = pipeline.plan_vmmp(scenario)
    except PlanningError as error:
        return {
            "vmmp_planned": False,
            "vmmp_time_s": time.perf_counter() - clock,
            "vmmp_cpu_s": time.process_time() - cpu,
            "vmmp_ok": False,
            "vmmp_error": str(error)[:300],
        }
    elapsed, elapsed_cpu = time.perf_counter() - clock, time.process_time() - cpu
    dense = interpolate_configurations(plan.waypoints, scenario.params.robot, step_m)
    clearance = path_clearance(check, dense)
    goal = np.asarray(scenario.goal.configuration, dtype=float)
    ends_on_goal = bool(np.allclose(plan.waypoints[-1], goal, atol=1e-6))
    return {
        "vmmp_planned": True,
        "vmmp_time_s": elapsed,
        "vmmp_cpu_s": elapsed_cpu,
        "vmmp_ok": clearance > 0 and ends_on_goal,
        "vmmp_clearance_m": clearance,
        "vmmp_ends_on_goal": ends_on_goal,
        "vmmp_waypoints": len(plan.waypoints),
        "vmmp_reshapes": plan.execution.reshape_count,
        "vmmp_ompl_iterations": plan.execution.ompl_iterations,
        "vmmp_timings_s": {k: round(v, 4) for k, v in plan.timings_s.items()},
        "vmmp_expected_duration_s": float(plan.expected_duration_s),
        "vmmp_margin_m": float(plan.margin_m),
        "vmmp_plan_min_clearance_m": float(plan.min_clearance_m),
        "vmmp_envelope_fraction": float(plan.execution.envelope_fraction),
    }


def run_rrt_connect(
    scenario: Scenario, time_limit_s: float, resolution_m: float, seed: int, cpu_limit: bool = False
) -> dict:
    """OMPL RRTConnect in q with FootprintCheck.is_free; solved, wall and CPU time, clearance.

    The state space is q with each axis scaled by geometry.body_travel_scales (so distances are metres of body
    travel: theta and the curvatures would otherwise dominate the metric); motions are
    checked every resolution_m of that distance. OMPL's seed generator is reset to ``seed``
    first, so a case gets the same search whatever ran before it in the process. The limit is
    wall time, or with ``cpu_limit`` the process's CPU time.
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)  # it logs an error when the seed is set after the first draw
    ou.RNG.setSeed(seed)
    check = FootprintCheck(scenario)
    ws, k_max = scenario.workspace, scenario.params.robot.curvature_limit_per_m
    scales = body_travel_scales(scenario.params.robot)
    space = ob.RealVectorStateSpace(5)
    bounds = ob.RealVectorBounds(5)
    for i, (lo, hi) in enumerate(
        [
            (ws.x_min, ws.x_max),
            (ws.y_min, ws.y_max),
            (-math.pi, math.pi),
            (-k_max, k_max),
            (-k_max, k_max),
        ]
    ):
        bounds.setLow(i, lo * scales[i])
        bounds.setHigh(i, hi * scales[i])
    space.setBounds(bounds)

    def q_of(state):
        return np.array([state[i] for i in range(5)]) / scales

    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: check.is_free(q_of(s)))
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(resolution_m / info.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for i in range(5):
        start[i] = scenario.initial_configuration[i] * scales[i]
        goal[i] = scenario.goal.configuration[i] * scales[i]
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(og.RRTConnect(info))
    clock, cpu = time.perf_counter(), time.process_time()
    if cpu_limit:
        # A limit on this process's CPU time, asked once per iteration: on a loaded machine a
        # wall-clock limit would give RRTConnect less work than the same limit on a quiet one.
        solved = setup.solve(
            ob.PlannerTerminationCondition(lambda: time.process_time() - cpu > time_limit_s)
        )
    else:
        solved = setup.solve(time_limit_s)
    elapsed, elapsed_cpu = time.perf_counter() - clock, time.process_time() - cpu
    if not (solved and setup.haveExactSolutionPath()):
        return {"ompl_solved": False, "ompl_time_s": elapsed, "ompl_cpu_s": elapsed_cpu}
    path = setup.getSolutionPath()
    path.interpolate()
    states = np.array([q_of(path.getState(j)) for j in range(path.getStateCount())])
    return {
        "ompl_solved": True,
        "ompl_time_s": elapsed,
        "ompl_cpu_s": elapsed_cpu,
        "ompl_clearance_m": path_clearance(check, states),
    }


def case_key(scenario: Scenario, time_limit_s: float, resolution: float, seed: int) -> str:
    text = (
        fields.scenario_yaml(scenario)
        + repr(scenario.params.robot)
        + f"|RRTConnect|{time_limit_s}|{resolution}|{seed}"
    )
    return hashlib.sha1(text.encode()).hexdigest()


def load_cache(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def save_cache(path: Path, entries: dict) -> None:
    """Merge entries into the cache file (re-read first, so concurrent runs keep each other's
    verdicts) and replace it atomically."""
    merged = {**load_cache(path), **entries}
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(merged, indent=0, sort_keys=True) + "\n")
    os.replace(tmp, path)


def cases(suites, seeds, count_real: int, count_arenas: int, boxes, count_big: int):
    """(suite, generator, args) of every case in a fixed order (scenarios built in the worker)."""
    out = []
    if "real" in suites:
        out += [
            ("real", "real_field", (seed, heading))
            for seed in seeds[:count_real]
            for heading in fields.START_HEADINGS_RAD
        ]
    if "arenas" in suites:
        out += [
            (f"arenas_{n}", "box_arena", (n, seed)) for n in boxes for seed in seeds[:count_arenas]
        ]
    if "big" in suites:
        out += [("big_1000", "box_arena", (1000, seed)) for seed in seeds[:count_big]]
    return out


def run_case(suite: str, generator: str, generator_args, args, cached) -> tuple[dict, dict | None]:
    """One case (in a worker): the row, and a new feasibility verdict to cache (or None)."""
    scenario = getattr(fields, generator)(*generator_args)
    row = {"suite": suite, "case": scenario.name, **run_vmmp(scenario, args.check_step_m)}
    verdict = None
    if not args.no_ompl and suite != "big_1000":
        key = case_key(scenario, args.ompl_time_s, args.resolution_m, args.ompl_seed)
        if cached is None:
            cached = verdict = {
                "key": key,
                "case": scenario.name,
                **run_rrt_connect(scenario, args.ompl_time_s, args.resolution_m, args.ompl_seed),
            }
        row["feasible"] = bool(cached["ompl_solved"])
        row["feasibility_time_s"] = cached["ompl_time_s"]
        race = run_rrt_connect(
            scenario, args.race_time_s, args.resolution_m, args.ompl_seed, cpu_limit=True
        )
        row.update({k.replace("ompl_", "race_"): v for k, v in race.items()})
    return row, verdict


def percentile(values, p):
    return float(np.percentile(values, p)) if len(values) else float("nan")


def _stat(values, f, scale=1.0, fmt="{:.2f}") -> str:
    return fmt.format(f(values) * scale) if len(values) else "-"


def summarize(rows, race_time_s=None) -> str:
    """The table: per suite, VMMP and the RRTConnect race of the same run side by side.

    Rates are over the feasible cases (RRTConnect's cached 60 s verdict) when there are
    verdicts, else over all cases; times are over every case (failures included).
    """
    med, p95, mx = np.median, (lambda v: percentile(v, 95)), max
    head = (
        f"{'suite':<11} {'cases':>5} {'feas.':>5} | {'VMMP ok':>9} {'%':>6} {'wall med':>8} "
        f"{'p95':>6} {'max':>6} {'CPU med':>7} {'p95':>6} {'clr mm':>6} | "
        f"{'RRTC ok':>9} {'%':>6} {'wall med':>8} {'p95':>6} {'CPU med':>7} {'p95':>6} {'clr mm':>6}"
    )
    lines = ["", head, "-" * len(head)]
    for suite in dict.fromkeys(r["suite"] for r in rows):
        group = [r for r in rows if r["suite"] == suite]
        has_verdict = all("feasible" in r for r in group)
        feasible = [r for r in group if r["feasible"]] if has_verdict else group
        ok = [r for r in feasible if r["vmmp_ok"]]
        wall = [r["vmmp_time_s"] for r in group]
        cpu = [r["vmmp_cpu_s"] for r in group]
        clear = [r["vmmp_clearance_m"] for r in ok]
        line = (
            f"{suite:<11} {len(group):5d} {len(feasible) if has_verdict else '-':>5} | "
            f"{len(ok):4d}/{len(feasible):<4d} {100.0 * len(ok) / max(1, len(feasible)):6.1f} "
            f"{_stat(wall, med):>8} {_stat(wall, p95):>6} {_stat(wall, mx):>6} "
            f"{_stat(cpu, med):>7} {_stat(cpu, p95):>6} {_stat(clear, med, 1e3, '{:.1f}'):>6} | "
        )
        raced = [r for r in feasible if "race_solved" in r]
        if raced:
            won = [r for r in raced if r["race_solved"]]
            line += (
                f"{len(won):4d}/{len(raced):<4d} {100.0 * len(won) / len(raced):6.1f} "
                f"{_stat([r['race_time_s'] for r in raced], med):>8} "
                f"{_stat([r['race_time_s'] for r in raced], p95):>6} "
                f"{_stat([r['race_cpu_s'] for r in raced], med):>7} "
                f"{_stat([r['race_cpu_s'] for r in raced], p95):>6} "
                f"{_stat([r['race_clearance_m'] for r in won], med, 1e3, '{:.1f}'):>6}"
            )
        else:
            line += "-"
        lines.append(line)
    lines.append(
        "VMMP ok: plan found, waypoints clear by the independent shapely check, ends on the goal."
        + (
            f" RRTC: RRTConnect in q, same run, {race_time_s:g} s CPU limit (a failure counts"
            " at the limit)."
            if race_time_s
            else ""
        )
    )
    return "\n".join(lines)


def margin_summary(rows) -> str:
    """Per suite: the margin the plans assumed (VmmpPlan.margin_m), the clearance they report
    keeping (VmmpPlan.min_clearance_m, reshape swings included) and the share of the tracking
    envelope their margin took (ExecutionPlan.envelope_fraction), over the planned cases."""
    lines = [
        "",
        "margin assumed / clearance kept by the plans (mm): min / median; plans per "
        "envelope fraction",
    ]
    for suite in dict.fromkeys(r["suite"] for r in rows):
        planned = [r for r in rows if r["suite"] == suite and "vmmp_margin_m" in r]
        if not planned:
            continue
        margin = [r["vmmp_margin_m"] for r in planned]
        kept = [r["vmmp_plan_min_clearance_m"] for r in planned]
        fractions = {}
        for r in planned:
            fractions[r["vmmp_envelope_fraction"]] = (
                fractions.get(r["vmmp_envelope_fraction"], 0) + 1
            )
        lines.append(
            f"{suite:<11} margin {min(margin) * 1e3:.1f} / {np.median(margin) * 1e3:.1f}"
            f"  kept {min(kept) * 1e3:.1f} / {np.median(kept) * 1e3:.1f}  fractions "
            + ", ".join(f"{f:g}: {n}" for f, n in sorted(fractions.items(), reverse=True))
        )
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--suite", nargs="+", default=["real", "arenas", "big"], choices=["real", "arenas", "big"]
    )
    parser.add_argument("--seeds", choices=["test", "tuning"], default="test")
    parser.add_argument(
        "--count",
        type=int,
        default=None,
        help="first N seeds of every suite (default 40 real, 20 arenas, 5 big)",
    )
    parser.add_argument("--boxes", type=int, nargs="+", default=[20, 60, 100])
    parser.add_argument(
        "--ompl-time-s",
        type=float,
        default=60.0,
        help="RRTConnect limit of the (cached) feasibility verdict",
    )
    parser.add_argument(
        "--race-time-s",
        type=float,
        default=10.0,
        help="RRTConnect CPU-time limit of the side-by-side run (always run, never cached)",
    )
    parser.add_argument(
        "--resolution-m",
        type=float,
        default=0.005,
        help="RRTConnect motion-check step (m of body travel)",
    )
    parser.add_argument("--ompl-seed", type=int, default=1)
    parser.add_argument("--no-ompl", action="store_true", help="VMMP only, no feasibility filter")
    parser.add_argument("--rerun-ompl", action="store_true", help="ignore cached verdicts")
    parser.add_argument("--check-step-m", type=float, default=0.005)
    parser.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="worker processes running cases side by side (1 = one at a time)",
    )
    parser.add_argument("--cache", type=Path, default=CACHE)
    parser.add_argument("--out", type=Path, default=REPO / "out" / "planning_fields.jsonl")
    parser.add_argument(
        "--summarize",
        type=Path,
        nargs="+",
        metavar="JSONL",
        help="only print the summary of earlier runs' --out files",
    )
    args = parser.parse_args(argv)
    if args.summarize:
        rows = [
            json.loads(line)
            for path in args.summarize
            for line in path.read_text().splitlines()
            if line.strip()
        ]
        print(summarize(rows))
        print(margin_summary(rows))
        return
    seeds = fields.TEST_SEEDS if args.seeds == "test" else fields.TUNING_SEEDS
    n_real, n_arenas, n_big = (args.count,) * 3 if args.count else (40, 20, 5)
    cache = load_cache(args.cache)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    todo = cases(args.suite, seeds, n_real, n_arenas, args.boxes, n_big)
    print(
        f"load average {os.getloadavg()[0]:.1f} at the start; {len(todo)} cases, {args.jobs} jobs"
    )
    print(
        f"seeds {args.seeds}; feasibility: RRTConnect {args.ompl_time_s:g} s (cached); "
        f"race: RRTConnect {args.race_time_s:g} s; step {args.resolution_m:g} m"
    )

    def cached_verdict(suite, generator, generator_args):
        if args.no_ompl or args.rerun_ompl or suite == "big_1000":
            return None
        scenario = getattr(fields, generator)(*generator_args)
        return cache.get(case_key(scenario, args.ompl_time_s, args.resolution_m, args.ompl_seed))

    clock = time.perf_counter()
    rows = {}
    # The longest cases first, so the workers finish together.
    order = sorted(
        range(len(todo)), key=lambda i: -{"big_1000": 3}.get(todo[i][0], todo[i][0] != "real")
    )
    context = multiprocessing.get_context("spawn")
    with (
        concurrent.futures.ProcessPoolExecutor(max(1, args.jobs), mp_context=context) as pool,
        args.out.open("w") as out,
    ):
        futures = {
            pool.submit(run_case, *todo[i], args, cached_verdict(*todo[i])): i for i in order
        }
        for future in concurrent.futures.as_completed(futures):
            row, verdict = future.result()
            if verdict is not None:
                save_cache(args.cache, {verdict.pop("key"): verdict})
            rows[futures[future]] = row
            out.write(json.dumps(row) + "\n")
            out.flush()
            vm = (
                f"ok {row['vmmp_time_s']:.2f} s ({row['vmmp_cpu_s']:.2f} CPU) "
                f"clr {row['vmmp_clearance_m'] * 1e3:.1f} mm"
                if row["vmmp_ok"]
                else f"FAIL {row['vmmp_time_s']:.2f} s ({row['vmmp_cpu_s']:.2f} CPU) "
                + (
                    row.get("vmmp_error")
                    or f"waypoints clr {row.get('vmmp_clearance_m', 0) * 1e3:.1f} mm"
                )
            )
            om = (
                ""
                if "race_solved" not in row
                else f" | feasible {'yes' if row['feasible'] else 'no'}; RRTC "
                f"{'ok' if row['race_solved'] else 'no'} {row['race_time_s']:.1f} s"
            )
            print(f"{row['suite']:<11} {row['case']:<18} VMMP {vm}{om}", flush=True)
    print(
        summarize([rows[i] for i in range(len(todo))], None if args.no_ompl else args.race_time_s)
    )
    print(margin_summary([rows[i] for i in range(len(todo))]))
    print(
        f"load average {os.getloadavg()[0]:.1f} at the end; {time.perf_counter() - clock:.0f} s in all"
    )


if __name__ == "__main__":
    main()
