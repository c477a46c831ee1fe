"""Configuration from motion-capture markers placed on the bridge arcs of known configurations.

Markers are generated with twosr_drake.geometry at the segment ends and at L/3 and 2L/3 of
each segment (6 markers, head -> tail) and converted to Motive coordinates with the inverse of
the authors' lab set-up (X_motive = -x, Y_motive = height, Z_motive = y), written out here.

Tolerances are those stated in the mocap module: position 1 mm everywhere; theta and kappa
depend on the curvature jump at the midpoint, which the C2 spline smooths over.
"""

import numpy as np
import pytest

from twosr_drake.geometry import segment_point, wrap_angle
from twosr_drake.hardware_interface.mocap import (
    MocapError,
    ReplayMarkerSource,
    estimate_configuration,
    motive_to_world,
)
from twosr_drake.params import RobotParams

ROBOT = RobotParams()
MARKER_HEIGHT_M = 0.035


def _motive_markers(q) -> np.ndarray:
    length = ROBOT.segment_length_m
    ell = np.array([length, 2 * length / 3, length / 3])
    world = np.vstack([segment_point(q, 1, ell, ROBOT), segment_point(q, 2, ell[::-1], ROBOT)])
    return np.column_stack([-world[:, 0], np.full(len(world), MARKER_HEIGHT_M), world[:, 1]])


def _error(q_est, q):
    e = np.asarray(q_est) - q
    e[2] = wrap_angle(e[2])
    return np.abs(e)


def _random_configurations(n, max_jump, seed):
    rng = np.random.default_rng(seed)
    limit = ROBOT.curvature_limit_per_m
    out = []
    while len(out) < n:
        q = np.r_[
            rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-limit, limit, 2)
        ]
        if abs(q[3] - q[4]) <= max_jump:
            out.append(q)
    return out


def test_motive_axes_map_to_the_world_floor():
    np.testing.assert_array_equal(
        motive_to_world([[1.0, 2.0, 3.0], [-0.5, 0.0, 0.25]]), [[-1.0, 3.0], [0.5, 0.25]]
    )


def test_straight_robot_is_recovered_exactly():
    q = np.array([0.3, -0.4, 2.0, 0.0, 0.0])
    np.testing.assert_allclose(estimate_configuration(_motive_markers(q)), q, atol=1e-9)


@pytest.mark.parametrize("kappa", [-20.0, -8.0, 5.0, 15.0])
def test_equal_curvatures_on_one_circle(kappa):
    q = np.array([-0.2, 0.1, -1.0, kappa, kappa])
    error = _error(estimate_configuration(_motive_markers(q)), q)
    assert np.all(error[:2] < 1e-3)
    assert error[2] < 1e-3
    assert np.all(error[3:] < 0.1)


def test_small_curvature_jumps_are_accurate():
    for q in _random_configurations(100, max_jump=5.0, seed=1):
        error = _error(estimate_configuration(_motive_markers(q)), q)
        assert np.all(error[:2] < 1e-3), q
        assert error[2] < 0.03, q
        assert np.all(error[3:] < 0.5), q


def test_any_shape_within_the_chain_limits():
    for q in _random_configurations(200, max_jump=np.inf, seed=2):
        error = _error(estimate_configuration(_motive_markers(q)), q)
        assert np.all(error[:2] < 1e-3), q
        assert error[2] < 0.16, q
        assert np.all(error[3:] < 2.0), q


def test_curvature_signs_follow_the_geometry_convention():
    q = np.array([0.0, 0.0, 0.5, 12.0, -12.0])
    q_est = estimate_configuration(_motive_markers(q))
    assert q_est[3] > 10.0 and q_est[4] < -10.0


@pytest.mark.parametrize(
    "markers",
    [
        np.zeros((3, 3)),  # too few for a cubic
        np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.1, 0, 0], [0.2, 0, 0]]),  # coincident
        np.array([[np.nan, 0.0, 0.0], [0.05, 0, 0], [0.1, 0, 0], [0.2, 0, 0]]),
        np.zeros((6, 2)),
    ],
)
def test_unusable_frames_raise(markers):
    with pytest.raises(MocapError):
        estimate_configuration(markers)


def test_replay_source_returns_frames_in_order_then_nothing():
    frames = [_motive_markers(np.array([0.1 * i, 0.0, 0.0, 0.0, 0.0])) for i in range(3)]
    source = ReplayMarkerSource(frames)
    for frame in frames:
        np.testing.assert_array_equal(source.poll(), frame)
    assert source.poll() is None


# These markers sit at known places along the bridge (fractions of its length, head -> tail).
_FRACTIONS = np.array([0.0, 1 / 6, 1 / 3, 2 / 3, 5 / 6, 1.0])


@pytest.mark.parametrize("seed", range(3))
def test_the_two_arc_refinement_removes_the_spline_bias_when_the_layout_is_known(seed):
    # Curvature jumps up to the chain limits, where the spline alone is off by up to 2 1/m.
    for q in _random_configurations(20, 2 * ROBOT.curvature_limit_per_m, 700 + seed):
        markers = _motive_markers(q)
        refined = estimate_configuration(markers, arc_fractions=_FRACTIONS, robot=ROBOT)
        assert np.all(_error(refined, q) < [1e-7, 1e-7, 1e-5, 1e-3, 1e-3]), (q, refined)


def test_the_refinement_with_marker_noise_beats_the_spline_at_a_curvature_jump():
    q = np.array([0.1, -0.2, 0.7, 12.0, -8.0])
    rng = np.random.default_rng(5)
    spline, refined = [], []
    for _ in range(40):
        noisy = _motive_markers(q) + rng.normal(0.0, 2e-4, (6, 3))  # 0.2 mm per coordinate
        spline.append(_error(estimate_configuration(noisy), q))
        refined.append(
            _error(estimate_configuration(noisy, arc_fractions=_FRACTIONS, robot=ROBOT), q)
        )
    spline, refined = np.mean(spline, axis=0), np.mean(refined, axis=0)
    assert refined[2] < 0.5 * spline[2] and np.all(refined[3:] < 0.5 * spline[3:])


def test_a_layout_that_does_not_match_the_markers_is_a_mocap_error():
    with pytest.raises(MocapError, match="layout"):
        estimate_configuration(
            _motive_markers(np.zeros(5)), arc_fractions=[0.0, 0.5, 1.0], robot=ROBOT
        )
