"""Numeric parameters of each LeafSystem alone: a context's numbers decide its calculations,
the same as a system built with those numbers as its defaults, and other contexts keep theirs."""

import dataclasses as dc

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from twosr_drake import thermal
from twosr_drake.control.mpc import ModeSwitchedMpc
from twosr_drake.noise import NoiseParams
from twosr_drake.params import Params, StiffnessFSMParams, ThermalParams
from twosr_drake.systems.mm_controller import MotionMorphologyController
from twosr_drake.systems.mocap_sensor import MocapSensor
from twosr_drake.systems.mpc import ModeSwitchedMPC
from twosr_drake.systems.stiffness_fsm import StiffnessFSM
from twosr_drake.systems.thermal_bridge import ThermalBridge


def _other_thermal() -> ThermalParams:
    other = ThermalParams(ambient_degC=25.0, supply_voltage_V=6.0)
    other.segments[0] = dc.replace(other.segments[0], heat_capacity_J_per_K=7.0, latent_heat_J=20.0)
    other.segments[1] = dc.replace(other.segments[1], loss_conductance_W_per_K=0.05)
    return other


def test_thermal_bridge_context_with_other_physics_follows_the_energy_balance_of_those():
    nominal, other = ThermalParams(), _other_thermal()
    bridge = ThermalBridge(nominal)
    a, b = bridge.CreateDefaultContext(), bridge.CreateDefaultContext()
    bridge.set_thermal_params(b, other)
    assert bridge.thermal_params(b) == other and bridge.thermal_params(a) == nominal
    # a new bridge's equilibrium at the other ambient, with the other latent heat
    np.testing.assert_allclose(bridge.GetOutputPort("sensor_temperature").Eval(b), [25.0, 25.0])
    for context in (a, b):
        bridge.set_temperatures(context, [62.0, 70.0])
        bridge.GetInputPort("heater_duty").FixValue(context, [1.0, 0.3])
    x = b.get_continuous_state_vector().CopyToVector()
    expected = [
        thermal.time_derivatives(seg, other, x[i], x[2 + i], duty)
        for i, (seg, duty) in enumerate(zip(other.segments, (1.0, 0.3)))
    ]
    np.testing.assert_allclose(
        bridge.EvalTimeDerivatives(b).CopyToVector(),
        [expected[0][0], expected[1][0], expected[0][1], expected[1][1]],
    )
    # bit for bit what a bridge built with those numbers computes
    own = ThermalBridge(other)
    context = own.CreateDefaultContext()
    own.set_temperatures(context, [62.0, 70.0])
    own.GetInputPort("heater_duty").FixValue(context, [1.0, 0.3])
    np.testing.assert_array_equal(
        bridge.EvalTimeDerivatives(b).CopyToVector(),
        own.EvalTimeDerivatives(context).CopyToVector(),
    )
    assert not np.allclose(
        bridge.EvalTimeDerivatives(a).CopyToVector(), bridge.EvalTimeDerivatives(b).CopyToVector()
    )
    # melting at full duty: the phase flips where the context's latent heat says, as in the
    # bridge built with those numbers, and not where the nominal bridge flips
    flips = []
    for system, ctx in ((bridge, b), (own, context), (bridge, a)):
        system.set_temperatures(ctx, [55.0, 55.0])
        system.GetInputPort("heater_duty").FixValue(ctx, [1.0, 1.0])
        ctx.SetAccuracy(1e-6)
        simulator = Simulator(system, ctx)
        t = 0.0
        while system.GetOutputPort("stiffness").Eval(ctx)[0] < 0.5:
            t += 0.5
            simulator.AdvanceTo(t)
        flips.append((t, ctx.get_continuous_state_vector().CopyToVector()))
    assert flips[0][0] == flips[1][0] and np.array_equal(flips[0][1], flips[1][1])
    assert flips[2][0] != flips[0][0]


def test_fsm_context_thresholds_decide_its_belief():
    # The readings teleport: the monitor's residual and jump bounds are opened wide.
    blind = dict(observer_residual_bound_K=1e3, sensor_resolution_K=100.0)
    fsm = StiffnessFSM(StiffnessFSMParams(**blind))
    low, high = fsm.CreateDefaultContext(), fsm.CreateDefaultContext()
    fsm.set_fsm_params(high, StiffnessFSMParams(**blind, melt_threshold_degC=64.0))
    for context in (low, high):
        fsm.GetInputPort("stiffness_request").FixValue(context, [1.0, 0.0])
        fsm.GetInputPort("sensor_temperature").FixValue(context, [40.0, 40.0])
        context.SetDiscreteState(fsm.EvalUniquePeriodicDiscreteUpdate(context))  # melting
        fsm.GetInputPort("sensor_temperature").FixValue(context, [63.0, 40.0])
        context.SetDiscreteState(fsm.EvalUniquePeriodicDiscreteUpdate(context))
    # 63 degC is past the default 62 degC threshold, not past 64 degC
    assert fsm.GetOutputPort("believed_stiffness").Eval(low).tolist() == [1.0, 0.0]
    assert fsm.GetOutputPort("believed_stiffness").Eval(high).tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="control_period_s"):
        fsm.set_fsm_params(low, StiffnessFSMParams(control_period_s=0.2))


def _solve(mpc, context, q, ref):
    mpc.GetInputPort("configuration").FixValue(context, q)
    mpc.GetInputPort("reference_configuration").FixValue(context, ref)
    mpc.GetInputPort("mode").FixValue(context, [0.0, 0.0])
    context.SetDiscreteState(mpc.EvalUniquePeriodicDiscreteUpdate(context))
    return mpc.GetOutputPort("velocity_command").Eval(context).copy()


