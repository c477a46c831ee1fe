"""The margin a plan needs (planning_margin_m) and the clearance it reports and keeps
(VmmpPlan.min_clearance_m, waypoint_clearances_m, margin_m), against a hand derivation and
independent shapely distances of geometry.footprint_polygon (wheels included)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from independent_checks import clearances

from twosr_drake.geometry import footprint_polygon, interpolate_configurations
from twosr_drake.params import Params
from twosr_drake.planning.margin import planning_margin_m
from twosr_drake.planning.modegraph import plan_mode_graph

HEARTS = [f"heart_{i}" for i in range(1, 5)]
FOOTPRINT_BOUND_M = 1e-3
"""execution.footprint_clearances is below the exact footprint distance by at most this."""
DENSE_STEP_M = 0.002
"""Body-point travel between the poses checked here along a rigid move."""


@pytest.mark.parametrize("name", HEARTS)
def test_a_plan_reports_the_clearance_of_each_waypoint_and_the_move_into_it(heart_plans, name):
    scenario, plan = heart_plans[name]
    params = scenario.params
    w = plan.waypoints
    reported = plan.waypoint_clearances_m
    assert reported.shape == (len(w),)
    assert plan.min_clearance_m == pytest.approx(reported.min(), abs=0.0)
    assert plan.margin_m == plan.execution.margin_m > 0
    # Every waypoint's own footprint is among the ones measured, and the one before it (the
    # move leaves from there): never above their distances.
    at_waypoints = clearances(w, scenario)
    assert np.all(reported <= at_waypoints + 1e-12)
    assert np.all(reported[1:] <= at_waypoints[:-1] + 1e-12)
    assert reported[0] >= at_waypoints[0] - FOOTPRINT_BOUND_M
    # A rigid move, measured densely here: the planner samples it at planning.execution.check_step_m
    # of body travel (a footprint between two samples is within half of it of one), and its
    # footprints are at most FOOTPRINT_BOUND_M under the exact distance.
    step = params.planning.execution.check_step_m
    rigid = np.flatnonzero(np.all(np.isclose(w[1:, 3:5], w[:-1, 3:5]), axis=1)) + 1
    assert len(rigid) > len(w) // 2
    for k in rigid:
        dense = clearances(
            interpolate_configurations(w[k - 1 : k + 1], params.robot, DENSE_STEP_M), scenario
        ).min()
        assert dense - FOOTPRINT_BOUND_M - DENSE_STEP_M / 2 <= reported[k] <= dense + step / 2


def test_a_move_along_a_wall_keeps_the_gap_between_the_wheels_and_the_wall():
    # The straight robot slides along the bottom wall of an empty room, gap_m from it; the
    # room's other walls are far. The lowest point of the footprint is the wheels' (the LU
    # squares sit inside them), read off the shapely outline here.
    params = Params()
    params.planning.rigid.push_rounds = 0  # the waypoints stay on the straight line
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    lowest = footprint_polygon(q, params.robot).bounds[1]
    gap_m = 0.012
    workspace = (-1.0, lowest - gap_m, 1.0, 1.0)
    plan = plan_mode_graph(q, np.r_[0.3, 0.0, 0.0, 0.0, 0.0], [], workspace, params)
    assert len(plan.waypoints) > 2 and np.all(plan.waypoints[:, 1:] == 0.0)
    np.testing.assert_allclose(plan.waypoint_clearances_m, gap_m, atol=1e-9)
    assert plan.min_clearance_m == pytest.approx(gap_m, abs=1e-9)


def test_a_reshape_waypoint_counts_the_bending_body_not_only_its_end_shapes():
    # A wall just beyond the tips of the straight robot, and the goal the same pose bent: the
    # bend swings the LUs, so the reshape waypoint's clearance is below that of both ends
    # (measured here with shapely). Both segments bend alike (the supervisor's mode 11, along
    # the straight line in curvature): every {B}-still shape between the ends keeps the margin
    # the plan assumed, and the reported clearance is theirs within half a check step.
    params = Params()
    start = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    goal = np.r_[start[:3], 10.0, 10.0]
    ends = [footprint_polygon(q, params.robot) for q in (start, goal)]
    x0 = min(f.bounds[0] for f in ends) - 0.02
    workspace = (x0, -1.0, 1.0, 1.0)
    plan = plan_mode_graph(start, goal, [], workspace, params)
    k = plan.reshape_waypoints[0]
    room = shapely.box(*workspace).exterior
    end_gaps = [
        footprint_polygon(q, params.robot).distance(room)
        for q in (plan.waypoints[k - 1], plan.waypoints[k])
    ]
    assert plan.waypoint_clearances_m[k] < min(end_gaps) - FOOTPRINT_BOUND_M
    assert plan.min_clearance_m == plan.waypoint_clearances_m[k]
    shapes = interpolate_configurations(plan.waypoints[k - 1 : k + 1], params.robot, DENSE_STEP_M)
    bending = min(footprint_polygon(q, params.robot).distance(room) for q in shapes)
    assert bending >= plan.margin_m
    step = params.planning.execution.check_step_m
    assert plan.waypoint_clearances_m[k] <= bending + step / 2


def test_the_margin_is_the_tracking_envelope_s_reach_on_the_footprint_plus_the_allowance():
    # By hand, for the straight robot: a point of the footprint at v from {B} strays by the
    # position error, plus |v| times the heading error, plus (first order) L x |v - M_j| times
    # the curvature error, M_j the middle of the segment on v's side (the segment's end moves
    # L^2/2 sideways per 1/m and the rigid rest beyond it turns by L per 1/m).
    params = Params()
    t = params.tracking
    t.position_moving_m, t.heading_moving_rad, t.curvature_moving_per_m = 0.004, 0.03, 0.5
    t.position_rest_m, t.heading_rest_rad, t.curvature_rest_per_m = 0.002, 0.01, 0.25
    params.planning.margin.safety_allowance_m = 0.0015
    length = params.robot.segment_length_m
    v = np.asarray(footprint_polygon(np.zeros(5), params.robot).exterior.coords)
    reach = np.linalg.norm(v, axis=1).max()
    lever = max(
        np.linalg.norm(v[v[:, 0] * side > 0] - [side * length / 2, 0.0], axis=1).max()
        for side in (-1.0, 1.0)
    )
    for moving, (e_p, e_th, e_k) in ((True, (0.004, 0.03, 0.5)), (False, (0.002, 0.01, 0.25))):
        by_hand = e_p + e_th * reach + length * lever * e_k + 0.0015
        assert planning_margin_m(params, (0.0, 0.0), moving) == pytest.approx(by_hand, abs=5e-5)
        # The allowance stays whole when the plan assumes a share of the envelope.
        assert planning_margin_m(
            params, (0.0, 0.0), moving, envelope_fraction=0.5
        ) == pytest.approx((by_hand - 0.0015) / 2 + 0.0015, abs=5e-5)
        # The start's shape before any reshape is exact: no curvature term.
        assert planning_margin_m(params, (0.0, 0.0), moving, reshaped=False) == pytest.approx(
            e_p + e_th * reach + 0.0015, abs=5e-5
        )
    # A bent shape gets its own reach: the fully bent C is shorter than the straight robot.
    bent = (params.robot.curvature_limit_per_m, -params.robot.curvature_limit_per_m)
    assert planning_margin_m(params, bent, True) < planning_margin_m(params, (0.0, 0.0), True)


@pytest.mark.parametrize("name", HEARTS)
def test_every_move_of_a_plan_keeps_the_margin_it_assumed(heart_plans, name):
    # Each rigid move densely, each reshape at the {B}-still shapes between its ends, by
    # shapely on the wheel-inclusive footprint.
    scenario, plan = heart_plans[name]
    params = scenario.params
    w = plan.waypoints
    assert plan.margin_m >= params.planning.margin.safety_allowance_m
    dense = clearances(interpolate_configurations(w, params.robot, DENSE_STEP_M), scenario)
    assert dense.min() >= plan.margin_m, (dense.min(), plan.margin_m)


def test_a_reshape_whose_swing_would_break_the_margin_is_made_where_it_keeps_it():
    # The wall so near the tips that both end shapes keep the margin at rest in place but the
    # bending body between them would not: the robot moves off, bends there and comes back.
    # The envelope: 6 mm at rest, none while moving (the rest margin is the reshape's).
    params = Params()
    for name in (
        "position_moving_m",
        "heading_moving_rad",
        "curvature_moving_per_m",
        "heading_rest_rad",
        "curvature_rest_per_m",
    ):
        setattr(params.tracking, name, 0.0)
    params.tracking.position_rest_m = 0.006
    params.planning.margin.safety_allowance_m = 0.0
    params.planning.margin.envelope_fractions = [1.0]
    start = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    goal = np.r_[start[:3], 10.0, 10.0]
    ends = [footprint_polygon(q, params.robot) for q in (start, goal)]
    x0 = min(f.bounds[0] for f in ends) - 0.008
    workspace = (x0, -1.0, 1.0, 1.0)
    room = shapely.box(*workspace).exterior
    in_place = interpolate_configurations(np.vstack([start, goal]), params.robot, DENSE_STEP_M)
    bending_in_place = min(footprint_polygon(q, params.robot).distance(room) for q in in_place)
    plan = plan_mode_graph(
        start,
        goal,
        [],
        workspace,
        params,
        guide_configurations=np.array([[0.05, 0.0, 0.0, 0.0, 0.0]]),
    )
    rest = planning_margin_m(params, (10.0, 10.0), moving=False)
    assert rest == pytest.approx(0.006, abs=1e-12)
    assert min(f.distance(room) for f in ends) >= rest > bending_in_place
    (k,) = plan.reshape_waypoints
    w = plan.waypoints
    assert w[k, 0] > start[0] + 1e-3  # not in place
    shapes = interpolate_configurations(w[k - 1 : k + 1], params.robot, DENSE_STEP_M)
    assert min(footprint_polygon(q, params.robot).distance(room) for q in shapes) >= rest


def test_a_move_along_a_corridor_runs_through_its_middle():
    # The straight robot drives along a corridor 60 mm wider than it, from a pose 12 mm off
    # the bottom wall to another one; the straight line between them (the baseline) keeps
    # those 12 mm all along, the plan moves toward the middle in between.
    params = Params()
    q = np.zeros(5)
    fp = footprint_polygon(q, params.robot)
    low, high = fp.bounds[1], fp.bounds[3]
    gap_m, spare_m = 0.012, 0.060
    workspace = (-0.6, low - gap_m, 0.9, high - gap_m + spare_m)
    goal = np.r_[0.6, 0.0, 0.0, 0.0, 0.0]
    plan = plan_mode_graph(q, goal, [], workspace, params)
    room = shapely.box(*workspace).exterior
    baseline = interpolate_configurations(np.vstack([q, goal]), params.robot, DENSE_STEP_M)
    baseline_clear = min(footprint_polygon(c, params.robot).distance(room) for c in baseline)
    assert baseline_clear == pytest.approx(gap_m, abs=1e-9)
    w = plan.waypoints
    path = interpolate_configurations(w, params.robot, DENSE_STEP_M)
    clear = np.array([footprint_polygon(c, params.robot).distance(room) for c in path])
    assert clear.min() >= baseline_clear - 1e-9  # never nearer the wall than the ends
    # Along the corridor's middle stretch the push climbs toward the margin plus
    # planning.rigid.push_target_m (22 mm and more here; the corridor's middle is 30 mm from a
    # wall).
    middle = np.abs(path[:, 0] - goal[0] / 2) < 0.1
    assert clear[middle].min() >= baseline_clear + 0.010


def test_a_plan_of_last_resort_that_keeps_the_full_share_is_returned_as_its_plan_at_once(
    monkeypatch,
):
    # An empty room: the smallest share's plan keeps far more than the whole envelope needs,
    # so no second search is made and the plan says it keeps share 1.
    from twosr_drake.planning import modegraph

    params = Params()
    calls = []
    run = modegraph.ModeGraphSearch.run

    def counted(search):
        calls.append(search.space.fraction)
        return run(search)

    monkeypatch.setattr(modegraph.ModeGraphSearch, "run", counted)
    start, goal = np.zeros(5), np.array([0.3, 0.05, 0.4, 0.0, 0.0])
    plan = plan_mode_graph(start, goal, [], (-1.0, -1.0, 1.0, 1.0), params)
    fractions = params.planning.margin.envelope_fractions
    assert calls == [fractions[-1]]
    assert plan.envelope_fraction == fractions[0]
    exact = min(
        planning_margin_m(params, (0.0, 0.0), moving, fractions[0], reshaped=False)
        for moving in (True, False)
    )
    assert plan.margin_m == pytest.approx(exact)
    assert plan.min_clearance_m >= plan.margin_m


def test_a_plan_that_bends_back_into_the_start_shape_must_keep_the_bent_margin_there():
    from twosr_drake.planning.modegraph import ExecutionPlan, _Space

    params = Params()
    bent = 2.5 * params.control.dkappa_min_per_m
    waypoints = np.array(
        [[0.0, 0, 0, 0, 0], [0.0, 0, 0, bent, bent], [0.0, 0, 0, 0, 0], [0.2, 0, 0, 0, 0]]
    )
    space = _Space([], (-1.0, -1.0, 1.0, 1.0), params, 1.0, (0.0, 0.0))
    exact = max(space.margin((0.0, 0.0), moving) for moving in (True, False))
    straightened = max(planning_margin_m(params, (0.0, 0.0), moving) for moving in (True, False))
    assert exact < straightened

    def plan(clearance_after_m):
        clearances = np.array([1.0, 1.0, clearance_after_m, clearance_after_m])
        return ExecutionPlan(
            waypoints=waypoints,
            legs=[],
            reshape_waypoints=[1, 2],
            min_clearance_m=float(clearances.min()),
            expected_duration_s=1.0,
            waypoint_clearances_m=clearances,
        )

    between = (exact + straightened) / 2
    assert not space.keeps_bent_margin(plan(between)) and not space.keeps(plan(between))
    assert space.keeps_bent_margin(plan(straightened)) and space.keeps(plan(straightened))
