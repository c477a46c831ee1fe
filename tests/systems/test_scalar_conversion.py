"""Scalar conversion of the plant and the thermal bridge: Linearize, Taylor, symbolic, per-context gains."""

import numpy as np
import pytest
from pydrake.symbolic import Expression, Variable
from pydrake.systems.primitives import FirstOrderTaylorApproximation, Linearize

from twosr_drake import thermal
from twosr_drake.kinematics import StiffnessMode, jacobian
from twosr_drake.params import Params
from twosr_drake.systems.plant import HybridKinematicPlant
from twosr_drake.systems.thermal_bridge import ThermalBridge

GAINS = np.array([0.42, 0.54, 0.59, 0.2, 0.3])


def configurations(seed, count=4):
    rng = np.random.default_rng(seed)
    limit = Params().robot.curvature_limit_per_m
    return [
        np.r_[rng.uniform(-0.5, 0.5, 2), rng.uniform(-3, 3), rng.uniform(-0.9, 0.9, 2) * limit]
        for _ in range(count)
    ]


def plant_context(plant, q, mode, u):
    context = plant.CreateDefaultContext()
    context.SetContinuousState(q)
    plant.set_actuation_gains(context, GAINS)
    plant.GetInputPort("velocity_command").FixValue(context, np.asarray(u, float))
    plant.GetInputPort("stiffness").FixValue(context, np.asarray(mode.stiffness, float))
    return context


def ports(plant):
    return dict(
        input_port_index=plant.GetInputPort("velocity_command").get_index(),
        output_port_index=plant.GetOutputPort("configuration").get_index(),
    )


