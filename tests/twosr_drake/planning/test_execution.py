"""Footprints and reshape models of the execution stage, against robot_geometry and shapely."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import box

from twosr_drake.geometry import robot_geometry, segment_end
from twosr_drake.params import Params
from twosr_drake.planning.execution import (
    end_fixed_configuration,
    footprint_clearances,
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
