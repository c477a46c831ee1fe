"""The station exports the port names the rest of every diagram relies on."""

import numpy as np
from pydrake.systems.analysis import Simulator

from twosr_drake.diagrams.station import (
    SIMULATION_ONLY_OUTPUTS,
    STATION_INPUTS,
    STATION_OUTPUTS,
    MakeRobotStation,
)
from twosr_drake.scenario import Scenario


def _port_names(diagram, kind):
    count = getattr(diagram, f"num_{kind}_ports")()
    return {getattr(diagram, f"get_{kind}_port")(i).get_name() for i in range(count)}


def test_station_exports_the_stable_port_names():
    station = MakeRobotStation(Scenario())
    assert station.get_name() == "station"
    assert _port_names(station, "input") == {"velocity_command", "heater_duty"}
    assert _port_names(station, "output") == {
        "configuration",
        "wheel_velocities",
        "sensor_temperature",
        "stiffness",
        "alloy_temperature",
        "liquid_fraction",
    }
    assert set(STATION_INPUTS) == {"velocity_command", "heater_duty"}
    assert set(STATION_OUTPUTS) | set(SIMULATION_ONLY_OUTPUTS) == _port_names(station, "output")


def test_station_starts_at_the_scenario_configuration_and_ambient():
    q0 = [0.1, -0.2, 0.3, 4.0, -2.0]
    scenario = Scenario(initial_configuration=q0)
    station = MakeRobotStation(scenario)
    context = station.CreateDefaultContext()
    np.testing.assert_allclose(station.GetOutputPort("configuration").Eval(context), q0)
    ambient = scenario.params.thermal.ambient_degC
    np.testing.assert_allclose(
        station.GetOutputPort("sensor_temperature").Eval(context), [ambient] * 2
    )
    np.testing.assert_array_equal(station.GetOutputPort("stiffness").Eval(context), [0, 0])


def _run(station, duty, velocity, seconds):
    context = station.CreateDefaultContext()
    station.GetInputPort("heater_duty").FixValue(context, duty)
    station.GetInputPort("velocity_command").FixValue(context, velocity)
    simulator = Simulator(station, context)
    context.SetAccuracy(1e-6)
    simulator.AdvanceTo(seconds)
    return context


def test_plant_stiffness_comes_from_the_thermal_bridge():
    """A soft command bends nothing until the heated alloy has physically melted."""
    station = MakeRobotStation(Scenario())
    soft = [0.0, 0.0, 0.0, -0.01, 0.0]
    cold = _run(station, [0.0, 0.0], soft, 5.0)
    assert station.GetOutputPort("configuration").Eval(cold)[3] == 0.0
    heated = _run(station, [1.0, 0.0], soft, 90.0)
    stiffness = station.GetOutputPort("stiffness").Eval(heated)
    np.testing.assert_array_equal(stiffness, [1, 0])
    q = station.GetOutputPort("configuration").Eval(heated)
    assert q[3] > 1.0 and q[4] == 0.0
    # segment 1 became flexible only after the model's melt time from ambient (> 30 s).
    assert station.GetOutputPort("sensor_temperature").Eval(heated)[0] > 60.0
