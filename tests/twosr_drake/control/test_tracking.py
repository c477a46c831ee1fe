"""Path following along a VMMP leg: the rigid MPC's stage references (control.tracking)."""

import numpy as np
import pytest

from twosr_drake.control.tracking import leg_duration_s, leg_progress, leg_references
from twosr_drake.params import ControlParams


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