@pytest.mark.parametrize("mode", list(StiffnessMode))
def test_linearize_about_a_configuration_gives_the_analytic_jacobian(mode):
    """At u = 0 every configuration is an equilibrium; B = J(q, s) diag(gains), A = 0."""
    params = Params()
    plant = HybridKinematicPlant(params.robot)
    for q in configurations(int(mode)):
        linear = Linearize(plant, plant_context(plant, q, mode, np.zeros(5)), **ports(plant))
        np.testing.assert_allclose(
            linear.B(), jacobian(q, mode, params.robot) @ np.diag(GAINS), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_array_equal(linear.A(), np.zeros((5, 5)))
        np.testing.assert_array_equal(linear.C(), np.eye(5))


@pytest.mark.parametrize("mode", list(StiffnessMode))
def test_taylor_state_matrix_matches_finite_differences_of_j_u(mode):
    """Away from equilibrium, A = d(J(q) G u)/dq by AutoDiffXd, against central differences."""
    params = Params()
    plant = HybridKinematicPlant(params.robot)
    rng = np.random.default_rng(10 + int(mode))
    for q in configurations(20 + int(mode), count=3):
        u = rng.uniform(-0.05, 0.05, 5)
        taylor = FirstOrderTaylorApproximation(
            plant, plant_context(plant, q, mode, u), **ports(plant)
        )
        h = 1e-6
        fd = np.column_stack(
            [
                (
                    jacobian(q + h * e, mode, params.robot) @ (GAINS * u)
                    - jacobian(q - h * e, mode, params.robot) @ (GAINS * u)
                )
                / (2 * h)
                for e in np.eye(5)
            ]
        )
        np.testing.assert_allclose(taylor.A(), fd, atol=1e-7)
        # Drake's affine form x_dot = A x + B u + f0 about (q, u)
        f = jacobian(q, mode, params.robot) @ (GAINS * u)
        np.testing.assert_allclose(taylor.A() @ q + taylor.B() @ u + taylor.f0(), f, atol=1e-12)


def test_symbolic_plant_evaluates_to_the_float_plant():
    params = Params()
    plant = HybridKinematicPlant(params.robot)
    symbolic = plant.ToSymbolic()
    q_vars = [Variable(f"q{i}") for i in range(5)]
    u_vars = [Variable(f"u{i}") for i in range(5)]
    for mode in StiffnessMode:
        context = symbolic.CreateDefaultContext()
        context.SetContinuousState([Expression(v) for v in q_vars])
        symbolic.GetInputPort("velocity_command").FixValue(context, [Expression(v) for v in u_vars])
        symbolic.GetInputPort("stiffness").FixValue(
            context, [Expression(s) for s in mode.stiffness]
        )
        qdot = symbolic.EvalTimeDerivatives(context).CopyToVector()
        wheels = symbolic.GetOutputPort("wheel_velocities").Eval(context)
        for q in configurations(30 + int(mode), count=2):
            u = np.linspace(-0.04, 0.05, 5)
            env = dict(zip(q_vars, q)) | dict(zip(u_vars, u))
            float_context = plant.CreateDefaultContext()
            float_context.SetContinuousState(q)
            plant.GetInputPort("velocity_command").FixValue(float_context, u)
            plant.GetInputPort("stiffness").FixValue(
                float_context, np.asarray(mode.stiffness, float)
            )
            expected = plant.EvalTimeDerivatives(float_context).CopyToVector()
            np.testing.assert_allclose([e.Evaluate(env) for e in qdot], expected, atol=1e-12)
            np.testing.assert_allclose(
                [e.Evaluate(env) for e in wheels],
                plant.GetOutputPort("wheel_velocities").Eval(float_context),
                atol=1e-9,
            )


def test_actuation_gains_are_a_per_context_parameter():
    params = Params()
    plant = HybridKinematicPlant(params.robot)
    q, u = np.zeros(5), np.array([0.05, 0.02, 0.1, 0.0, 0.0])
    slipping = plant_context(plant, q, StiffnessMode.RIGID, u)
    ideal = plant.CreateDefaultContext()
    plant.GetInputPort("velocity_command").FixValue(ideal, u)
    plant.GetInputPort("stiffness").FixValue(ideal, [0.0, 0.0])
    np.testing.assert_allclose(
        plant.EvalTimeDerivatives(slipping).CopyToVector()[:3], GAINS[:3] * u[:3]
    )
    np.testing.assert_allclose(plant.EvalTimeDerivatives(ideal).CopyToVector()[:3], u[:3])
    np.testing.assert_array_equal(plant.actuation_gains(ideal), np.ones(5))


def test_thermal_bridge_gradients_and_expressions_match_the_thermal_model():
    """The bridge has a discrete phase too (Drake's Taylor approximation needs continuous state
    only), so its AutoDiffXd conversion is evaluated directly: the gradient of the heat balance
    against central differences of twosr_drake.thermal, and the symbolic conversion against
    the float values, in the solid, mushy and liquid regions."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    params = Params().thermal
    bridge = ThermalBridge(params)
    autodiff, symbolic = bridge.ToAutoDiffXd(), bridge.ToSymbolic()
    seg = params.segments

    def f(state, d):
        rates = [
            thermal.time_derivatives(s, params, state[i], state[2 + i], d[i])
            for i, s in enumerate(seg)
        ]
        return np.array([rates[0][0], rates[1][0], rates[0][1], rates[1][1]])

    for t1, t2 in ((50.0, 70.0), (62.0, 40.0)):
        x = np.array(
            [
                thermal.enthalpy_J(seg[0], params, t1, liquid_fraction_at_melting_point=0.5),
                thermal.enthalpy_J(seg[1], params, t2),
                45.0,
                66.0,
            ]
        )
        duty = np.array([0.6, 0.2])
        both = InitializeAutoDiff(np.r_[x, duty]).flatten()
        context = autodiff.CreateDefaultContext()
        context.SetContinuousState(both[:4])
        autodiff.GetInputPort("heater_duty").FixValue(context, both[4:])
        rates = autodiff.EvalTimeDerivatives(context).CopyToVector()
        h = 1e-6
        fd = np.column_stack(
            [
                (f(x + h * e[:4], duty + h * e[4:]) - f(x - h * e[:4], duty - h * e[4:])) / (2 * h)
                for e in np.eye(6)
            ]
        )
        np.testing.assert_allclose(ExtractValue(rates).ravel(), f(x, duty), atol=1e-12)
        np.testing.assert_allclose(ExtractGradient(rates), fd, atol=1e-8)
        x_vars = [Variable(f"x{i}") for i in range(4)]
        sym_context = symbolic.CreateDefaultContext()
        sym_context.SetContinuousState([Expression(v) for v in x_vars])
        symbolic.GetInputPort("heater_duty").FixValue(sym_context, [Expression(d) for d in duty])
        env = dict(zip(x_vars, x))
        np.testing.assert_allclose(
            [e.Evaluate(env) for e in symbolic.EvalTimeDerivatives(sym_context).CopyToVector()],
            f(x, duty),
            atol=1e-12,
        )
