"""The Motion & Morphology supervisor's decisions (twosr_drake.control.supervisor)."""

import dataclasses as dc
import math

import numpy as np
import pytest

from twosr_drake.control.estimate import estimate_update
from twosr_drake.control.supervisor import (
    ESTIMATE_SIGMAS,
    Phase,
    Supervisor,
    shape_estimate_band,
    shape_estimate_gain,
)
from twosr_drake.params import Params

RIGID, HEAD, TAIL, BOTH = [0, 0], [1, 0], [0, 1], [1, 1]


def make(strategy="auto", **overrides):
    params = Params()
    params.control = dc.replace(params.control, shape_strategy=strategy, **overrides)
    return Supervisor(params.robot, params.control), params.control


def step(sup, memory, q, goal, believed, in_transition=False, t=0.0, std=(0.0, 0.0)):
    return sup.step(
        memory, t, np.asarray(q, float), np.asarray(goal, float), believed, in_transition, std
    )


def test_pose_only_target_moves_rigid_without_requests():
    sup, _ = make()
    goal = [0.3, -0.1, 1.0, 2.0, -3.0]  # curvature errors 2 and 3: below dkappa_min = 4
    memory, cmd = step(sup, sup.initial_state(), [0, 0, 0, 0, 0], goal, RIGID)
    np.testing.assert_array_equal(cmd.stiffness_request, [0, 0])
    np.testing.assert_array_equal(cmd.mode, RIGID)
    np.testing.assert_allclose(cmd.reference[:3], goal[:3])
    assert not cmd.hold and not cmd.target_reached and cmd.phase == Phase.MOVE


def test_target_reached_uses_the_stated_tolerances():
    sup, c = make()
    goal = np.array([0.3, -0.1, 1.0, 8.0, -3.0])
    near = goal + [
        0.9 * c.position_tolerance_m,
        0,
        0.9 * c.angle_tolerance_rad,
        -0.9 * c.dkappa_min_per_m,
        0.9 * c.dkappa_min_per_m,
    ]
    _, cmd = step(sup, sup.initial_state(), near, goal, RIGID)
    assert cmd.target_reached and cmd.phase == Phase.REACHED
    for offset in (
        [1.1 * c.position_tolerance_m, 0, 0, 0, 0],
        [0, 0, 1.1 * c.angle_tolerance_rad, 0, 0],
    ):
        _, cmd = step(sup, sup.initial_state(), goal + offset, goal, RIGID)
        assert not cmd.target_reached


def test_target_reached_across_the_angle_wrap():
    sup, _ = make()
    _, cmd = step(
        sup, sup.initial_state(), [0, 0, -math.pi + 0.01, 0, 0], [0, 0, math.pi - 0.01, 0, 0], RIGID
    )
    assert cmd.target_reached


def test_softens_only_past_dkappa_min():
    sup, c = make()
    _, cmd = step(
        sup, sup.initial_state(), np.zeros(5), [0, 0, 0, c.dkappa_min_per_m - 0.1, 0], RIGID
    )
    np.testing.assert_array_equal(cmd.stiffness_request, [0, 0])
    memory, cmd = step(
        sup, sup.initial_state(), np.zeros(5), [0, 0, 0, c.dkappa_min_per_m + 0.1, 0], RIGID
    )
    np.testing.assert_array_equal(cmd.stiffness_request, [1, 0])
    assert cmd.hold and cmd.phase == Phase.TRANSITION


def test_full_cycle_melt_shape_solidify_move():
    sup, c = make()
    goal = [0.2, 0.0, 0.0, 10.0, 0.0]
    q = np.zeros(5)
    memory, cmd = step(sup, sup.initial_state(), q, goal, RIGID)
    # the FSM is melting: still rigid, transition in progress -> keep requesting, hold
    memory, cmd = step(sup, memory, q, goal, RIGID, in_transition=True, t=1.0)
    np.testing.assert_array_equal(cmd.stiffness_request, [1, 0])
    assert cmd.hold
    # flexible: shape with the soft MPC, pose held where shaping began
    memory, cmd = step(sup, memory, q, goal, HEAD, t=40.0)
    np.testing.assert_array_equal(cmd.stiffness_request, [0, 0])
    np.testing.assert_array_equal(cmd.mode, HEAD)
    np.testing.assert_allclose(cmd.reference, [0, 0, 0, 10.0, 0.0])
    assert not cmd.hold and cmd.phase == Phase.SHAPE
    # a shape error between shape_tolerance and dkappa_min keeps shaping
    shaped = np.array([0, 0, 0, 10.0 - 2.0, 0])
    memory, cmd = step(sup, memory, shaped, goal, HEAD, t=41.0)
    assert cmd.phase == Phase.SHAPE
    # within shape_tolerance: solidify, hold
    shaped[3] = 10.0 - 0.5 * c.shape_tolerance_per_m
    memory, cmd = step(sup, memory, shaped, goal, HEAD, t=42.0)
    np.testing.assert_array_equal(cmd.stiffness_request, [-1, 0])
    assert cmd.hold
    memory, cmd = step(sup, memory, shaped, goal, HEAD, in_transition=True, t=50.0)
    np.testing.assert_array_equal(cmd.stiffness_request, [-1, 0])
    # rigid again: the rigid MPC drives to the goal pose
    memory, cmd = step(sup, memory, shaped, goal, RIGID, t=100.0)
    np.testing.assert_array_equal(cmd.stiffness_request, [0, 0])
    assert cmd.phase == Phase.MOVE and not cmd.hold
    np.testing.assert_allclose(cmd.reference[:3], goal[:3])


