"""Path following along a VMMP leg: the rigid MPC's stage references (control.tracking)."""

import numpy as np
import pytest

from twosr_drake.control.tracking import (leg_duration_s, leg_progress, leg_references,
                                          local_tolerances, loose_tolerances)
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
    allowance = params.planning.safety_allowance_m
    waypoints = np.zeros((4, 5))
    moving = planning_margin_m(params, [0.0, 0.0], moving=True)
    rest = planning_margin_m(params, [0.0, 0.0], moving=False)
    # A plan that assumed only the allowance (margin share 0): in the open, with room for half
    # the rest envelope, for a fifth of it, and nothing beyond the allowance (a bay).
    clearances = np.array([0.3, allowance + 0.5 * (rest - allowance),
                           allowance + 0.2 * (rest - allowance), allowance])
    tolerances = local_tolerances(waypoints, clearances, allowance, params)
    loose = loose_tolerances(params)
    envelope = np.array([params.tracking.position_rest_m, params.tracking.heading_rest_rad,
                         params.tracking.curvature_rest_per_m])
    assert np.all(tolerances[:, :3] <= envelope + 1e-12)
    np.testing.assert_allclose(tolerances[0], np.r_[loose, 1.0])
    np.testing.assert_allclose(tolerances[1, :3], 0.5 * loose)
    # Tighter where the clearance is smaller, down to the floor; slower where the move's
    # clearance is below what the moving envelope needs, down to its floor.
    control = params.control
    np.testing.assert_allclose(tolerances[2, :3], max(0.2, control.min_tolerance_fraction) * loose)
    np.testing.assert_allclose(tolerances[3, :3], control.min_tolerance_fraction * loose)
    assert tolerances[3, 3] == control.min_speed_fraction
    assert np.all(np.diff(tolerances[:, 0]) <= 0.0) and np.all(np.diff(tolerances[:, 3]) <= 0.0)
    np.testing.assert_allclose(tolerances[1, 3], max(control.min_speed_fraction, min(
        1.0, 0.5 * (rest - allowance) / (moving - allowance))))
    # A plan that kept the whole margin was made for the loose tolerances and the full speed.
    kept = local_tolerances(waypoints[:1], [moving], moving, params)[0]
    np.testing.assert_allclose(kept, np.r_[loose, 1.0])
    with pytest.raises(ValueError, match="one value per waypoint"):
        local_tolerances(waypoints, clearances[:2], allowance, params)
