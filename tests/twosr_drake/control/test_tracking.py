"""Path following along a VMMP leg: the rigid MPC's stage references (control.tracking)."""

import numpy as np
import pytest

from twosr_drake.control.tracking import (
    leg_duration_s,
    leg_progress,
    leg_references,
    local_tolerances,
    loose_tolerances,
    stop_tolerances,
    stops,
)
from twosr_drake.params import ControlParams, Params


def test_references_run_along_the_leg_from_the_robots_projection_and_stop_at_its_end():
    control = ControlParams()
    start, end = np.array([0.0, 0.0, 0.0, 3.0, -2.0]), np.array([0.1, 0.0, 0.4, 3.0, -2.0])
    # The robot is 40 % along and 5 mm off the line: the references stay on the line, ahead of it.
    q0 = np.array([0.04, 0.005, 0.1, 3.0, -2.0])
    assert leg_progress(q0, start, end) == pytest.approx(0.4)
    refs = leg_references(q0, start, end, 10, 0.1, control)
    assert np.allclose(refs[:, 1], 0.0)
    assert np.all(np.diff(refs[:, 0]) >= 0.0) and refs[0, 0] > q0[0]
    # The pace is the slowest axis at the velocity limits, the displacement resolved in {B} at
    # the leg's middle heading (0.2 rad): v_x's 0.098 m at 0.09 m/s (v_y's 0.020 m at 0.07 m/s
    # and the 0.4 rad turn at 0.7 rad/s are faster): 1.09 s for the leg, 0.65 s from 40 %.
    duration = max(np.cos(0.2) * 0.1 / 0.09, np.sin(0.2) * 0.1 / 0.07, 0.4 / 0.7)
    assert leg_duration_s(start, end, control) == pytest.approx(duration)
    assert refs[0, 0] == pytest.approx(0.04 + 0.1 * 0.1 / duration)
    assert np.allclose(refs[6:], end) and not np.allclose(refs[5], end)
    # The heading follows the same share of the leg; the shape is the leg's.
    assert np.allclose(refs[:, 2], 0.4 * refs[:, 0] / 0.1)
    assert np.allclose(refs[:, 3:], end[3:])
    # At half the speed the references move half as far per step.
    slow = leg_references(q0, start, end, 10, 0.1, control, speed_fraction=0.5)
    assert slow[0, 0] - 0.04 == pytest.approx((refs[0, 0] - 0.04) / 2)


def test_a_turn_in_place_progresses_by_heading_and_a_null_leg_aims_at_its_end():
    control = ControlParams()
    start, end = np.zeros(5), np.array([0.0, 0.0, -1.0, 0.0, 0.0])
    assert leg_progress([0.0, 0.0, -0.25, 0, 0], start, end) == pytest.approx(0.25)
    refs = leg_references([0.0, 0.0, -0.25, 0, 0], start, end, 3, 0.1, control)
    assert np.allclose(refs[:, :2], 0.0) and np.all(np.diff(refs[:, 2]) < 0.0)
    assert np.allclose(leg_references(np.ones(5), end, end, 4, 0.1, control), end)


