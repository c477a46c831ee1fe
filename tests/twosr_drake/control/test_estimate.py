"""The controllers' curvature estimate (twosr_drake.control.estimate)."""

import numpy as np
import pytest

from twosr_drake.control.estimate import MOVE_SIGMAS, commanded_move_per_m, estimate_update
from twosr_drake.kinematics import StiffnessMode, curvature_rate_gain
from twosr_drake.params import Params


def test_without_noise_the_estimate_is_the_sample_bit_for_bit():
    sample = np.array([0.1 + 0.2, 17.890000000000001])
    estimate, variance = estimate_update([3.0, -2.0], [0.25, 0.25], sample, [0.0, 5.0], 0.0)
    assert np.array_equal(estimate, sample) and estimate is not sample
    assert np.array_equal(variance, [0.0, 0.0])


def test_a_still_shape_is_the_mean_of_its_samples():
    # Independent check: with no move the estimate started at the first sample is the samples'
    # running mean (numpy's), its variance std^2 / n.
    std = 0.5
    samples = np.random.default_rng(11).normal([12.0, -4.0], std, (40, 2))
    estimate, variance = samples[0], np.full(2, std**2)
    for n, sample in enumerate(samples[1:], start=2):
        estimate, variance = estimate_update(estimate, variance, sample, [0.0, 0.0], std)
        np.testing.assert_allclose(estimate, samples[:n].mean(axis=0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(variance, std**2 / n, rtol=1e-12)


def test_a_moving_shape_follows_its_samples():
    # A move far above the noise: the gain is near 1 (no lag); a move of the noise's size
    # weighs the sample and the prediction by their variances.
    std = 0.5
    estimate, variance = estimate_update([5.0, 5.0], [0.01, 0.01], [7.0, 5.4], [10.0, 0.5], std)
    assert estimate[0] == pytest.approx(7.0, abs=0.01)
    gain = (0.01 + 0.25) / (0.01 + 0.25 + 0.25)
    assert estimate[1] == pytest.approx(5.0 + gain * 0.4, rel=1e-12)
    assert variance[1] == pytest.approx((1.0 - gain) * 0.26, rel=1e-12)


def test_a_sample_the_commands_cannot_explain_restarts_the_estimate():
    std, variance = 0.5, 0.01
    spread = MOVE_SIGMAS * np.sqrt(variance + std**2)
    inside = 10.0 + 0.99 * spread
    outside = 10.0 + 1.01 * spread
    estimate, after = estimate_update([10.0, 10.0], [variance] * 2, [inside, outside], [0, 0], std)
    assert estimate[0] < inside - 0.9 * (inside - 10.0)  # weighed (gain about 0.04)
    assert estimate[1] == outside and after[1] == std**2  # restarted at the sample


def test_mode_11_bounds_the_move_by_each_lu_alone():
    # Equal LU speeds in mode 11 cancel in the model's curvature rate (K_3 (v2 - v1), paper
    # eq. 9) but not on a robot that achieves a different share of each: the bound is
    # K_3(kappa) (|v1| + |v2|) per second, from the kinematics' own gain.
    robot = Params().robot
    q = np.array([0.0, 0.0, 0.3, 17.0, 16.0])
    u = np.array([0.0, 0.0, 0.0, 0.04, 0.04])
    period = 0.21
    move = commanded_move_per_m(q, u, StiffnessMode.BOTH_SOFT, period, robot)
    for j in range(2):
        gain = curvature_rate_gain(q[3 + j], 3, robot)
        assert move[j] == pytest.approx(gain * 0.08 * period, rel=1e-9)
    # Rigid: the curvatures cannot move whatever the wheels do.
    rigid = commanded_move_per_m(q, [0.09, 0.07, 0.7, 0, 0], StiffnessMode.RIGID, period, robot)
    assert np.array_equal(rigid, [0.0, 0.0])
