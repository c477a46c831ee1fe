"""Context purity of the whole closed loop: two contexts of one diagram give identical runs,
whatever a third context of the same diagram did in between."""

import numpy as np
from pydrake.systems.analysis import Simulator

from twosr_drake.diagrams.simulation import diagram_loggers, make_simulation_diagram
from twosr_drake.scenario import load_scenario

SCENARIO = (
    "duration_s: 20\ngoal: {configuration: [0.12, 0.04, 0.4, 0.0, 0.0]}\n"
    "noise: {preset: measured}\nrandom_seed: 2\n"
)


def simulator(diagram, scenario, *, start=None):
    sim = Simulator(diagram)
    context = sim.get_mutable_context()
    context.SetAccuracy(scenario.simulator_config.accuracy)
    if start is not None:
        plant = diagram.GetSubsystemByName("station").GetSubsystemByName("plant")
        plant.GetMyMutableContextFromRoot(context).SetContinuousState(start)
    sim.Initialize()
    return sim


def configuration_log(diagram, sim):
    return diagram_loggers(diagram)["configuration"].FindLog(sim.get_context()).data().copy()


def test_two_contexts_of_one_diagram_agree_whatever_another_context_did():
    scenario = load_scenario("scenarios/open_floor.yaml", overrides=SCENARIO)
    diagram = make_simulation_diagram(scenario)
    first = simulator(diagram, scenario)
    first.AdvanceTo(6.0)
    reference = configuration_log(diagram, first)
    # another run of the same diagram from elsewhere, interleaved with the repeat
    other = simulator(diagram, scenario, start=[0.05, -0.1, 1.0, 3.0, -4.0])
    again = simulator(diagram, scenario)
    for t in np.arange(0.5, 6.01, 0.5):
        other.AdvanceTo(t + 0.25)
        again.AdvanceTo(t)
    repeat = configuration_log(diagram, again)
    np.testing.assert_array_equal(repeat, reference)
    # the interleaved run did move, and differently
    assert not np.allclose(configuration_log(diagram, other)[:, -1], reference[:, -1])
    # the MPC's plans and statistics are the contexts' own
    mpc = diagram.GetSubsystemByName("mpc")
    for mode in ([0, 0], [1, 0]):
        np.testing.assert_array_equal(
            mpc.warm_start(mpc.GetMyContextFromRoot(again.get_context()), mode),
            mpc.warm_start(mpc.GetMyContextFromRoot(first.get_context()), mode),
        )


def _parameter_sets():
    """Two runs' numbers: drawn physics (seeded), and control, FSM and sensor numbers that
    differ from the nominal ones and from each other."""
    from twosr_drake.noise import NoiseParams, true_params
    from twosr_drake.params import Params

    sets = []
    for seed, weight, threshold, tolerance, std in (
        (11, 20.0, 62.0, 0.012, 0.002),
        (12, 5.0, 62.6, 0.025, 0.0002),
    ):
        params = true_params(Params(), NoiseParams(preset="measured"), seed)
        params.control.rigid_state_weights = [weight, weight, 2.0, 0.0, 0.0]
        params.control.soft_rate_limit_m_s2 = 0.1 + weight / 100.0
        params.control.position_tolerance_m = tolerance
        params.control.shape_tolerance_per_m = 50.0 * tolerance
        params.fsm.melt_threshold_degC = threshold
        params.fsm.solidify_threshold_degC = threshold - 9.0
        noise = NoiseParams(
            preset="measured", mocap_position_std_m=std, mocap_dropout_probability=0.05
        )
        sets.append((params, noise))
    return sets


RESHAPE = (
    "duration_s: 40\ngoal: {configuration: [0.06, 0.02, 0.2, 12.0, 0.0]}\n"
    "noise: {preset: measured}\nrandom_seed: 5\ninitial_temperatures_degC: [55, 55]\n"
)

LOGGED = (
    "configuration",
    "sensor_temperature",
    "stiffness",
    "velocity_command",
    "heater_duty",
    "measured_configuration",
)


def _start(diagram, scenario, numbers=None):
    """A simulator of ``diagram`` as run_simulation starts one; ``numbers`` (params, noise)
    go into its context's numeric parameters."""
    from twosr_drake.diagrams.simulation import set_run_parameters
    from twosr_drake.noise import context_generator

    sim = Simulator(diagram)
    context = sim.get_mutable_context()
    diagram.SetRandomContext(context, context_generator(scenario.random_seed))
    if numbers is not None:
        params, noise = numbers
        set_run_parameters(diagram, context, physics=params, controller=params, noise=noise)
    context.SetAccuracy(scenario.simulator_config.accuracy)
    bridge = diagram.GetSubsystemByName("station").GetSubsystemByName("thermal_bridge")
    bridge.set_temperatures(
        bridge.GetMyMutableContextFromRoot(context), scenario.initial_temperatures_degC
    )
    sim.Initialize()
    return sim


STEPS_S = np.arange(1, 36) * 0.7
"""Where every run pauses: the same instants for the shared diagram's contexts (taking turns)
and the own diagrams, since an integrator step also ends where AdvanceTo stops."""


def _logs(diagram, sim):
    loggers = diagram_loggers(diagram)
    return {name: loggers[name].FindLog(sim.get_context()).data().copy() for name in LOGGED}


def test_two_contexts_with_different_parameters_run_as_their_own_diagrams():
    import dataclasses as dc

    base = load_scenario("scenarios/open_floor.yaml", overrides=RESHAPE)
    sets = _parameter_sets()
    # each parameter set in a diagram of its own, whose defaults are those numbers
    own = []
    for params, noise in sets:
        scenario = dc.replace(base, params=params, noise=noise)
        diagram = make_simulation_diagram(scenario)
        sim = _start(diagram, scenario)
        for t in STEPS_S:
            sim.AdvanceTo(t)
        own.append(_logs(diagram, sim))
    # both sets in two contexts of one nominal diagram, taking turns
    shared = make_simulation_diagram(base)
    sims = [_start(shared, base, numbers) for numbers in sets]
    for t in STEPS_S:
        for sim in sims:
            sim.AdvanceTo(t)
    for sim, expected in zip(sims, own):
        logs = _logs(shared, sim)
        for name in LOGGED:
            np.testing.assert_array_equal(logs[name], expected[name], err_msg=name)
    # the two sets did run differently: the shaping, the heating and the sensor all differ
    for name in ("configuration", "sensor_temperature", "measured_configuration"):
        a, b = own[0][name], own[1][name]
        assert a.shape != b.shape or not np.array_equal(a, b), name
    # and the robot melted and bent, so the thermal and FSM numbers were in play
    assert own[0]["stiffness"][0].max() == 1.0 and abs(own[0]["configuration"][3, -1]) > 2.0
    # the MPC's programs are the ones it was built with, their numbers rewritten per solve
    mpc = shared.GetSubsystemByName("mpc")
    assert len(mpc.controller.programs) == 4
