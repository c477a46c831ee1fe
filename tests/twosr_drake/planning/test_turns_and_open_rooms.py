"""Sharp turns and open rooms: a 90-degree corridor, an empty room, trimmed Voronoi edges.

Expected values come from the scenes' geometry and from shapely: the waypoints the controller
follows are checked along every move by conftest.check_waypoints (robot footprints against the
obstacles); the guide fit's residuals at the goal are recomputed with geometry.control_points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, box

from twosr_drake.geometry import control_points, robot_geometry
from twosr_drake.params import Params
from twosr_drake.planning import plan_vmmp
from twosr_drake.planning.traversable import clearance_threshold, traversable_subgraph
from twosr_drake.planning.voronoi import build_voronoi_graph, free_space
from twosr_drake.scenario import Goal, Obstacle, Scenario, Workspace

def scenario_of(workspace, obstacles, start, goal) -> Scenario:
    x_min, y_min, x_max, y_max = workspace
    return Scenario(name="test", workspace=Workspace(x_min, x_max, y_min, y_max),
                    obstacles=[Obstacle(vertices=np.asarray(o.exterior.coords)[:-1].tolist())
                               for o in obstacles],
                    initial_configuration=list(start), goal=Goal(configuration=list(goal)))


def assert_plan_is_sound(plan, scenario, check_waypoints):
    """Waypoints clear along every move, curvatures in limits, the guide ending on the goal."""
    robot = scenario.params.robot
    check_waypoints(plan.waypoints, scenario)
    assert np.all(np.abs(plan.waypoints[:, 3:]) <= math.pi / (2 * robot.segment_length_m) + 1e-9)
    order = [0, 1, 2] if plan.front == "head" else [2, 1, 0]
    goal = control_points(np.asarray(scenario.goal.configuration), robot)[order]
    assert np.linalg.norm(control_points(plan.configurations[-1], robot)[order] - goal,
                          axis=1).max() <= 0.002


def test_a_90_degree_corridor_turn_plans_collision_free(check_waypoints):
    # A corridor 0.30 m wide runs east along y = 0, then turns north at x = 0.6 (its centre
    # line has a sharp 90-degree corner); the start lies in the east-going leg, the goal in
    # the north-going one.
    half = 0.15
    workspace = (-0.8, -0.4, 1.0, 1.2)
    corridor = LineString([(-0.8, 0.0), (0.6, 0.0), (0.6, 1.2)]).buffer(half, cap_style="flat",
                                                                          join_style="mitre")
    walls = box(*workspace).difference(corridor)
    obstacles = [g for g in getattr(walls, "geoms", [walls]) if g.area > 1e-6]
    start, goal = [-0.3, 0.0, 0.0, 0.0, 0.0], [0.6, 0.8, math.pi / 2, 0.0, 0.0]
    scenario = scenario_of(workspace, obstacles, start, goal)
    plan = plan_vmmp(scenario)
    assert_plan_is_sound(plan, scenario, check_waypoints)
    # it really goes round the corner: the body frame reaches both legs
    middle = plan.waypoints[:, :2]
    assert middle[:, 0].min() < 0.3 and middle[:, 1].max() > 0.5


def box_arena(count: int, seed: int, coverage: float = 0.10):
    """count boxes of 0.16 x 0.10 m at seeded random poses (benchmarks/ompl_compare.py's arena).

    Returns (workspace, obstacles, start, goal): start at the bottom, goal at the top, both
    straight and pointing up.
    """
    rng = np.random.default_rng(seed)
    half = math.sqrt(count * 0.16 * 0.10 / coverage) / 2
    start = [0.0, -half + 0.25, math.pi / 2, 0.0, 0.0]
    goal = [0.0, half - 0.25, math.pi / 2, 0.0, 0.0]
    keep_out = shapely.union_all([robot_geometry(np.array(q)).footprint().buffer(0.15)
                                  for q in (start, goal)])
    boxes = []
    while len(boxes) < count:
        c, a = rng.uniform(-half + 0.1, half - 0.1, 2), rng.uniform(0, math.pi)
        corners = np.array([[-0.08, -0.05], [0.08, -0.05], [0.08, 0.05], [-0.08, 0.05]])
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        poly = shapely.Polygon(corners @ rot.T + c)
        if poly.intersects(keep_out) or any(poly.distance(b) < 0.01 for b in boxes):
            continue
        boxes.append(poly)
    return (-half, -half, half, half), boxes, start, goal


def test_a_random_arena_with_sharp_junction_turns_plans(check_waypoints):
    # 20 boxes, seed 0 of the OMPL comparison: the Voronoi route turns by up to about 90
    # degrees at open junctions and the goal lies off the graph; the former execution stage
    # found no collision-free waypoint sequence on it.
    workspace, obstacles, start, goal = box_arena(20, 0)
    scenario = scenario_of(workspace, obstacles, start, goal)
    plan = plan_vmmp(scenario)
    assert_plan_is_sound(plan, scenario, check_waypoints)


def test_an_empty_room_plans(check_waypoints):
    # No obstacles: the medial axis of the rectangle is a centre segment plus four diagonals
    # that run into the corners. Judged whole, every diagonal fails Lemma 1 and the centre
    # segment is left isolated; trimmed, the room keeps a connected passage graph.
    workspace = (-0.7, -0.5, 0.7, 0.5)
    scenario = scenario_of(workspace, [], [-0.35, 0.0, 0.0, 0.0, 0.0], [0.3, 0.0, 0.0, 0.0, 0.0])
    plan = plan_vmmp(scenario)
    assert_plan_is_sound(plan, scenario, check_waypoints)


def test_trimmed_edges_keep_exactly_the_part_with_clearance_tau():
    # The rectangle's diagonals: a point at distance t from a junction (+-0.2, 0) towards a
    # corner has clearance 0.5 - t / sqrt(2) - inflation, so exactly the first
    # sqrt(2) (0.5 - inflation - tau) of each diagonal qualifies.
    params = Params()
    tau = clearance_threshold(params)
    inflation = params.planning.obstacle_inflation_m
    workspace = (-0.7, -0.5, 0.7, 0.5)
    space = free_space(workspace, [], params.planning)
    graph = build_voronoi_graph(space, params.planning)
    sub = traversable_subgraph(graph, space, params)
    walls = box(*workspace).exterior
    lengths = []
    for _, _, data in sub.edges(data=True):
        pts = data["points"]
        clear = np.array([walls.distance(Point(p)) for p in pts]) - inflation
        assert clear.min() >= tau - 1e-6, clear.min()
        lengths.append(LineString(pts).length)
    expected = 0.4 + 4 * math.sqrt(2) * (0.5 - inflation - tau)
    assert sum(lengths) == pytest.approx(expected, abs=1e-3)
    # every trimmed end sits where the clearance crosses tau (within 1e-3 m)
    ends = [d["pos"] for n, d in sub.nodes(data=True) if sub.degree(n) == 1]
    assert len(ends) == 4
    for p in ends:
        assert walls.distance(Point(p)) - inflation == pytest.approx(tau, abs=1e-3)


def open_box_arena(count: int, seed: int):
    """The planning benchmark's random arena: 0.16 x 0.10 m boxes at 8 % floor coverage, the
    straight start robot 0.3 m from the lower-left corner and the goal 0.3 m from the
    upper-right one, both heading along the diagonal, no box within 0.1 m of either."""
    from shapely.affinity import rotate, translate

    rng = np.random.default_rng(seed)
    side = math.sqrt(count * 0.16 * 0.10 / 0.08) + 0.6
    start = [0.3, 0.3, math.pi / 4, 0.0, 0.0]
    goal = [side - 0.3, side - 0.3, math.pi / 4, 0.0, 0.0]
    keep_out = [robot_geometry(np.array(q)).footprint().buffer(0.1) for q in (start, goal)]
    boxes = []
    while len(boxes) < count:
        x, y = rng.uniform(0.0, side, 2)
        poly = translate(rotate(box(-0.08, -0.05, 0.08, 0.05), rng.uniform(0.0, 180.0)), x, y)
        if not any(poly.intersects(k) for k in keep_out):
            boxes.append(poly)
    return (0.0, 0.0, side, side), boxes, start, goal


@pytest.mark.parametrize("seed", [0, 1, 3, 5])
def test_an_open_arena_is_entered_straight_not_past_the_goal_and_back(seed, check_waypoints):
    # Wide-open 10-box arenas: the Voronoi graph's last edges run past the goal, and the route
    # came back onto it through a hairpin no fit could follow (residuals 20-160 mm). With the
    # direct leg the middle point never runs past the goal along the diagonal.
    workspace, obstacles, start, goal = open_box_arena(10, seed)
    scenario = scenario_of(workspace, obstacles, start, goal)
    plan = plan_vmmp(scenario)
    assert_plan_is_sound(plan, scenario, check_waypoints)
    diagonal = np.array([1.0, 1.0]) / math.sqrt(2.0)
    along = (plan.configurations[:, :2] - np.array(start[:2])) @ diagonal
    goal_along = (np.array(goal[:2]) - np.array(start[:2])) @ diagonal
    assert along.max() <= goal_along + 0.005


def test_a_sharp_open_corner_is_crossed(check_waypoints):
    # 100-box arena, seed 2: the route keeps a 68-degree corner in open space that rounding
    # left sharp (two corners too close for arcs); the bent body's fit misses it by 29 mm.
    # The guide's failed fit no longer ends the plan: the rigid moves turn the body there.
    workspace, obstacles, start, goal = open_box_arena(100, 2)
    scenario = scenario_of(workspace, obstacles, start, goal)
    plan = plan_vmmp(scenario)
    assert_plan_is_sound(plan, scenario, check_waypoints)