def test_mpc_context_weights_and_limits_are_solved_in_the_programs_built_once():
    nominal = Params()
    other = Params()
    other.control.rigid_state_weights = [40.0, 1.0, 2.0, 0.0, 0.0]
    other.control.rigid_velocity_limits = [0.03, 0.07, 0.7]
    mpc = ModeSwitchedMPC(nominal)
    programs = {mode: program.prog for mode, program in mpc.controller.programs.items()}
    a, b = mpc.CreateDefaultContext(), mpc.CreateDefaultContext()
    mpc.set_mpc_params(b, other.control)
    q, ref = np.zeros(5), np.array([0.3, 0.2, 0.0, 0.0, 0.0])
    u_a, u_b = _solve(mpc, a, q, ref), _solve(mpc, b, q, ref)
    # the other context's limit holds, and its x weight turns the command toward x
    assert abs(u_b[0]) <= 0.03 + 1e-12 < abs(u_a[0])
    # the same command as an MPC built with those numbers, in both orders of solving
    own = ModeSwitchedMPC(other)
    np.testing.assert_array_equal(u_b, _solve(own, own.CreateDefaultContext(), q, ref))
    np.testing.assert_array_equal(u_a, _solve(mpc, mpc.CreateDefaultContext(), q, ref))
    assert mpc.mpc_params(b).rigid_velocity_limits == [0.03, 0.07, 0.7]
    assert {mode: p.prog for mode, p in mpc.controller.programs.items()} == programs
    # the controller object alone: the same numbers passed per call
    alone = ModeSwitchedMpc(nominal.robot, nominal.control)
    np.testing.assert_array_equal(alone.solve(q, ref, [0, 0], control=other.control).command, u_b)


def test_supervisor_context_tolerance_decides_target_reached():
    mm = MotionMorphologyController(Params())
    loose_control = dc.replace(Params().control, position_tolerance_m=0.05)
    tight, loose = mm.CreateDefaultContext(), mm.CreateDefaultContext()
    mm.set_supervisor_params(loose, loose_control)
    for context in (tight, loose):
        mm.GetInputPort("configuration").FixValue(context, [0.03, 0.0, 0.0, 0.0, 0.0])
        mm.GetInputPort("goal_configuration").FixValue(context, np.zeros(5))
        mm.GetInputPort("believed_stiffness").FixValue(context, [0.0, 0.0])
        mm.GetInputPort("transition_in_progress").FixValue(context, [0.0])
        context.SetDiscreteState(mm.EvalUniquePeriodicDiscreteUpdate(context))
    # 30 mm off: outside the default 18 mm tolerance, inside 50 mm
    assert mm.GetOutputPort("target_reached").Eval(tight)[0] == 0.0
    assert mm.GetOutputPort("target_reached").Eval(loose)[0] == 1.0


def test_mocap_context_noise_scales_the_draws():
    sensor = MocapSensor(NoiseParams(preset="measured"), 0.2)
    quiet, noisy = sensor.CreateDefaultContext(), sensor.CreateDefaultContext()
    sensor.set_mocap_noise(
        noisy,
        NoiseParams(preset="measured", mocap_position_std_m=0.01, mocap_dropout_probability=0.5),
    )
    for context in (quiet, noisy):
        sensor.GetInputPort("configuration").FixValue(context, np.zeros(5))
        sensor.GetInputPort("standard_normal").FixValue(context, np.ones(5))
        sensor.GetInputPort("uniform").FixValue(context, [0.3])
        context.SetDiscreteState(sensor.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_allclose(
        sensor.GetOutputPort("measured_configuration").Eval(quiet),
        [0.0005, 0.0005, 0.005, 0.5, 0.5],
    )
    # a draw of 0.3 is below the 0.5 dropout probability: the sample is lost
    np.testing.assert_array_equal(sensor.GetOutputPort("measured_configuration").Eval(noisy), 0.0)
    sensor.GetInputPort("uniform").FixValue(noisy, [0.7])
    noisy.SetDiscreteState(sensor.EvalUniquePeriodicDiscreteUpdate(noisy))
    np.testing.assert_allclose(sensor.GetOutputPort("measured_configuration").Eval(noisy)[:2], 0.01)


@pytest.mark.parametrize(
    "build, view, write, other",
    [
        (
            lambda: ThermalBridge(ThermalParams()),
            "thermal_params",
            "set_thermal_params",
            _other_thermal,
        ),
        (
            lambda: StiffnessFSM(StiffnessFSMParams()),
            "fsm_params",
            "set_fsm_params",
            lambda: dc.replace(StiffnessFSMParams(), melt_threshold_degC=70.0),
        ),
        (
            lambda: ModeSwitchedMPC(Params()),
            "mpc_params",
            "set_mpc_params",
            lambda: dc.replace(Params().control, soft_velocity_limit_m_s=0.005),
        ),
        (
            lambda: MotionMorphologyController(Params()),
            "supervisor_params",
            "set_supervisor_params",
            lambda: dc.replace(Params().control, position_tolerance_m=0.05),
        ),
    ],
    ids=["thermal_bridge", "fsm", "mpc", "mm_controller"],
)
def test_parameter_views_are_rebuilt_only_when_the_context_parameters_change(
    build, view, write, other
):
    system = build()
    a, b = system.CreateDefaultContext(), system.CreateDefaultContext()
    first = getattr(system, view)(a)
    # the same object until a parameter of that context changes: the dataclass is not rebuilt
    assert getattr(system, view)(a) is first
    getattr(system, write)(a, other())
    changed = getattr(system, view)(a)
    assert changed is not first and changed == other()
    assert getattr(system, view)(a) is changed
    # the other context keeps its view and its numbers
    assert getattr(system, view)(b) == first
