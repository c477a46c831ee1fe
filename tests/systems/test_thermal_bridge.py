"""ThermalBridge alone with fixed inputs, and its witness-located phase flips."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from twosr_drake.params import ThermalParams
from twosr_drake.systems.thermal_bridge import ThermalBridge

PORTS_IN = ["heater_duty"]
PORTS_OUT = ["sensor_temperature", "alloy_temperature", "liquid_fraction", "stiffness"]


def test_ports_and_no_feedthrough():
    bridge = ThermalBridge(ThermalParams())
    assert [
        bridge.get_input_port(i).get_name() for i in range(bridge.num_input_ports())
    ] == PORTS_IN
    assert [
        bridge.get_output_port(i).get_name() for i in range(bridge.num_output_ports())
    ] == PORTS_OUT
    assert all(bridge.get_output_port(i).size() == 2 for i in range(bridge.num_output_ports()))
    assert not bridge.HasAnyDirectFeedthrough()


def test_default_state_is_rigid_at_ambient():
    bridge = ThermalBridge(ThermalParams())
    context = bridge.CreateDefaultContext()
    bridge.GetInputPort("heater_duty").FixValue(context, [0.0, 0.0])
    np.testing.assert_allclose(
        bridge.GetOutputPort("sensor_temperature").Eval(context), [20.0, 20.0]
    )
    np.testing.assert_allclose(
        bridge.GetOutputPort("alloy_temperature").Eval(context), [20.0, 20.0]
    )
    np.testing.assert_array_equal(bridge.GetOutputPort("stiffness").Eval(context), [0.0, 0.0])
    # In equilibrium at ambient with the heaters off nothing moves.
    np.testing.assert_allclose(bridge.EvalTimeDerivatives(context).CopyToVector(), 0.0, atol=1e-12)


def test_derivatives_with_fixed_duty_match_the_energy_balance():
    p = ThermalParams()
    bridge = ThermalBridge(p)
    context = bridge.CreateDefaultContext()
    bridge.set_temperatures(context, [40.0, 70.0])
    bridge.GetInputPort("heater_duty").FixValue(context, [1.0, 0.5])
    xdot = bridge.EvalTimeDerivatives(context).CopyToVector()
    one, two = p.segments
    power = 6.8**2 / 6.8
    assert xdot[0] == pytest.approx(power - one.loss_conductance_W_per_K * 20.0)
    assert xdot[1] == pytest.approx(0.5 * power - two.loss_conductance_W_per_K * 50.0)
    np.testing.assert_allclose(xdot[2:], [0.0, 0.0])  # sensor already at the alloy temperature


def test_set_temperatures_gives_a_consistent_phase():
    bridge = ThermalBridge(ThermalParams())
    context = bridge.CreateDefaultContext()
    bridge.set_temperatures(context, [61.0, 63.0])
    np.testing.assert_array_equal(bridge.GetOutputPort("stiffness").Eval(context), [0.0, 1.0])
    np.testing.assert_allclose(bridge.GetOutputPort("liquid_fraction").Eval(context), [0.0, 1.0])
    np.testing.assert_allclose(
        bridge.GetOutputPort("sensor_temperature").Eval(context), [61.0, 63.0]
    )
    np.testing.assert_allclose(
        bridge.GetOutputPort("alloy_temperature").Eval(context), [61.0, 63.0]
    )
    bridge.set_temperatures(context, 62.0)  # exactly at the melting point: solid
    np.testing.assert_array_equal(bridge.GetOutputPort("stiffness").Eval(context), [0.0, 0.0])


def _run(p, start_degC, duty, end_s, accuracy=1e-6):
    builder = DiagramBuilder()
    bridge = builder.AddSystem(ThermalBridge(p))
    source = builder.AddSystem(ConstantVectorSource(duty))
    builder.Connect(source.get_output_port(), bridge.GetInputPort("heater_duty"))
    stiffness_log = LogVectorOutput(bridge.GetOutputPort("stiffness"), builder)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    context.SetAccuracy(accuracy)
    bridge.set_temperatures(bridge.GetMyMutableContextFromRoot(context), start_degC)
    simulator.AdvanceTo(end_s)
    return stiffness_log.FindLog(context), bridge, context


def _flip_time(log, i, before):
    """Witness isolation truncates a step at the crossing; the log holds the pre-flip value there."""
    values = log.data()[i]
    last_before = np.where(values == before)[0][-1]
    assert values[last_before + 1] != before
    return log.sample_times()[last_before]


def test_melting_flip_matches_the_analytic_crossing():
    # Heater on from solid at 40 degC: the alloy heats as a first-order node to 62 degC, then
    # the plateau melts it at a constant net power. Closed form, written from the equations.
    p = ThermalParams()
    log, _, _ = _run(p, 40.0, [1.0, 1.0], 40.0)
    power = p.supply_voltage_V**2 / (p.heater_modules * p.heater_module_resistance_ohm)
    for i, seg in enumerate(p.segments):
        g, c = seg.loss_conductance_W_per_K, seg.heat_capacity_J_per_K
        t_inf = p.ambient_degC + power / g
        to_plateau = c / g * math.log((t_inf - 40.0) / (t_inf - p.melting_point_degC))
        melt = (
            p.flexible_liquid_fraction
            * seg.latent_heat_J
            / (power - g * (p.melting_point_degC - p.ambient_degC))
        )
        assert _flip_time(log, i, 0.0) == pytest.approx(to_plateau + melt, abs=1e-3)


def test_solidifying_flip_matches_the_analytic_crossing():
    # Heater off from liquid at 63 degC: liquid cooling to 62 degC, then the plateau freezes.
    p = ThermalParams()
    log, _, _ = _run(p, 63.0, [0.0, 0.0], 60.0)
    for i, seg in enumerate(p.segments):
        g, c = seg.loss_conductance_W_per_K, seg.heat_capacity_J_per_K
        to_plateau = (
            c / g * math.log((63.0 - p.ambient_degC) / (p.melting_point_degC - p.ambient_degC))
        )
        freeze = (
            (1.0 - p.rigid_liquid_fraction)
            * seg.latent_heat_J
            / (g * (p.melting_point_degC - p.ambient_degC))
        )
        assert _flip_time(log, i, 1.0) == pytest.approx(to_plateau + freeze, abs=1e-3)


def test_hysteresis_holds_the_phase_on_the_plateau():
    # With the heater delivering exactly the losses at 62 degC, a half-molten segment stays
    # half molten, and its phase never flips, whichever side it came from.
    p = ThermalParams()
    balance = [s.loss_conductance_W_per_K * 42.0 / p.heater_power_W for s in p.segments]
    for phase in (0.0, 1.0):
        builder = DiagramBuilder()
        bridge = builder.AddSystem(ThermalBridge(p))
        source = builder.AddSystem(ConstantVectorSource(balance))
        builder.Connect(source.get_output_port(), bridge.GetInputPort("heater_duty"))
        simulator = Simulator(builder.Build())
        root = simulator.get_mutable_context()
        root.SetAccuracy(1e-6)
        context = bridge.GetMyMutableContextFromRoot(root)
        context.SetContinuousState([0.5 * s.latent_heat_J for s in p.segments] + [62.0, 62.0])
        context.SetDiscreteState([phase, phase])
        simulator.AdvanceTo(30.0)
        np.testing.assert_allclose(
            bridge.GetOutputPort("liquid_fraction").Eval(context), 0.5, atol=1e-9
        )
        np.testing.assert_array_equal(
            bridge.GetOutputPort("stiffness").Eval(context), [phase, phase]
        )
