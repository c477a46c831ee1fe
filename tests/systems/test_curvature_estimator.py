"""CurvatureEstimator alone with fixed inputs, and the MPC acting on its estimate."""

import dataclasses as dc

import numpy as np
import pytest

from twosr_drake.params import Params
from twosr_drake.systems.curvature_estimator import CurvatureEstimator
from twosr_drake.systems.mpc import ModeSwitchedMPC

HEAD = [1.0, 0.0]


def noisy_params(std=0.5):
    params = Params()
    params.control = dc.replace(params.control, curvature_measurement_std_per_m=std)
    return params


def fixed(system, q, command=(0.0,) * 5, mode=HEAD, context=None):
    context = context if context is not None else system.CreateDefaultContext()
    system.GetInputPort("measured_configuration").FixValue(context, np.asarray(q, float))
    system.GetInputPort("velocity_command").FixValue(context, np.asarray(command, float))
    system.GetInputPort("mode").FixValue(context, np.asarray(mode, float))
    return context


def tick(system, context, period_s=None):
    """The outputs the controllers read at this control instant, then the instant's update;
    the context is left at the next instant."""
    q = system.GetOutputPort("estimated_configuration").Eval(context).copy()
    std = system.GetOutputPort("curvature_std").Eval(context).copy()
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    period_s = period_s if period_s is not None else Params().control.control_period_s
    context.SetTime(context.get_time() + period_s)
    return q, std


def test_without_noise_the_output_is_the_measurement():
    estimator = CurvatureEstimator(Params())
    q = np.array([0.1, -0.2, 0.3 + 1e-13, 0.1 + 0.2, 17.890000000000001])
    context = fixed(estimator, q, command=[0, 0, 0, 0.05, -0.05])
    for _ in range(3):
        out, std = tick(estimator, context)
        assert np.array_equal(out, q)
        assert np.array_equal(std, [0.0, 0.0])


def test_the_pose_passes_and_the_first_sample_starts_the_estimate():
    estimator = CurvatureEstimator(noisy_params())
    context = fixed(estimator, [0.1, -0.2, 0.3, 12.0, -3.0])
    out, std = tick(estimator, context)
    np.testing.assert_array_equal(out, [0.1, -0.2, 0.3, 12.0, -3.0])
    np.testing.assert_allclose(std, [0.5, 0.5])
    fixed(estimator, [0.2, -0.1, 0.4, 13.0, -2.0], context=context)
    out, std = tick(estimator, context)
    np.testing.assert_array_equal(out[:3], [0.2, -0.1, 0.4])
    np.testing.assert_allclose(out[3:], [12.5, -2.5])  # the two samples' mean: nothing moved
    np.testing.assert_allclose(std, [0.5 / np.sqrt(2.0)] * 2)


def test_read_after_its_update_the_estimate_holds_the_sample_once():
    # At the instant of an update, outputs read after it (a logger, a live view) are the
    # state the update wrote: one sample of std 0.5 gives std 0.5 and the sample itself,
    # not the same sample taken a second time (std 0.5 / sqrt(2)).
    estimator = CurvatureEstimator(noisy_params())
    context = fixed(estimator, [0.0, 0.0, 0.0, 12.0, -3.0])
    context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    state = context.get_discrete_state_vector().CopyToVector()
    np.testing.assert_allclose(state[2:4], [0.25, 0.25])
    np.testing.assert_allclose(estimator.GetOutputPort("curvature_std").Eval(context), [0.5, 0.5])
    fixed(estimator, [0.0, 0.0, 0.0, 13.0, -2.0], context=context)  # the next sample, same instant
    np.testing.assert_array_equal(
        estimator.GetOutputPort("estimated_configuration").Eval(context)[3:], [12.0, -3.0]
    )


def test_the_soft_mpc_on_the_estimate_commands_with_the_variance_the_estimate_predicts():
    # Independent check of the loop's point: a still, noisy head 0.1 1/m from its target (the
    # noise small enough that no command reaches the MPC's rate limit).
    # The MPC alone (fixed inputs) commands from each seed's raw n-th sample and from the
    # estimator's estimate after n samples (wheels held: no command); the soft command is
    # linear in the curvature error here, so its variance must drop by the estimate's
    # predicted factor 1 / n (the running mean of n samples).
    std, n, seeds = 0.2, 6, 400
    params = noisy_params(std)
    params.control = dc.replace(params.control, control_period_s=0.21)
    estimator, mpc = CurvatureEstimator(params), ModeSwitchedMPC(params)
    truth = np.array([0.0, 0.0, 0.0, 12.0, 0.0])
    reference = truth + [0.0, 0.0, 0.0, 0.1, 0.0]
    rng = np.random.default_rng(5)
    noiseless = mpc.controller.solve(truth, reference, HEAD).command[3]
    mpc_context = mpc.CreateDefaultContext()
    start = mpc_context.get_discrete_state().Clone()
    mpc.GetInputPort("reference_configuration").FixValue(mpc_context, reference)
    mpc.GetInputPort("mode").FixValue(mpc_context, HEAD)
    raw, estimated, reported = [], [], []
    for _ in range(seeds):
        context = fixed(estimator, truth)
        for _ in range(n):
            sample = truth + [0.0, 0.0, 0.0, std * rng.standard_normal(), 0.0]
            fixed(estimator, sample, context=context)
            q, deviation = tick(estimator, context, 0.21)
        reported.append(deviation[0])
        for source, out in ((sample, raw), (q, estimated)):
            mpc_context.SetDiscreteState(start)  # each command from rest, cold
            mpc.GetInputPort("configuration").FixValue(mpc_context, source)
            mpc_context.SetDiscreteState(mpc.EvalUniquePeriodicDiscreteUpdate(mpc_context))
            out.append(mpc.GetOutputPort("velocity_command").Eval(mpc_context)[3])
    np.testing.assert_allclose(reported, std / np.sqrt(n), rtol=1e-9)
    ratio = np.var(estimated) / np.var(raw)
    assert ratio == pytest.approx(1.0 / n, rel=0.3)  # the ratio's sampling error: 10 %
    # The estimate aims where the noiseless measurement does: its mean command is the
    # noiseless one's, within three standard errors.
    assert abs(np.mean(estimated) - noiseless) <= 3.0 * np.std(estimated) / np.sqrt(seeds)


def test_both_controllers_act_on_the_one_estimate():
    # diagrams.closed_loop wires the estimator's output to the M&M controller and the MPC,
    # and its inputs from the MPC's command and the controller's mode (no second estimate).
    from pydrake.systems.framework import DiagramBuilder

    from twosr_drake.diagrams.closed_loop import add_controllers
    from twosr_drake.systems.stiffness_fsm import StiffnessFSM

    params = noisy_params()
    builder = DiagramBuilder()
    fsm = builder.AddSystem(StiffnessFSM(params.fsm, params.thermal))
    add_controllers(builder, fsm, params)
    wired = {}
    for (to_system, to_port), (from_system, from_port) in builder.connection_map().items():
        wired[(to_system.get_name(), to_system.get_input_port(to_port).get_name())] = (
            from_system.get_name(),
            from_system.get_output_port(from_port).get_name(),
        )
    estimate = ("curvature_estimator", "estimated_configuration")
    assert wired[("mm_controller", "configuration")] == estimate
    assert wired[("mpc", "configuration")] == estimate
    assert wired[("mm_controller", "curvature_std")] == ("curvature_estimator", "curvature_std")
    assert wired[("curvature_estimator", "velocity_command")] == ("mpc", "velocity_command")
    assert wired[("curvature_estimator", "mode")] == ("mm_controller", "mode")
