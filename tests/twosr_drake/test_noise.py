"""The noisy twin (twosr_drake.noise): presets, validation, per-run draws, and seeded runs."""

import numpy as np
import pytest

from twosr_drake.diagrams.simulation import make_simulation_diagram, randomize_context, simulate
from twosr_drake.errors import ConfigError
from twosr_drake.noise import (
    NoiseParams,
    ResolvedNoise,
    budget_params,
    controller_params,
    true_params,
)
from twosr_drake.params import Params
from twosr_drake.scenario import load_scenario

SHORT_MOVE = "duration_s: 20\ngoal: {configuration: [0.1, 0.05, 0.3, 0.0, 0.0]}\n"


def scenario(extra=""):
    return load_scenario("scenarios/open_floor.yaml", overrides=SHORT_MOVE + extra)


def test_resolved_noise_has_the_fields_of_noise_params_without_their_none():
    """ResolvedNoise, the typed view of NoiseParams.resolved(), names NoiseParams' fields in
    its order, each with the type it has once set: None only where the ideal value is None
    (control_period_s: params.control's period)."""
    import dataclasses as dc
    import typing

    declared, resolved = typing.get_type_hints(NoiseParams), typing.get_type_hints(ResolvedNoise)
    fields = dc.fields(NoiseParams)
    assert list(resolved) == [f.name for f in fields]
    for f in fields:
        may_be_none = "ideal" not in f.metadata or f.metadata["ideal"] is None
        if may_be_none:
            assert resolved[f.name] == declared[f.name], f.name
        else:
            (set_type,) = [a for a in typing.get_args(declared[f.name]) if a is not type(None)]
            assert resolved[f.name] == set_type, f.name
    # the docstring's Args are built from the declarations (bounds.parameters)
    assert all(f"\n    {f.name} (" in NoiseParams.__doc__ for f in fields)


def test_off_by_default_and_the_measured_preset_has_the_logged_figures():
    assert not NoiseParams().enabled
    r = NoiseParams(preset="measured").resolved()
    # the authors' logs
    assert r.rigid_gains == [0.42, 0.54, 0.59]
    assert r.soft_gain_range == [0.13, 0.38]
    assert r.control_period_s == 0.21
    # an explicit field wins over the preset
    assert NoiseParams(preset="measured", latency_s=0.0).resolved().latency_s == 0.0
    assert NoiseParams(mocap_dropout_probability=0.1).enabled


@pytest.mark.parametrize(
    "yaml,field",
    [
        ("noise: {preset: wild}", "noise.preset"),
        ("noise: {rigid_gains: [0.5, 0.5]}", "noise.rigid_gains"),
        ("noise: {soft_gain_range: [0.4, 0.2]}", "noise.soft_gain_range"),
        ("noise: {mocap_dropout_probability: 1.0}", "noise.mocap_dropout_probability"),
        ("noise: {latency_s: 0.3}", "noise.latency_s"),
        ("noise: {thermal_spread: -0.1}", "noise.thermal_spread"),
        ("noise: {preset: measured, latency_s: 0.25}", "noise.latency_s"),
    ],
)
def test_bad_noise_section_names_the_field(yaml, field):
    with pytest.raises(ConfigError) as error:
        scenario(yaml)
    assert f": {field}: " in str(error.value)


