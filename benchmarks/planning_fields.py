"""Planner success and time over generated fields, side by side with OMPL RRTConnect in q.

Cases (twosr_drake.planning.fields, seeds from ``--seeds test`` (TEST_SEEDS, the recorded
figures) or ``--seeds tuning`` (TUNING_SEEDS, for tuning parameters)):

- ``real``: 40 fields of the real kind x 2 start headings (fields.START_HEADINGS_RAD);
- ``arenas``: random box arenas of 20, 60 and 100 boxes x 20 seeds (fields.box_arena);
- ``big``: 1000-box arenas x 5 seeds, planning time (OMPL is not run on them).

Per case:

- **VMMP** (``plan_vmmp``): whole-plan wall time; success = a plan is returned *and* its
  waypoints are collision-free by an independent dense check: consecutive waypoints
  interpolated in q (heading wrapped) so that no point of the body moves more than
  ``--check-step-m`` between checks, each footprint ``geometry.footprint_polygon`` (wheels
  included) tested with shapely against the un-inflated obstacles and the walls; clearance =
  the smallest distance over those footprints; ``expected_duration_s`` when the plan has it.
- **OMPL RRTConnect in q** = [x, y, theta, k1, k2] (ompl's Python bindings), the same
  wheel-inclusive footprint check as validity checker, motions checked every
  ``--resolution-m`` of body travel (the q axes scaled by geometry.body_travel_scales), ``--ompl-time-s``
  limit (60 s): solved, time, clearance of its
  densely interpolated path. A case is **feasible** when RRTConnect solves it within the
  limit; success rates are reported over the feasible cases. The RRTConnect verdicts are
  cached in ``benchmarks/feasibility_cache.json`` keyed by a hash of the scenario, the robot
  and the OMPL settings, so a rerun only plans VMMP (``--rerun-ompl`` recomputes them).

    .venv/bin/python benchmarks/planning_fields.py                       # everything, test seeds
    .venv/bin/python benchmarks/planning_fields.py --suite real --count 5   # a quick subset
    .venv/bin/python benchmarks/planning_fields.py --seeds tuning --suite real arenas
    .venv/bin/python benchmarks/planning_fields.py --suite arenas --boxes 20 --no-ompl

Results per case are also written as JSON lines to ``--out`` (default
``out/planning_fields.jsonl``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import box

from twosr_drake.geometry import body_travel_scales, footprint_polygon, interpolate_configurations
from twosr_drake.planning import fields, pipeline
from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.execution import footprint_parts
from twosr_drake.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]
CACHE = REPO / "benchmarks" / "feasibility_cache.json"


class FootprintCheck:
    """The wheel-inclusive footprint against a scenario's obstacles and walls (shapely).

    ``is_free`` (OMPL's validity checker) tests the footprint's parts: the LU squares and
    wheel rectangles as polygons (``intersects``) and the bridge as its centreline within half
    the bridge width (``dwithin``, round ends: a hair more conservative than the flat-ended
    bridge), against an STRtree of the obstacles, and every part's vertices against the walls;
    the parts come from planning.execution.footprint_parts (the vectorised robot_geometry).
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
        return bool(points[..., 0].min() - margin >= x0 and points[..., 0].max() + margin <= x1
                    and points[..., 1].min() - margin >= y0 and points[..., 1].max() + margin <= y1)

    def is_free(self, q) -> bool:
        corners, centreline = footprint_parts(np.asarray(q, dtype=float), self.robot)
        corners, centreline = corners[0], centreline[0]
        if not (self._inside(corners, 0.0) and self._inside(centreline, self.half_width)):
            return False
        if self.tree is None:
            return True
        if len(self.tree.query(shapely.polygons(corners), predicate="intersects")[0]):
            return False
        return len(self.tree.query(shapely.linestrings(centreline), predicate="dwithin",
                                   distance=self.half_width)) == 0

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
    clock = time.perf_counter()
    try:
        plan = pipeline.plan_vmmp(scenario)
    except PlanningError as error:
        return {"vmmp_planned": False, "vmmp_time_s": time.perf_counter() - clock,
                "vmmp_ok": False, "vmmp_error": str(error)[:300]}
    elapsed = time.perf_counter() - clock
    dense = interpolate_configurations(plan.waypoints, scenario.params.robot, step_m)
    clearance = path_clearance(check, dense)
    goal = np.asarray(scenario.goal.configuration, dtype=float)
    ends_on_goal = bool(np.allclose(plan.waypoints[-1], goal, atol=1e-6))
    expected = getattr(plan, "expected_duration_s", None)
    return {"vmmp_planned": True, "vmmp_time_s": elapsed, "vmmp_ok": clearance > 0 and ends_on_goal,
            "vmmp_clearance_m": clearance, "vmmp_ends_on_goal": ends_on_goal,
            "vmmp_waypoints": len(plan.waypoints),
            "vmmp_expected_duration_s": None if expected is None else float(expected)}


def run_rrt_connect(scenario: Scenario, time_limit_s: float, resolution_m: float, seed: int) -> dict:
    """OMPL RRTConnect in q with FootprintCheck.is_free; solved, time, clearance.

    The state space is q with each axis scaled by geometry.body_travel_scales (so distances are metres of body
    travel: theta and the curvatures would otherwise dominate the metric); motions are
    checked every resolution_m of that distance.
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    check = FootprintCheck(scenario)
    ws, k_max = scenario.workspace, scenario.params.robot.curvature_limit_per_m
    scales = body_travel_scales(scenario.params.robot)
    space = ob.RealVectorStateSpace(5)
    bounds = ob.RealVectorBounds(5)
    for i, (lo, hi) in enumerate([(ws.x_min, ws.x_max), (ws.y_min, ws.y_max),
                                  (-math.pi, math.pi), (-k_max, k_max), (-k_max, k_max)]):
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
    clock = time.perf_counter()
    solved = setup.solve(time_limit_s)
    elapsed = time.perf_counter() - clock
    if not (solved and setup.haveExactSolutionPath()):
        return {"ompl_solved": False, "ompl_time_s": elapsed}
    path = setup.getSolutionPath()
    path.interpolate()
    states = np.array([q_of(path.getState(j)) for j in range(path.getStateCount())])
    return {"ompl_solved": True, "ompl_time_s": elapsed,
            "ompl_clearance_m": path_clearance(check, states)}


def case_key(scenario: Scenario, time_limit_s: float, resolution: float, seed: int) -> str:
    text = fields.scenario_yaml(scenario) + repr(scenario.params.robot) + \
        f"|RRTConnect|{time_limit_s}|{resolution}|{seed}"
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
    """(suite, scenario) pairs in a fixed order."""
    if "real" in suites:
        for seed in seeds[:count_real]:
            for heading in fields.START_HEADINGS_RAD:
                yield "real", fields.real_field(seed, heading)
    if "arenas" in suites:
        for n in boxes:
            for seed in seeds[:count_arenas]:
                yield f"arenas_{n}", fields.box_arena(n, seed)
    if "big" in suites:
        for seed in seeds[:count_big]:
            yield "big_1000", fields.box_arena(1000, seed)


def percentile(values, p):
    return float(np.percentile(values, p)) if len(values) else float("nan")


def summarize(rows) -> str:
    lines = ["", f"{'suite':<11} {'cases':>5} {'feasible':>8} | {'VMMP ok':>9} {'ok %':>6} "
             f"{'median s':>8} {'p95 s':>7} {'max s':>7} {'clr mm':>7} | {'RRTC ok':>8} "
             f"{'median s':>8} {'p95 s':>7} {'clr mm':>7}"]
    for suite in dict.fromkeys(r["suite"] for r in rows):
        group = [r for r in rows if r["suite"] == suite]
        has_ompl = any("ompl_solved" in r for r in group)
        feasible = [r for r in group if r.get("ompl_solved")] if has_ompl else group
        ok = [r for r in feasible if r["vmmp_ok"]]
        times = [r["vmmp_time_s"] for r in group]
        clear = [r["vmmp_clearance_m"] * 1e3 for r in ok]
        ompl_t = [r["ompl_time_s"] for r in feasible if r.get("ompl_solved")]
        ompl_c = [r["ompl_clearance_m"] * 1e3 for r in feasible if r.get("ompl_solved")]
        rate = 100.0 * len(ok) / len(feasible) if feasible else float("nan")
        lines.append(
            f"{suite:<11} {len(group):5d} {len(feasible) if has_ompl else '-':>8} | "
            f"{len(ok):4d}/{len(feasible):<4d} {rate:6.1f} {np.median(times):8.3f} "
            f"{percentile(times, 95):7.3f} {max(times):7.3f} "
            f"{(np.median(clear) if clear else float('nan')):7.1f} | "
            + (f"{len(ompl_t):3d}/{len(group):<4d} {np.median(ompl_t):8.2f} "
               f"{percentile(ompl_t, 95):7.2f} {np.median(ompl_c):7.1f}" if ompl_t else
               f"{'-':>8} {'-':>8} {'-':>7} {'-':>7}"))
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", nargs="+", default=["real", "arenas", "big"],
                        choices=["real", "arenas", "big"])
    parser.add_argument("--seeds", choices=["test", "tuning"], default="test")
    parser.add_argument("--count", type=int, default=None,
                        help="first N seeds of every suite (default 40 real, 20 arenas, 5 big)")
    parser.add_argument("--boxes", type=int, nargs="+", default=[20, 60, 100])
    parser.add_argument("--ompl-time-s", type=float, default=60.0)
    parser.add_argument("--resolution-m", type=float, default=0.005,
                        help="RRTConnect motion-check step (m of body travel)")
    parser.add_argument("--ompl-seed", type=int, default=1)
    parser.add_argument("--no-ompl", action="store_true", help="VMMP only, no feasibility filter")
    parser.add_argument("--rerun-ompl", action="store_true", help="ignore cached verdicts")
    parser.add_argument("--check-step-m", type=float, default=0.005)
    parser.add_argument("--cache", type=Path, default=CACHE)
    parser.add_argument("--out", type=Path, default=REPO / "out" / "planning_fields.jsonl")
    parser.add_argument("--summarize", type=Path, nargs="+", metavar="JSONL",
                        help="only print the summary of earlier runs' --out files")
    args = parser.parse_args(argv)
    if args.summarize:
        print(summarize([json.loads(line) for path in args.summarize
                         for line in path.read_text().splitlines() if line.strip()]))
        return
    seeds = fields.TEST_SEEDS if args.seeds == "test" else fields.TUNING_SEEDS
    n_real, n_arenas, n_big = (args.count,) * 3 if args.count else (40, 20, 5)
    if not args.no_ompl:
        from ompl import util as ou
        ou.setLogLevel(ou.LogLevel.LOG_ERROR)
        ou.RNG.setSeed(args.ompl_seed)  # once: OMPL takes a seed only before its first sample
    cache = load_cache(args.cache)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    print(f"load average {os.getloadavg()[0]:.1f} at the start")
    print(f"seeds {args.seeds}; RRTConnect {args.ompl_time_s:g} s limit, step {args.resolution_m:g} m")
    with args.out.open("w") as out:
        for suite, scenario in cases(args.suite, seeds, n_real, n_arenas, args.boxes, n_big):
            row = {"suite": suite, "case": scenario.name, **run_vmmp(scenario, args.check_step_m)}
            if not args.no_ompl and suite != "big_1000":
                key = case_key(scenario, args.ompl_time_s, args.resolution_m, args.ompl_seed)
                if args.rerun_ompl or key not in cache:
                    cache[key] = {"case": scenario.name, **run_rrt_connect(
                        scenario, args.ompl_time_s, args.resolution_m, args.ompl_seed)}
                    save_cache(args.cache, {key: cache[key]})
                row.update({k: v for k, v in cache[key].items() if k != "case"})
            rows.append(row)
            out.write(json.dumps(row) + "\n")
            out.flush()
            vm = (f"ok {row['vmmp_time_s']:.2f} s clr {row['vmmp_clearance_m'] * 1e3:.1f} mm"
                  if row["vmmp_ok"] else
                  f"FAIL {row['vmmp_time_s']:.2f} s "
                  + (row.get("vmmp_error") or f"waypoints clr {row.get('vmmp_clearance_m', 0) * 1e3:.1f} mm"))
            om = ("" if "ompl_solved" not in row else
                  f" | RRTC {'ok' if row['ompl_solved'] else 'no'} {row['ompl_time_s']:.1f} s")
            print(f"{suite:<11} {scenario.name:<18} VMMP {vm}{om}", flush=True)
    print(summarize(rows))
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
