"""VmmpTrajectorySource alone: fixed inputs, periodic updates, outputs read back."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from twosr_drake.errors import ConfigError
from twosr_drake.params import Params, load_params
from twosr_drake.planning.keyconfigs import interpolate_key_configurations
from twosr_drake.systems.vmmp_source import VmmpTrajectorySource

KEYS = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0, 0.0, 0.0],  # 0.1 m = 2 steps of 0.05 m
        [0.1, 0.0, 0.0, 8.0, -8.0],
    ]
)  # 8 1/m = 2 steps of 4 1/m
WAYPOINTS = interpolate_key_configurations(KEYS, params=Params())


def outputs(source, context):
    reference = source.GetOutputPort("reference_configuration").Eval(context)
    complete = source.GetOutputPort("plan_complete").Eval(context)[0]
    index = source.GetOutputPort("waypoint_index").Eval(context)[0]
    return reference, complete, int(index)


def step(source, context, reached):
    source.get_input_port().FixValue(context, [float(reached)])
    context.SetDiscreteState(source.EvalUniquePeriodicDiscreteUpdate(context))


def test_waypoints_are_emitted_as_given():
    source = VmmpTrajectorySource(WAYPOINTS, Params())
    expected = np.array(
        [
            [0.0, 0, 0, 0, 0],
            [0.05, 0, 0, 0, 0],
            [0.1, 0, 0, 0, 0],
            [0.1, 0, 0, 4.0, -4.0],
            [0.1, 0, 0, 8.0, -8.0],
        ]
    )
    np.testing.assert_allclose(source.waypoints, expected, atol=1e-12)


def test_advances_on_rising_target_reached_only():
    source = VmmpTrajectorySource(WAYPOINTS, Params())
    context = source.CreateDefaultContext()
    reference, complete, index = outputs(source, context)
    np.testing.assert_allclose(reference, KEYS[0])
    assert (complete, index) == (0.0, 0)

    step(source, context, 0)
    assert outputs(source, context)[2] == 0
    step(source, context, 1)  # rising edge
    reference, complete, index = outputs(source, context)
    assert index == 1 and complete == 0.0
    np.testing.assert_allclose(reference, [0.05, 0, 0, 0, 0], atol=1e-12)
    step(source, context, 1)  # held high: no advance
    step(source, context, 1)
    assert outputs(source, context)[2] == 1
    for _ in range(4):  # four more arrivals reach past the last of five waypoints
        step(source, context, 0)
        step(source, context, 1)
    reference, complete, index = outputs(source, context)
    assert complete == 1.0 and index == 5
    np.testing.assert_allclose(reference, KEYS[-1], atol=1e-12)  # holds the last waypoint
    step(source, context, 0)
    step(source, context, 1)
    assert outputs(source, context)[1:] == (1.0, 5)


def test_outputs_do_not_feed_through():
    source = VmmpTrajectorySource(WAYPOINTS, Params())
    for name in ("reference_configuration", "plan_complete", "waypoint_index"):
        assert not source.HasDirectFeedthrough(0, source.GetOutputPort(name).get_index())


def test_simulator_samples_at_the_update_period():
    params = Params()
    period = params.planning.source.update_period_s
    source = VmmpTrajectorySource(WAYPOINTS, params)
    simulator = Simulator(source)
    context = simulator.get_mutable_context()
    source.get_input_port().FixValue(context, [1.0])
    simulator.AdvanceTo(2.5 * period)  # updates at 0, 1, 2 periods: one rising edge at 0
    assert outputs(source, context)[2] == 1
    source.get_input_port().FixValue(context, [0.0])
    simulator.AdvanceTo(3.5 * period)
    source.get_input_port().FixValue(context, [1.0])
    simulator.AdvanceTo(4.5 * period)
    reference, _, index = outputs(source, context)
    assert index == 2
    np.testing.assert_allclose(reference, [0.1, 0, 0, 0, 0], atol=1e-12)


def test_a_waypoint_already_reached_does_not_stall_the_plan():
    """Two waypoints within the arrival tolerance: target_reached never falls between them."""
    params = Params()
    close = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [0.01, 0.0, 0.0, 3.0, 0.0], [0.02, 0, 0, 3.0, 0]])
    source = VmmpTrajectorySource(close, params)
    simulator = Simulator(source)
    context = simulator.get_mutable_context()
    source.get_input_port().FixValue(context, [1.0])
    period, settle = params.planning.source.update_period_s, params.planning.source.settle_s
    simulator.AdvanceTo(0.5 * period)  # the edge at t = 0 advances once
    assert outputs(source, context)[2] == 1
    simulator.AdvanceTo(
        settle - 0.5 * period
    )  # still high, but the controller's answer may be stale
    assert outputs(source, context)[2] == 1
    simulator.AdvanceTo(settle + 0.5 * period)  # high for the settle time: the next one was reached
    assert outputs(source, context)[2] == 2
    simulator.AdvanceTo(3 * settle)
    reference, complete, index = outputs(source, context)
    assert (complete, index) == (1.0, 3)
    np.testing.assert_allclose(reference, close[-1])


def test_settle_time_must_exceed_two_control_periods():
    with pytest.raises(ConfigError, match="planning.source.settle_s"):
        load_params(data="planning: {source: {settle_s: 0.15}}")


def test_leg_start_tolerances_and_speed_follow_the_current_waypoint():
    tolerances = np.column_stack(
        [
            np.linspace(0.01, 0.005, len(WAYPOINTS)),
            np.full(len(WAYPOINTS), 0.03),
            np.full(len(WAYPOINTS), 0.5),
            np.linspace(1.0, 0.4, len(WAYPOINTS)),
        ]
    )
    source = VmmpTrajectorySource(WAYPOINTS, Params(), tolerances=tolerances)
    context = source.CreateDefaultContext()
    for index in range(len(WAYPOINTS)):
        context.get_mutable_discrete_state(0).SetFromVector([float(index)])
        np.testing.assert_array_equal(
            source.GetOutputPort("leg_start").Eval(context), WAYPOINTS[max(index - 1, 0)]
        )
        np.testing.assert_array_equal(
            source.GetOutputPort("tolerances").Eval(context), tolerances[index, :3]
        )
        assert source.GetOutputPort("speed_fraction").Eval(context)[0] == tolerances[index, 3]
    # Without a plan's tolerances every waypoint gets the loose ones at full speed: the
    # controller's (a plan's stops get tighter ones, control.tracking.local_tolerances).
    default = VmmpTrajectorySource(WAYPOINTS, Params()).tolerances
    control = Params().control
    assert np.allclose(
        default[:, :3],
        [control.position_tolerance_m, control.angle_tolerance_rad, control.shape_tolerance_per_m],
    )
    assert np.allclose(default[:, 3], 1.0)
    with pytest.raises(ValueError, match="tolerances must be"):
        VmmpTrajectorySource(WAYPOINTS, Params(), tolerances=tolerances[:, :3])