def test_draws_are_seeded_within_their_ranges_and_reach_only_the_robot():
    params, noise = Params(), NoiseParams(preset="measured")
    a, b, c = (true_params(params, noise, seed) for seed in (4, 4, 5))
    assert a == b and a != c
    soft = np.array([true_params(params, noise, s).robot.efficiency.soft for s in range(40)])
    assert soft.min() >= 0.13 and soft.max() <= 0.38 and soft.max() - soft.min() > 0.15
    rigid = np.array([true_params(params, noise, s).robot.efficiency.rigid for s in range(40)])
    np.testing.assert_allclose(rigid.mean(axis=0), [0.42, 0.54, 0.59], atol=0.03)
    capacities = [
        true_params(params, noise, s).thermal.segments[0].heat_capacity_J_per_K for s in range(40)
    ]
    nominal = params.thermal.segments[0].heat_capacity_J_per_K
    assert 0.05 < np.std(capacities) / nominal < 0.15  # the 0.1 relative spread
    # Clipped to the robots the thermal monitor accepts (issue 17): never further off.
    error = params.fsm.model_error_fraction
    for seed in range(40):
        for seg, nom in zip(
            true_params(params, noise, seed).thermal.segments, params.thermal.segments
        ):
            for name in ("heat_capacity_J_per_K", "latent_heat_J", "loss_conductance_W_per_K"):
                assert abs(getattr(seg, name) / getattr(nom, name) - 1.0) <= error + 1e-12, (
                    seed,
                    name,
                )
    caster = [true_params(params, noise, s).object.caster_drag_n_s_per_m for s in range(5)]
    assert len(set(caster)) == 5
    # the inputs are untouched
    assert params == Params()
    # the diagram is nominal; a run's context gets the draws in the plant's and the bridge's
    # numeric parameters, the FSM and the controllers keep the nominal numbers
    run = scenario("noise: {preset: measured}\nrandom_seed: 4")
    diagram = make_simulation_diagram(run)
    station = diagram.GetSubsystemByName("station")
    plant, bridge = (
        station.GetSubsystemByName("plant"),
        station.GetSubsystemByName("thermal_bridge"),
    )
    assert plant._params == params.robot
    context = diagram.CreateDefaultContext()
    randomize_context(diagram, context, run)
    np.testing.assert_array_equal(
        plant.actuation_gains(plant.GetMyContextFromRoot(context)),
        a.robot.efficiency.rigid + a.robot.efficiency.soft,
    )
    assert bridge.thermal_params(bridge.GetMyContextFromRoot(context)) == a.thermal
    fsm = diagram.GetSubsystemByName("stiffness_fsm")
    assert fsm.fsm_params(fsm.GetMyContextFromRoot(context)) == params.fsm
    assert diagram.GetSubsystemByName("mpc").controller.robot == params.robot
    period = controller_params(params, noise).control.control_period_s
    assert period == 0.21


def test_the_supervisor_is_told_the_curvature_noise_and_nothing_without_noise():
    params = Params()
    assert controller_params(params, NoiseParams()) is params
    noisy = controller_params(params, NoiseParams(preset="measured"))
    assert noisy.control.curvature_measurement_std_per_m == 0.5  # the preset's table
    assert params.control.curvature_measurement_std_per_m == 0.0  # the input is not changed
    # The curvature noise alone (the nominal period) is passed on too.
    only = controller_params(params, NoiseParams(mocap_curvature_std_per_m=0.25))
    assert only.control.curvature_measurement_std_per_m == 0.25
    assert only.control.control_period_s == params.control.control_period_s


def test_the_budget_robot_is_the_slow_end_of_the_draws_whatever_the_seed():
    params, noise = Params(), NoiseParams(preset="measured")
    # Off: the robot as stated.
    assert budget_params(params, NoiseParams()) is params
    robot = budget_params(params, noise)
    # By hand: the preset's means less two 5 % standard deviations, the soft range's low end.
    np.testing.assert_allclose(
        robot.robot.efficiency.rigid, [g * 0.9 for g in (0.42, 0.54, 0.59)], rtol=1e-12
    )
    assert robot.robot.efficiency.soft == [0.13, 0.13]
    assert robot.thermal == params.thermal and params == Params()
    draws = np.array([true_params(params, noise, s).robot.efficiency.rigid for s in range(40)])
    # slower than nearly every draw (two sigma: about 2.3 % below per axis)
    assert (draws < robot.robot.efficiency.rigid).mean() < 0.1


def test_noise_off_changes_nothing_and_a_seed_gives_the_same_run():
    ideal = simulate(scenario())
    assert "measured_configuration" not in ideal.signals
    noisy_a = simulate(scenario("noise: {preset: measured}\nrandom_seed: 3"))
    noisy_b = simulate(scenario("noise: {preset: measured}\nrandom_seed: 3"))
    noisy_c = simulate(scenario("noise: {preset: measured}\nrandom_seed: 4"))
    np.testing.assert_array_equal(noisy_a.configuration, noisy_b.configuration)
    np.testing.assert_array_equal(noisy_a.measured_configuration, noisy_b.measured_configuration)
    assert noisy_a.configuration.shape != noisy_c.configuration.shape or not np.array_equal(
        noisy_a.configuration, noisy_c.configuration
    )
    # the controllers see a noisy estimate: its error against the truth has about the preset's
    # spread in x (0.5 mm; the held samples and the latency add a little)
    error = noisy_a.measured_configuration[:, 0] - noisy_a.configuration[:, 0]
    assert 2e-4 < np.std(error) < 3e-3
    # the slower, slipping robot still gets there, later than the ideal one
    assert noisy_a.termination == "goal_reached" and ideal.termination == "goal_reached"
    assert noisy_a.time[-1] > ideal.time[-1]
