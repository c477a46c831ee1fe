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

from twosr_drake.geometry import control_points
from twosr_drake.params import Params
from twosr_drake.planning import fields, plan_vmmp
from twosr_drake.planning.traversable import clearance_threshold, traversable_subgraph
from twosr_drake.planning.voronoi import build_voronoi_graph, free_space
from twosr_drake.scenario import Goal, Obstacle, Scenario, Workspace


def scenario_of(workspace, obstacles, start, goal) -> Scenario:
    x_min, y_min, x_max, y_max = workspace
    return Scenario(
        name="test",
        workspace=Workspace(x_min, x_max, y_min, y_max),
        obstacles=[
            Obstacle(vertices=np.asarray(o.exterior.coords)[:-1].tolist()) for o in obstacles
        ],
        initial_configuration=list(start),
        goal=Goal(configuration=list(goal)),
    )


def assert_plan_is_sound(plan, scenario, check_waypoints):
    """Waypoints clear along every move, curvatures in limits, the guide ending on the goal."""
    robot = scenario.params.robot
    check_waypoints(plan.waypoints, scenario)
    assert np.all(np.abs(plan.waypoints[:, 3:]) <= math.pi / (2 * robot.segment_length_m) + 1e-9)
    order = [0, 1, 2] if plan.front == "head" else [2, 1, 0]
    goal = control_points(np.asarray(scenario.goal.configuration), robot)[order]
    assert (
        np.linalg.norm(control_points(plan.configurations[-1], robot)[order] - goal, axis=1).max()
        <= 0.002
    )


def test_a_90_degree_corridor_turn_plans_collision_free(check_waypoints):
    # A corridor 0.30 m wide runs east along y = 0, then turns north at x = 0.6 (its centre
    # line has a sharp 90-degree corner); the start lies in the east-going leg, the goal in
    # the north-going one.
    half = 0.15
    workspace = (-0.8, -0.4, 1.0, 1.2)
    corridor = LineString([(-0.8, 0.0), (0.6, 0.0), (0.6, 1.2)]).buffer(
        half, cap_style="flat", join_style="mitre"
    )
    walls = box(*workspace).difference(corridor)
    obstacles = [g for g in getattr(walls, "geoms", [walls]) if g.area > 1e-6]
    start, goal = [-0.3, 0.0, 0.0, 0.0, 0.0], [0.6, 0.8, math.pi / 2, 0.0, 0.0]
    scenario = scenario_of(workspace, obstacles, start, goal)
    plan = plan_vmmp(scenario)
    assert_plan_is_sound(plan, scenario, check_waypoints)
    # it really goes round the corner: the body frame reaches both legs
    middle = plan.waypoints[:, :2]
    assert middle[:, 0].min() < 0.3 and middle[:, 1].max() > 0.5


def test_a_random_arena_with_sharp_junction_turns_plans(check_waypoints):
    # 20 boxes, seed 0 of the OMPL comparison: the Voronoi route turns by up to about 90
    # degrees at open junctions and the goal lies off the graph; the former execution stage
    # found no collision-free waypoint sequence on it.
    scenario = fields.box_arena(20, 0)  # random_20_0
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
    inflation = params.planning.voronoi.obstacle_inflation_m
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


@pytest.mark.parametrize("seed", [0, 1, 3, 5])
def test_an_open_arena_is_entered_straight_not_past_the_goal_and_back(seed, check_waypoints):
    # Wide-open 10-box arenas: the Voronoi graph's last edges run past the goal, and the route
    # came back onto it through a hairpin no fit could follow (residuals 20-160 mm). With the
    # direct leg the middle point never runs past the goal along the diagonal.
    scenario = fields.open_box_arena(10, seed)
    start, goal = scenario.initial_configuration, scenario.goal.configuration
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
    scenario = fields.open_box_arena(100, 2)
    plan = plan_vmmp(scenario)
    assert_plan_is_sound(plan, scenario, check_waypoints)


def test_the_three_targets_are_projected_on_one_component():
    # Two components: A, the x axis from 0 to 1 (two edges), and B, a short pocket passage
    # at y = 0.3 over x in [0.9, 1.1] (two edges). The target points (0.2, 0.05), (0.5, 0.05)
    # and (1.0, 0.2) are nearest to A, A and B (eq. 13 as it stands: no route joins them), so
    # the first candidate puts all three on A (distances 0.05 + 0.05 + 0.2 = 0.3) and the
    # next all three on B (much farther). A wall between the targets and B hides B: then A
    # alone is left.
    import networkx as nx

    from twosr_drake.planning.paths import _projection_candidates

    graph = nx.Graph()
    for u, v, a, b in (
        ("a0", "a1", (0.0, 0.0), (0.5, 0.0)),
        ("a1", "a2", (0.5, 0.0), (1.0, 0.0)),
        ("b0", "b1", (0.9, 0.3), (1.0, 0.3)),
        ("b1", "b2", (1.0, 0.3), (1.1, 0.3)),
    ):
        graph.add_edge(u, v, start=u, points=np.array([a, b]))
    targets = np.array([[0.2, 0.05], [0.5, 0.05], [1.0, 0.2]])
    params = Params()
    open_room = free_space((-2.0, -2.0, 3.0, 2.0), [], params.planning)
    candidates = list(_projection_candidates(graph, targets, open_room))
    assert len(candidates) == 2
    on_a, on_b = candidates
    assert all(set(p.edge) <= {"a0", "a1", "a2"} for p in on_a)
    assert all(set(p.edge) <= {"b0", "b1", "b2"} for p in on_b)
    assert sum(p.distance_m for p in on_a) == pytest.approx(0.05 + 0.05 + 0.2)
    np.testing.assert_allclose(on_a[2].point, [1.0, 0.0])
    walled = free_space((-2.0, -2.0, 3.0, 2.0), [box(-1.0, 0.24, 2.0, 0.26)], params.planning)
    assert [[p.edge for p in c] for c in _projection_candidates(graph, targets, walled)] == [
        [p.edge for p in on_a]
    ]


def test_a_start_behind_a_gap_narrower_than_tau_enters_by_a_leg_out_of_the_inflation():
    # A wall across the room at y in [-0.45, -0.35] with a 0.10 m gap at x = 0: wider than
    # the inflated obstacles close (2 x 0.02 m), narrower than a passage needs
    # (2 (tau + inflation) = 0.159 m), so the start below and the goal above lie in different
    # passage networks. The entry leg crosses the gap, out of the inflated walls.
    from twosr_drake.planning.paths import plan_control_point_paths

    params = Params()
    tau = clearance_threshold(params)
    inflation = params.planning.voronoi.obstacle_inflation_m
    walls = [box(-1.0, -0.45, -0.05, -0.35), box(0.05, -0.45, 1.0, -0.35)]
    assert 2 * inflation < 0.10 < 2 * (tau + inflation)
    space = free_space((-1.0, -1.0, 1.0, 1.0), walls, params.planning)
    sub = traversable_subgraph(build_voronoi_graph(space, params.planning), space, params)
    q_start = np.array([0.0, -0.75, math.pi / 2, 0.0, 0.0])
    q_goal = np.array([0.0, 0.45, math.pi / 2, 0.0, 0.0])
    paths = plan_control_point_paths(sub, space, q_start, q_goal, params)
    leg = LineString([q_start[:2], paths.graph.nodes[paths.entry]["pos"]])
    union = shapely.union_all(walls)
    assert leg.intersects(LineString([(-0.05, -0.4), (0.05, -0.4)]))  # through the gap
    assert inflation <= union.distance(leg) < tau + inflation
