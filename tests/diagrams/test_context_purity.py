"""Context purity of the whole closed loop: two contexts of one diagram give identical runs,
whatever a third context of the same diagram did in between."""

import numpy as np
from pydrake.systems.analysis import Simulator

from twosr_drake.diagrams.simulation import diagram_loggers, make_simulation_diagram
from twosr_drake.scenario import load_scenario

SCENARIO = ("duration_s: 20\ngoal: {configuration: [0.12, 0.04, 0.4, 0.0, 0.0]}\n"
            "noise: {preset: measured}\nrandom_seed: 2\n")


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
        np.testing.assert_array_equal(mpc.warm_start(mpc.GetMyContextFromRoot(again.get_context()), mode),
                                      mpc.warm_start(mpc.GetMyContextFromRoot(first.get_context()), mode))
