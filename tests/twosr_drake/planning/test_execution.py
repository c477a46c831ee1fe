"""Footprints and reshape models of the execution stage, against robot_geometry and shapely."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import box

from twosr_drake.control.supervisor import Supervisor
from twosr_drake.geometry import robot_geometry, segment_end
from twosr_drake.params import Params
from twosr_drake.planning.execution import (
    end_fixed_configuration,
    footprint_clearances,
    mode11_configurations,
    reshape_configurations,
    supervised_shape,
)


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
    np.testing.assert_allclose(
        supervised_shape([0.0, 0.0], [dkappa - 0.5, 10.0], params), [0.0, 10.0]
    )
    np.testing.assert_allclose(supervised_shape([1.0, 2.0], [-9.0, 2.5], params), [-9.0, 2.0])


def test_reshape_configurations_cover_the_end_shape_at_the_pose():
    params = Params()
    pose = np.array([0.0, 0.0, 0.3])
    out = reshape_configurations(pose, [0.0, 0.0], [12.0, -8.0], params)
    assert any(np.allclose(q, np.r_[pose, 12.0, -8.0]) for q in out)
    still = out[np.all(np.isclose(out[:, :3], pose), axis=1)]
    # Curvature steps no larger than planning.waypoint.step_per_m along the supervisor's path.
    steps = np.abs(np.diff(np.vstack([[0.0, 0.0], still[:, 3:]]), axis=0)).max(axis=1)
    assert steps.max() <= params.planning.waypoint.step_per_m + 1e-9


def test_vectorized_clearances_bound_the_footprint_distance_from_below():
    # footprint_clearances against robot_geometry's own footprint with shapely: never above
    # it, at most 1 mm below it, and zero wherever the footprint touches something.
    params = Params()
    rng = np.random.default_rng(7)
    n = 400
    q = np.column_stack(
        [
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-1, 1, (n, 2)) * params.robot.curvature_limit_per_m,
        ]
    )
    obstacles = [box(-0.1, -0.1, 0.05, 0.0), box(0.1, 0.1, 0.2, 0.3)]
    workspace = (-0.5, -0.45, 0.5, 0.5)
    room, union = box(*workspace), shapely.union_all(obstacles)
    reference = []
    for config in q:
        footprint = robot_geometry(config, params.robot).footprint()
        inside = room.contains(footprint) and not footprint.intersects(union)
        reference.append(
            min(footprint.distance(union), footprint.distance(room.exterior)) if inside else 0.0
        )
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


def _mode11_heading_held(q0, kappa_goal: float, params: Params, dt: float = 1e-3) -> np.ndarray:
    """The kinematics' own mode 11 (jacobian, both segments soft) integrated with the split of
    v1 and v2 that holds the heading, kappa1 rising to kappa_goal: (m, 5)."""
    from twosr_drake.kinematics import jacobian

    q, out = np.asarray(q0, float).copy(), []
    while q[3] < kappa_goal:
        jac = jacobian(q, "11", params.robot)
        split = np.linalg.solve(
            np.array([[jac[2, 3], jac[2, 4]], [jac[3, 3], jac[3, 4]]]), [0.0, 1.0]
        )
        q = q + dt * (jac[:, 3] * split[0] + jac[:, 4] * split[1])
        out.append(q.copy())
    return np.array(out)


def test_mode11_configurations_follow_the_kinematics_with_the_heading_held():
    params = Params()
    q0 = np.array([0.1, -0.2, 0.4, 2.0, 2.0])
    truth = _mode11_heading_held(q0, 15.0, params)
    n = 40
    shapes = q0[3:5] + np.outer(np.arange(1, n + 1) / n, truth[-1, 3:5] - q0[3:5])
    mine = mode11_configurations(q0, shapes, params)
    np.testing.assert_allclose(mine[:, 2], q0[2], atol=1e-12)  # heading held
    assert np.hypot(*(truth[-1, :2] - q0[:2])) > 0.03  # {B} moved: the bend is no swing in place
    assert np.hypot(*(mine[-1, :2] - truth[-1, :2])) < 5e-4


def test_a_mode11_reshape_is_checked_where_the_bend_moves_the_body():
    # Both segments bent from straight to 18 1/m (mode 11, the supervisor's choice here) at the
    # origin. A post 3 mm in radius where the kinematics' heading-held bend sweeps the body
    # (tight_hairpin_1014 touched so, nominal): the model that checked {B} still and the 40 %
    # swings about either end kept 6 mm from it; the reshape's configurations must reach it.
    params = Params()
    pose = np.zeros(3)
    goal = 18.0
    assert np.all(
        Supervisor(params.robot, params.control).segments_to_soften(
            np.r_[pose, 0.0, 0.0], np.r_[pose, goal, goal]
        )
        > 0.5
    )
    post = shapely.Point(-0.1371, 0.1191).buffer(0.003)
    truth = _mode11_heading_held(np.r_[pose, 0.0, 0.0], goal, params)[::50]
    assert any(robot_geometry(q, params.robot).footprint().intersects(post) for q in truth)
    out = reshape_configurations(pose, [0.0, 0.0], [goal, goal], params)
    assert any(robot_geometry(q, params.robot).footprint().intersects(post) for q in out)
    # It ends at the pose in the new shape (the drive back after the bend).
    np.testing.assert_allclose(out[-1], np.r_[pose, goal, goal], atol=1e-12)