def test_local_tolerances_are_tight_where_the_clearance_is_small_and_never_above_the_envelope():
    from twosr_drake.planning.margin import planning_margin_m

    params = Params()
    control = params.control
    allowance = params.planning.margin.safety_allowance_m
    waypoints = np.zeros((5, 5))
    # No reshape: the start's exact shape throughout (no curvature term).
    moving = planning_margin_m(params, [0.0, 0.0], moving=True, reshaped=False)
    rest = planning_margin_m(params, [0.0, 0.0], moving=False, reshaped=False)
    # A plan that assumed only the allowance (margin share 0): passed in the open, with room
    # for half the moving envelope, for a fifth of it, nothing beyond the allowance (a bay);
    # then the goal, in the open.
    clearances = np.array(
        [
            0.3,
            allowance + 0.5 * (moving - allowance),
            allowance + 0.2 * (moving - allowance),
            allowance,
            0.3,
        ]
    )
    tolerances = local_tolerances(waypoints, clearances, allowance, params)
    loose = loose_tolerances(params)
    np.testing.assert_allclose(
        loose,
        [control.position_tolerance_m, control.angle_tolerance_rad, control.shape_tolerance_per_m],
    )
    np.testing.assert_allclose(tolerances[0], np.r_[loose, 1.0])
    # Passed: tighter where the clearance is smaller, down to the floor; slower where the
    # move's clearance is below what the moving envelope needs, down to its floor.
    np.testing.assert_allclose(tolerances[1, :2], 0.5 * loose[:2])
    np.testing.assert_allclose(
        tolerances[2, :2], max(0.2, control.min_tolerance_fraction) * loose[:2]
    )
    np.testing.assert_allclose(tolerances[3, :2], control.min_tolerance_fraction * loose[:2])
    assert tolerances[3, 3] == control.min_speed_fraction
    assert np.all(np.diff(tolerances[:4, 0]) <= 0.0) and np.all(np.diff(tolerances[:4, 3]) <= 0.0)
    np.testing.assert_allclose(tolerances[1, 3], max(control.min_speed_fraction, 0.5))
    # The shape tolerance by the rest envelope's share.
    share = np.clip((clearances - allowance) / (rest - allowance), 0.0, 1.0)
    np.testing.assert_allclose(
        tolerances[:, 2], np.maximum(control.min_tolerance_fraction, share) * loose[2]
    )
    # The goal is a stop: the tight tolerances even in the open, and never above the measured
    # rest envelope (the rest margin covers no more).
    np.testing.assert_allclose(tolerances[4, :2], stop_tolerances(params))
    np.testing.assert_allclose(stop_tolerances(params), control.min_tolerance_fraction * loose[:2])
    envelope = np.array(
        [
            params.tracking.position_rest_m,
            params.tracking.heading_rest_rad,
            params.tracking.curvature_rest_per_m,
        ]
    )
    assert np.all(stop_tolerances(params) <= envelope[:2])
    assert np.all(tolerances[:, 2] <= envelope[2])
    # A plan that kept the whole margin was made for the loose tolerances and the full speed.
    kept = local_tolerances(waypoints[:2], [moving, moving], moving, params)[0]
    np.testing.assert_allclose(kept, np.r_[loose, 1.0])
    with pytest.raises(ValueError, match="one value per waypoint"):
        local_tolerances(waypoints, clearances[:2], allowance, params)


def test_after_a_reshape_the_room_is_measured_against_the_bent_margin():
    from twosr_drake.planning.margin import planning_margin_m

    params = Params()
    allowance = params.planning.margin.safety_allowance_m
    bent = 2.0 * params.control.dkappa_min_per_m
    straight = planning_margin_m(params, [0.0, 0.0], moving=True, reshaped=False)
    waypoints = np.array(
        [
            [0.0, 0, 0, 0, 0],
            [0.1, 0, 0, 0, 0],
            [0.1, 0, 0, bent, 0],
            [0.2, 0, 0, bent, 0],
            [0.3, 0, 0, bent, 0],
        ]
    )
    # The straight robot's moving margin at every waypoint: room enough before the reshape,
    # slower after it (the bent shape's margin has the curvature term).
    clearances = np.full(len(waypoints), straight)
    speed = local_tolerances(waypoints, clearances, allowance, params)[:, 3]
    assert speed[1] == 1.0
    reshaped = planning_margin_m(params, [bent, 0.0], moving=True) - allowance
    assert speed[3] == pytest.approx(
        max(params.control.min_speed_fraction, min(1.0, (straight - allowance) / reshaped))
    )
    assert speed[3] < 1.0


def test_the_robot_stops_at_the_goal_and_where_it_reshapes():
    bent = 2.0 * Params().control.dkappa_min_per_m
    waypoints = np.array(
        [
            [0.0, 0, 0, 0, 0],
            [0.1, 0, 0, 0, 0],
            [0.1, 0, 0, bent, 0],
            [0.2, 0, 0, bent, 0],
            [0.3, 0, 0, bent, 0],
        ]
    )
    np.testing.assert_array_equal(stops(waypoints, Params()), [False, True, True, False, True])
    np.testing.assert_array_equal(stops(waypoints[:1], Params()), [True])
