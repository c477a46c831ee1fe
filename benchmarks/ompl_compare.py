"""VMMP against the generic alternative: OMPL's RRTConnect directly in q = [x, y, theta, k1, k2].

Both planners use the same collision check: the robot footprint of twosr_drake.geometry
(both LU squares, the four wheels and the buffered bridge) against the un-inflated obstacles and the workspace
walls. RRTConnect samples the box x, y in the workspace, theta in [-pi, pi], |kappa_j| within
the cable chain's limit, and checks motions at a resolution of ``--resolution-m`` along the
largest extent of that box (the curvature axes dominate it). Scenes: the heart scenarios and
random arenas of 20 and 60 boxes of 0.16 x 0.10 m (10 % of the floor covered).

Reported per scene: success rate, planning time (median over the successful runs), and the
minimum clearance of the result (m; the footprint's distance to obstacles and walls along the
path: RRTConnect's path densely interpolated, VMMP's fitted configurations and the executed
waypoints the trajectory source feeds the controller, VmmpPlan.waypoints).

    python benchmarks/ompl_compare.py [--runs 3] [--time-limit-s 10] [--arenas 2]

OMPL is the optional ``benchmark`` extra (``pip install ompl``).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from twosr_drake.geometry import robot_geometry
from twosr_drake.params import Params
from twosr_drake.planning import pipeline
from twosr_drake.planning.errors import PlanningError
from twosr_drake.scenario import Goal, Obstacle, Scenario, Workspace, load_scenario

REPO = Path(__file__).resolve().parents[1]
BOX_SIZE_M = (0.16, 0.10)
COVERAGE = 0.10


class Footprint:
    """The footprint collision check and clearance shared by both planners."""

    def __init__(self, scenario: Scenario, params: Params):
        ws = scenario.workspace
        self._params = params
        self._obstacles = pipeline.scenario_obstacles(scenario)
        self._tree = shapely.STRtree(self._obstacles) if self._obstacles else None
        self._floor = box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
        self._walls = self._floor.exterior
        self._everything = unary_union([*self._obstacles, self._walls])

    def parts(self, q) -> list:
        g = robot_geometry(np.asarray(q, dtype=float), self._params.robot)
        return g.footprint_parts()

    def is_free(self, q) -> bool:
        """No footprint part touches an obstacle and all stay on the floor (the union's test)."""
        parts = self.parts(q)
        if not all(self._floor.contains(p) for p in parts):
            return False
        return self._tree is None or len(self._tree.query(parts, predicate="intersects")[0]) == 0

    def clearance(self, q) -> float:
        """Distance of the footprint to the nearest obstacle or wall (m), 0 when touching."""
        if not self.is_free(q):
            return 0.0
        return float(min(p.distance(self._everything) for p in self.parts(q)))


def random_arena(count: int, seed: int, params: Params) -> Scenario:
    """count boxes at random poses in a square arena; start at the bottom, goal at the top."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(count * BOX_SIZE_M[0] * BOX_SIZE_M[1] / COVERAGE)
    half = side / 2
    start = [0.0, -half + 0.25, math.pi / 2, 0.0, 0.0]
    goal = [0.0, half - 0.25, math.pi / 2, 0.0, 0.0]
    keep_out = unary_union([robot_geometry(np.array(q), params.robot).footprint().buffer(0.15)
                            for q in (start, goal)])
    boxes: list[Polygon] = []
    while len(boxes) < count:
        c = rng.uniform(-half + 0.1, half - 0.1, 2)
        a = rng.uniform(0, math.pi)
        w, h = BOX_SIZE_M
        corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
        r = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        poly = Polygon(corners @ r.T + c)
        if poly.intersects(keep_out) or any(poly.distance(b) < 0.01 for b in boxes):
            continue
        boxes.append(poly)
    return Scenario(name=f"random_{count}_{seed}",
                    workspace=Workspace(x_min=-half, x_max=half, y_min=-half, y_max=half),
                    obstacles=[Obstacle(vertices=np.asarray(b.exterior.coords)[:-1].tolist())
                               for b in boxes],
                    initial_configuration=start, goal=Goal(configuration=goal), params=params)


def plan_rrt_connect(scenario: Scenario, params: Params, time_limit_s: float,
                     resolution_m: float):
    """RRTConnect in q; returns (solved, planning time s, dense path (m, 5) or None)."""
    from ompl import base as ob
    from ompl import geometric as og

    check = Footprint(scenario, params)
    ws, k_max = scenario.workspace, params.robot.curvature_limit_per_m
    space = ob.RealVectorStateSpace(5)
    bounds = ob.RealVectorBounds(5)
    for i, (lo, hi) in enumerate([(ws.x_min, ws.x_max), (ws.y_min, ws.y_max),
                                  (-math.pi, math.pi), (-k_max, k_max), (-k_max, k_max)]):
        bounds.setLow(i, lo)
        bounds.setHigh(i, hi)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: check.is_free([s[i] for i in range(5)]))
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(resolution_m / info.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for i in range(5):
        start[i] = scenario.initial_configuration[i]
        goal[i] = scenario.goal.configuration[i]
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(og.RRTConnect(info))
    clock = time.perf_counter()
    solved = setup.solve(time_limit_s)
    elapsed = time.perf_counter() - clock
    if not (solved and setup.haveExactSolutionPath()):
        return False, elapsed, None
    path = setup.getSolutionPath()
    path.interpolate()  # states at the validity-checking resolution
    states = np.array([[path.getState(j)[i] for i in range(5)] for j in range(path.getStateCount())])
    return True, elapsed, states


def plan_with_vmmp(scenario: Scenario, params: Params):
    """plan_vmmp; returns (solved, time s, fitted configurations, executed waypoints)."""
    clock = time.perf_counter()
    try:
        plan = pipeline.plan_vmmp(scenario, params)
    except PlanningError as error:
        return False, time.perf_counter() - clock, None, None, str(error)
    elapsed = time.perf_counter() - clock
    return True, elapsed, plan.configurations, plan.waypoints, ""


def min_clearance(check: Footprint, configurations) -> float:
    return min(check.clearance(q) for q in configurations)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="RRTConnect runs per scene (seeds)")
    parser.add_argument("--time-limit-s", type=float, default=10.0)
    parser.add_argument("--resolution-m", type=float, default=0.01,
                        help="motion-check step along the largest extent of the q box")
    parser.add_argument("--arenas", type=int, default=2, help="random arenas per size")
    parser.add_argument("--seed", type=int, default=1, help="OMPL's random seed")
    args = parser.parse_args(argv)
    try:
        from ompl import util as ou
    except ImportError:
        raise SystemExit("OMPL is not installed: pip install ompl (the 'benchmark' extra)")
    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    ou.RNG.setSeed(args.seed)  # once: OMPL seeds only before its first sample

    scenes = [load_scenario(REPO / "scenarios" / f"heart_{i}.yaml") for i in range(1, 5)]
    for count in (20, 60):
        scenes += [random_arena(count, seed, Params()) for seed in range(args.arenas)]
    print(f"RRTConnect: {args.runs} runs per scene, {args.time_limit_s:g} s limit, motion check "
          f"step {args.resolution_m:g} in q units")
    header = (f"{'scene':<14} {'obstacles':>9} | {'VMMP ok':>7} {'time s':>7} {'clear fit':>9} "
              f"{'clear wp':>8} | {'RRTC ok':>7} {'time s':>7} {'clear':>7}")
    print(header)
    print("-" * len(header))
    for scene in scenes:
        params = scene.params
        check = Footprint(scene, params)
        ok, t_vmmp, fitted, waypoints, why = plan_with_vmmp(scene, params)
        vmmp = (f"{'yes':>7} {t_vmmp:7.3f} {min_clearance(check, fitted):9.4f} "
                f"{min_clearance(check, waypoints):8.4f}") if ok else f"{'no':>7} {t_vmmp:7.3f} {'-':>9} {'-':>8}"
        results = [plan_rrt_connect(scene, params, args.time_limit_s, args.resolution_m)
                   for _ in range(args.runs)]
        solved = [r for r in results if r[0]]
        if solved:
            rrt = (f"{len(solved)}/{args.runs:<5} {np.median([r[1] for r in solved]):7.3f} "
                   f"{min(min_clearance(check, r[2]) for r in solved):7.4f}")
        else:
            rrt = f"{0}/{args.runs:<5} {'-':>7} {'-':>7}"
        print(f"{scene.name:<14} {len(pipeline.scenario_obstacles(scene)):>9} | {vmmp} | {rrt}")
        if not ok:
            print(f"    VMMP: {why}")


if __name__ == "__main__":
    main()
