"""The clearance a plan reports (VmmpPlan.min_clearance_m, waypoint_clearances_m, margin_m),
against independent shapely distances of geometry.footprint_polygon (wheels included)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from independent_checks import clearances

from twosr_drake.geometry import footprint_polygon, interpolate_configurations
from twosr_drake.params import Params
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
    # A rigid move, measured densely here: the planner samples it at execution_check_step_m
    # of body travel (a footprint between two samples is within half of it of one), and its
    # footprints are at most FOOTPRINT_BOUND_M under the exact distance.
    step = params.planning.execution_check_step_m
    rigid = np.flatnonzero(np.all(np.isclose(w[1:, 3:5], w[:-1, 3:5]), axis=1)) + 1
    assert len(rigid) > len(w) // 2
    for k in rigid:
        dense = clearances(interpolate_configurations(w[k - 1:k + 1], params.robot,
                                                      DENSE_STEP_M), scenario).min()
        assert dense - FOOTPRINT_BOUND_M - DENSE_STEP_M / 2 <= reported[k] <= dense + step / 2


def test_a_move_along_a_wall_keeps_the_gap_between_the_wheels_and_the_wall():
    # The straight robot slides along the bottom wall of an empty room, gap_m from it; the
    # room's other walls are far. The lowest point of the footprint is the wheels' (the LU
    # squares sit inside them), read off the shapely outline here.
    params = Params()
    params.planning.rigid_push_rounds = 0  # the waypoints stay on the straight line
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
    # (measured here with shapely).
    params = Params()
    start = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    goal = np.r_[start[:3], 10.0, 10.0]
    ends = [footprint_polygon(q, params.robot) for q in (start, goal)]
    x0 = min(f.bounds[0] for f in ends) - 0.02
    workspace = (x0, -1.0, 1.0, 1.0)
    plan = plan_mode_graph(start, goal, [], workspace, params)
    k = plan.reshape_waypoints[0]
    room = shapely.box(*workspace).exterior
    end_gaps = [footprint_polygon(q, params.robot).distance(room)
                for q in (plan.waypoints[k - 1], plan.waypoints[k])]
    assert plan.waypoint_clearances_m[k] < min(end_gaps) - FOOTPRINT_BOUND_M
    assert plan.min_clearance_m == plan.waypoint_clearances_m[k]
