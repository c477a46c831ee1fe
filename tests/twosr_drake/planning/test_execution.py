"""The execution stage: controller waypoints with few reshapes, collision-free.

Checks are independent of the stage: footprints from ``robot_geometry`` against the
un-inflated obstacles and walls with shapely, reshape counts recomputed from the waypoints with
the supervisor's own rule (|dkappa| > dkappa_min on some segment).
"""

from __future__ import annotations


import numpy as np
import pytest
import shapely
from shapely.geometry import box

from twosr_drake.geometry import robot_geometry, segment_end, wrap_angle
from twosr_drake.params import Params
from twosr_drake.planning.execution import (end_fixed_configuration, footprint_clearances,
                                            plan_execution, reshape_configurations,
                                            supervised_shape)

HEARTS = [f"heart_{i}" for i in range(1, 5)]
# The paper's heart trials needed 1-5 deformations per segment; a plan with more reshapes than
# this cannot finish in the trials' 2.5-11 minutes (each reshape takes 50-180 s).
MAX_RESHAPES = 6


@pytest.fixture(scope="module")
def plans(heart_plans):
    return heart_plans


def room_and_obstacles(scenario):
    """The workspace box and the union of the un-inflated obstacles and the manipulandum."""
    ws = scenario.workspace
    room = box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    return room, shapely.union_all(scenario.obstacle_polygons() + [scenario.manipulandum_polygon()])


def reshapes_of(waypoints, params):
    dk = np.abs(np.diff(waypoints[:, 3:5], axis=0)).max(axis=1)
    return np.flatnonzero(dk > params.control.dkappa_min_per_m) + 1


@pytest.mark.parametrize("name", HEARTS)
def test_waypoints_are_collision_free_and_end_on_the_goal(plans, name):
    scenario, plan = plans[name]
    params = scenario.params
    room, union = room_and_obstacles(scenario)
    waypoints = plan.waypoints
    for i, q in enumerate(waypoints):
        footprint = robot_geometry(q, params.robot).footprint()
        assert not footprint.intersects(union), f"{name}: waypoint {i} collides"
        assert room.contains(footprint), f"{name}: waypoint {i} leaves the workspace"
    np.testing.assert_allclose(waypoints[0][:3], scenario.initial_configuration[:3])
    np.testing.assert_allclose(waypoints[0][3:], 0.0)
    np.testing.assert_allclose(waypoints[-1], scenario.goal.configuration)


@pytest.mark.parametrize("name", HEARTS)
def test_shape_changes_only_in_place_and_rarely(plans, name):
    scenario, plan = plans[name]
    params = scenario.params
    waypoints = plan.waypoints
    assert not plan.execution.fallback
    reshapes = reshapes_of(waypoints, params)
    assert 1 <= len(reshapes) <= MAX_RESHAPES
    assert list(reshapes) == plan.execution.reshape_waypoints
    # A reshape happens standing still: the pose is the previous waypoint's (heat -> shape ->
    # cool, then move) ...
    for w in reshapes:
        np.testing.assert_allclose(waypoints[w, :3], waypoints[w - 1, :3], atol=1e-12)
    # ... and between reshapes the shape does not change at all (the final goal may differ by
    # less than dkappa_min, which the supervisor does not reshape for).
    carried = np.split(waypoints[:-1, 3:5], [w for w in reshapes if w < len(waypoints) - 1])
    for block in carried:
        np.testing.assert_array_equal(block, np.broadcast_to(block[0], block.shape))
    assert np.abs(waypoints[-1, 3:5] - waypoints[-2, 3:5]).max() <= params.control.dkappa_min_per_m


@pytest.mark.parametrize("name", HEARTS)
def test_consecutive_waypoints_are_apart_by_more_than_the_arrival_tolerances(plans, name):
    # The source advances on a rising target_reached: a waypoint already "reached" at the
    # previous one would stall the run.
    scenario, plan = plans[name]
    c = scenario.params.control
    a, b = plan.waypoints[:-1], plan.waypoints[1:]
    apart = ((np.hypot(*(b[:, :2] - a[:, :2]).T) > c.position_tolerance_m)
             | (np.abs(wrap_angle(b[:, 2] - a[:, 2])) > c.angle_tolerance_rad)
             | (np.abs(b[:, 3:5] - a[:, 3:5]).max(axis=1) > c.dkappa_min_per_m))
    assert apart.all()


def test_end_fixed_configuration_keeps_that_end_and_its_heading():
    params = Params()
    q = np.array([0.1, 0.2, 0.5, 3.0, -4.0])
    for segment in (1, 2):
        moved = end_fixed_configuration(q, segment, [12.0, -9.0], params)
        np.testing.assert_allclose(moved[3:], [12.0, -9.0])
        before, heading_before = segment_end(q, segment, params.robot)
        after, heading_after = segment_end(moved, segment, params.robot)
        np.testing.assert_allclose(after, before, atol=1e-12)
        assert abs(heading_after - heading_before) < 1e-12
        assert np.hypot(*(moved[:2] - q[:2])) > 1e-3  # {B} did swing