def test_transition_in_progress_always_holds():
    sup, _ = make()
    _, cmd = step(
        sup, sup.initial_state(), np.zeros(5), [0.3, 0, 0, 0, 0], RIGID, in_transition=True
    )
    assert cmd.hold and not cmd.target_reached


@pytest.mark.parametrize(
    "strategy,goal,expected",
    [
        ("sequential", [0, 0, 0, 8.0, 12.0], [0, 1]),  # the larger error first
        ("sequential", [0, 0, 0, -12.0, 8.0], [1, 0]),
        ("pipelined", [0, 0, 0, 8.0, 12.0], [0, 1]),
        ("simultaneous", [0, 0, 0, 8.0, -12.0], [1, 1]),
        ("auto", [0, 0, 0, 8.0, 8.0], [1, 1]),  # from a straight robot mode 11 keeps k1 = k2
        ("auto", [0, 0, 0, 8.0, -8.0], [1, 0]),  # off mode 11's curve: one at a time
        # Mode 11 would leave k2 2.5 1/m off: within dkappa_min (never reshaped again) but past
        # the shape tolerance, so one at a time, the larger error first.
        ("auto", [0, 0, 0, 8.0, 10.5], [0, 1]),
    ],
)
def test_which_segments_to_soften(strategy, goal, expected):
    sup, _ = make(strategy)
    _, cmd = step(sup, sup.initial_state(), np.zeros(5), goal, RIGID)
    np.testing.assert_array_equal(cmd.stiffness_request, expected)


@pytest.mark.parametrize("strategy,expected", [("sequential", [-1, 0]), ("pipelined", [-1, 1])])
def test_pipelined_melts_the_next_segment_while_the_first_solidifies(strategy, expected):
    sup, _ = make(strategy)
    goal = [0, 0, 0, 12.0, 8.0]
    memory, _ = step(sup, sup.initial_state(), np.zeros(5), goal, RIGID)
    memory, _ = step(sup, memory, np.zeros(5), goal, HEAD, t=40.0)
    memory, cmd = step(sup, memory, [0, 0, 0, 12.0, 0.0], goal, HEAD, t=45.0)
    np.testing.assert_array_equal(cmd.stiffness_request, expected)


def test_stalled_mode11_keeps_acceptable_segments_and_continues_with_the_rest():
    sup, c = make("simultaneous")
    goal = [0, 0, 0, 10.0, -10.0]
    memory, _ = step(sup, sup.initial_state(), np.zeros(5), goal, RIGID)
    stuck = [0, 0, 0, 7.0, 2.0]  # k1 within dkappa_min, k2 not; no progress from here on
    memory, cmd = step(sup, memory, stuck, goal, BOTH, t=50.0)
    assert cmd.phase == Phase.SHAPE
    memory, cmd = step(sup, memory, stuck, goal, BOTH, t=50.0 + 0.5 * c.shape_stall_s)
    assert cmd.phase == Phase.SHAPE
    memory, cmd = step(sup, memory, stuck, goal, BOTH, t=50.0 + 1.5 * c.shape_stall_s)
    np.testing.assert_array_equal(cmd.stiffness_request, [-1, 0])
    assert cmd.hold