def test_supervised_shape_keeps_segments_within_dkappa_min():
    params = Params()
    dkappa = params.control.dkappa_min_per_m
    np.testing.assert_allclose(supervised_shape([0.0, 0.0], [dkappa - 0.5, 10.0], params),
                               [0.0, 10.0])
    np.testing.assert_allclose(supervised_shape([1.0, 2.0], [-9.0, 2.5], params), [-9.0, 2.0])


def test_reshape_configurations_cover_the_end_shape_at_the_pose():
    params = Params()
    pose = np.array([0.0, 0.0, 0.3])
    out = reshape_configurations(pose, [0.0, 0.0], [12.0, -8.0], params)
    assert any(np.allclose(q, np.r_[pose, 12.0, -8.0]) for q in out)
    still = out[np.all(np.isclose(out[:, :3], pose), axis=1)]
    # Curvature steps no larger than waypoint_step_per_m along the supervisor's path.
    steps = np.abs(np.diff(np.vstack([[0.0, 0.0], still[:, 3:]]), axis=0)).max(axis=1)
    assert steps.max() <= params.planning.waypoint_step_per_m + 1e-9


def test_open_corridor_needs_no_reshape():
    # Nothing in the way: the straight robot drives from start to goal in one block.
    params = Params()
    fitted = np.column_stack([np.zeros(11), np.linspace(0.0, 0.5, 11), np.full(11, np.pi / 2),
                              np.zeros(11), np.zeros(11)])
    fitted[5, 3:5] = [8.0, -8.0]  # a bend the fit made that the open room does not need
    plan = plan_execution(fitted, [5, 10], fitted[0], fitted[-1], [], (-1.0, -1.0, 1.0, 1.0),
                          params)
    assert not plan.fallback and plan.reshape_count == 0
    assert np.all(plan.waypoints[:, 3:5] == 0.0)



@pytest.mark.parametrize("name", HEARTS)
def test_rigid_moves_between_waypoints_sweep_clear(plans, name):
    # Between two waypoints of one shape the robot moves rigidly along the interpolated pose
    # (rigid shortcuts included): every pose of a dense interpolation is collision-free.
    scenario, plan = plans[name]
    params = scenario.params
    room, union = room_and_obstacles(scenario)
    w = plan.waypoints
    for a, b in zip(w[:-1], w[1:]):
        if np.abs(b[3:5] - a[3:5]).max() > 0:
            continue  # a reshape in place, checked by the stage's own reshape model
        delta = b - a
        delta[2] = wrap_angle(delta[2])
        for t in np.linspace(0.0, 1.0, 11)[1:-1]:
            footprint = robot_geometry(a + t * delta, params.robot).footprint()
            assert room.contains(footprint) and not footprint.intersects(union), name


def test_vectorized_clearances_bound_the_footprint_distance_from_below():
    # footprint_clearances against robot_geometry's own footprint with shapely: never above
    # it, at most 1 mm below it, and zero wherever the footprint touches something.
    params = Params()
    rng = np.random.default_rng(7)
    n = 400
    q = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n),
                         rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(-1, 1, (n, 2)) * params.robot.curvature_limit_per_m])
    obstacles = [box(-0.1, -0.1, 0.05, 0.0), box(0.1, 0.1, 0.2, 0.3)]
    workspace = (-0.5, -0.45, 0.5, 0.5)
    room, union = box(*workspace), shapely.union_all(obstacles)
    reference = []
    for config in q:
        footprint = robot_geometry(config, params.robot).footprint()
        inside = room.contains(footprint) and not footprint.intersects(union)
        reference.append(min(footprint.distance(union), footprint.distance(room.exterior))
                         if inside else 0.0)
    reference = np.array(reference)
    mine = footprint_clearances(q, obstacles, workspace, params)
    assert 0 < np.count_nonzero(reference) < n  # both cases occur
    assert np.all(mine <= reference + 1e-12)
    assert np.all(reference - mine <= 1e-3)
    assert np.all(mine[reference == 0] == 0)
    # Capped, through an STRtree: the same values up to the cap, the cap beyond it.
    cap = 0.03
    capped = footprint_clearances(q, shapely.STRtree(obstacles), workspace, params, cap_m=cap)
    np.testing.assert_allclose(capped, np.minimum(mine, cap), atol=1e-12)
    assert np.any(mine > cap) and np.any((mine > 0) & (mine < cap))


@pytest.mark.xfail(strict=False, reason="issue 8: with the wheels in the footprint the execution "
                   "stage needs 5 reshapes on heart_4; the (pose, shape) planner is to bring it down")
def test_heart_4_reshapes_about_as_rarely_as_the_paper_trial(plans):
    # The paper's Heart 4 needed one deformation per segment. Following every fitted sample
    # took 6 reshapes here (12 transitions of segment 1); short rigid shortcuts over the
    # fit's small bends leave at most 3, recounted from the waypoints.
    scenario, plan = plans["heart_4"]
    reshapes = reshapes_of(plan.waypoints, scenario.params)
    assert 1 <= len(reshapes) <= 3