def test_a_stalled_mode11_keeps_only_segments_within_the_shape_tolerance():
    sup, c = make("simultaneous")
    goal = [0, 0, 0, 10.0, 10.0]
    memory, _ = step(sup, sup.initial_state(), np.zeros(5), goal, RIGID)
    stuck = [0, 0, 0, 8.0, 9.5]  # k1 2 off: within dkappa_min but past the shape tolerance
    assert c.shape_tolerance_per_m < 2.0 < c.dkappa_min_per_m and 0.5 < c.shape_tolerance_per_m
    memory, _ = step(sup, memory, stuck, goal, BOTH, t=50.0)
    memory, cmd = step(sup, memory, stuck, goal, BOTH, t=50.0 + 1.5 * c.shape_stall_s)
    # k2 solidifies, k1 stays soft and goes on alone.
    np.testing.assert_array_equal(cmd.stiffness_request, [0, -1])


def test_stall_clock_restarts_after_a_transition():
    sup, c = make("pipelined")
    goal = [0, 0, 0, 12.0, 8.0]
    memory, _ = step(sup, sup.initial_state(), np.zeros(5), goal, RIGID)
    memory, _ = step(sup, memory, np.zeros(5), goal, RIGID, in_transition=True, t=10.0)
    # the first shaping update comes long after the request: it must not count as a stall
    memory, cmd = step(sup, memory, np.zeros(5), goal, HEAD, t=10.0 + 10 * c.shape_stall_s)
    assert cmd.phase == Phase.SHAPE and not cmd.hold


def test_goal_curvature_beyond_the_chain_limit_is_clipped():
    sup, _ = make()
    limit = Params().robot.curvature_limit_per_m
    memory, _ = step(sup, sup.initial_state(), np.zeros(5), [0, 0, 0, 50.0, 0], RIGID)
    _, cmd = step(sup, memory, np.zeros(5), [0, 0, 0, 50.0, 0], HEAD, t=40.0)
    assert cmd.reference[3] == pytest.approx(limit)


def test_shape_estimate_without_noise_judges_each_sample_on_the_whole_tolerance():
    assert shape_estimate_gain(0.0, 0.3) == 1.0
    assert shape_estimate_band(0.0, 0.3) == 0.3


def test_shape_estimate_noise_takes_half_the_tolerance():
    # Independent check: run the filter x <- x + a (z - x) on seeded N(0, s) samples of a
    # still shape and compare the estimate's spread with the half tolerance it is made for.
    std, tolerance = 0.5, 0.3
    gain = shape_estimate_gain(std, tolerance)
    assert 0.0 < gain < 1.0
    samples = np.random.default_rng(7).normal(0.0, std, 200_000)
    estimate, spread = 0.0, []
    for z in samples:
        estimate += gain * (z - estimate)
        spread.append(estimate)
    measured_std = float(np.std(spread[1000:]))
    assert ESTIMATE_SIGMAS * measured_std == pytest.approx(tolerance / 2.0, rel=0.03)
    assert shape_estimate_band(std, tolerance) == pytest.approx(tolerance / 2.0, rel=1e-12)
    # Samples already that precise: each judged alone, the band the tolerance less their noise.
    assert shape_estimate_gain(0.01, 1.0) == 1.0
    assert shape_estimate_band(0.01, 1.0) == pytest.approx(1.0 - ESTIMATE_SIGMAS * 0.01)


def _shaping_memory(sup, goal):
    """Memory of a supervisor that has melted the head and starts shaping at t = 40 s."""
    q = np.zeros(5)
    memory, _ = step(sup, sup.initial_state(), q, goal, RIGID)
    memory, _ = step(sup, memory, q, goal, RIGID, in_transition=True, t=1.0)
    return memory


def test_a_noisy_sample_inside_the_tolerance_does_not_solidify_a_shape_outside_it():
    # Fixed noisy inputs: the head truly 1.5 tolerances short of its goal and still bending
    # (0.6 1/m per period), the measurement noise 0.5 1/m; one sample lands inside the
    # tolerance (+1.6 std). The supervisor gets the controllers' estimate of the samples
    # (control.estimate) with its standard deviation.
    goal = [0.0, 0.0, 0.0, 10.0, 0.0]
    tolerance, std = 1.0, 0.5
    true_kappa = 10.0 - 1.5 * tolerance
    lucky = [0, 0, 0, true_kappa + 0.8, 0]  # error 0.7 < tolerance
    noiseless, _ = make(shape_tolerance_per_m=tolerance)
    memory = _shaping_memory(noiseless, goal)
    memory, cmd = step(noiseless, memory, [0, 0, 0, true_kappa, 0], goal, HEAD, t=40.0)
    memory, cmd = step(noiseless, memory, lucky, goal, HEAD, t=40.2)
    np.testing.assert_array_equal(cmd.stiffness_request, [-1, 0])  # the single-sample rule
    noisy, _ = make(shape_tolerance_per_m=tolerance, curvature_measurement_std_per_m=std)
    memory = _shaping_memory(noisy, goal)
    estimate, variance = np.array([true_kappa - 0.6, 0.0]), np.full(2, std**2)
    for t, sample in ((40.0, [0, 0, 0, true_kappa, 0]), (40.2, lucky)):
        estimate, variance = estimate_update(estimate, variance, sample[3:], [0.6, 0.0], std)
        q = np.r_[0.0, 0.0, 0.0, estimate]
        memory, cmd = step(noisy, memory, q, goal, HEAD, t=t, std=np.sqrt(variance))
    np.testing.assert_array_equal(cmd.stiffness_request, [0, 0])
    assert cmd.phase == Phase.SHAPE


def test_a_noisy_shape_at_its_goal_solidifies_within_the_tolerance():
    # The head truly at its goal, held still (the estimate averages), seeded N(0, 0.5)
    # samples: the supervisor solidifies, and the estimate it decided on is inside the band
    # and sure to ESTIMATE_SIGMAS within the whole tolerance.
    goal = [0.0, 0.0, 0.0, 10.0, 0.0]
    tolerance, std = 0.3, 0.5
    sup, _ = make(shape_tolerance_per_m=tolerance, curvature_measurement_std_per_m=std)
    memory = _shaping_memory(sup, goal)
    noise = np.random.default_rng(3).normal(0.0, std, 2000)
    estimate, variance = np.array([10.0 + noise[0], 0.0]), np.full(2, std**2)
    for k, n in enumerate(noise[1:]):
        estimate, variance = estimate_update(estimate, variance, [10.0 + n, 0.0], [0, 0], std)
        q = np.r_[0.0, 0.0, 0.0, estimate]
        memory, cmd = step(sup, memory, q, goal, HEAD, t=40.0 + 0.21 * k, std=np.sqrt(variance))
        if cmd.stiffness_request[0] < 0:
            break
    else:
        pytest.fail("never solidified")
    assert abs(estimate[0] - 10.0) <= shape_estimate_band(std, tolerance)
    assert abs(estimate[0] - 10.0) + ESTIMATE_SIGMAS * np.sqrt(variance[0]) <= tolerance


def test_a_shape_in_the_band_but_not_sure_is_measured_with_the_wheels_held():
    # The estimate within the band, its deviation too large to be sure: the wheels are held
    # (the MPC does not move the shape on the noise) and the phase stays SHAPE, however long
    # the measuring takes (it is not a stall); once sure, the head solidifies.
    goal = [0.0, 0.0, 0.0, 10.0, 0.0]
    tolerance, std = 0.3, 0.5
    sup, c = make(shape_tolerance_per_m=tolerance, curvature_measurement_std_per_m=std)
    memory = _shaping_memory(sup, goal)
    q = [0, 0, 0, 10.05, 0]  # error 0.05, in the band (0.15)
    for k in range(int(6 * c.shape_stall_s / c.control_period_s)):  # six stall times
        t = 40.0 + k * c.control_period_s
        memory, cmd = step(sup, memory, q, goal, HEAD, t=t, std=(0.2, 0.0))
        assert cmd.hold and cmd.phase == Phase.SHAPE
        np.testing.assert_array_equal(cmd.stiffness_request, [0, 0])
    memory, cmd = step(sup, memory, q, goal, HEAD, t=t + 0.21, std=(0.1, 0.0))
    np.testing.assert_array_equal(cmd.stiffness_request, [-1, 0])
    # Outside the band the MPC shapes (no hold) whatever the deviation.
    memory = _shaping_memory(sup, goal)
    _, cmd = step(sup, memory, [0, 0, 0, 9.7, 0], goal, HEAD, t=40.0, std=(0.2, 0.0))
    assert not cmd.hold and cmd.phase == Phase.SHAPE
    # Shaping about the target without progress, measuring between: the measuring stops the
    # stall clock but does not restart it, so shape_stall_s of shaping ends the phase (the
    # head, within the tolerance, solidifies).
    memory = _shaping_memory(sup, goal)
    t, shaped_s = 40.0, 0.0
    while True:
        for q, std in (([0, 0, 0, 9.8, 0], (0.2, 0.0)), ([0, 0, 0, 10.05, 0], (0.2, 0.0))):
            memory, cmd = step(sup, memory, q, goal, HEAD, t=t, std=std)
            if cmd.stiffness_request[0] < 0:
                break
            shaped_s += c.control_period_s if not cmd.hold else 0.0
            t += c.control_period_s
        else:
            assert shaped_s <= c.shape_stall_s + c.control_period_s
            continue
        break
    assert shaped_s == pytest.approx(c.shape_stall_s, abs=2 * c.control_period_s)
