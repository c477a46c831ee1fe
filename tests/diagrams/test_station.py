"""The station exports the port names the rest of every diagram relies on."""

import numpy as np

from twosr_drake.diagrams.station import STATION_INPUTS, STATION_OUTPUTS, MakeRobotStation
from twosr_drake.scenario import Scenario


def _port_names(diagram, kind):
    count = getattr(diagram, f"num_{kind}_ports")()
    return {getattr(diagram, f"get_{kind}_port")(i).get_name() for i in range(count)}


def test_station_exports_the_stable_port_names():
    station = MakeRobotStation(Scenario())
    assert station.get_name() == "station"
    assert _port_names(station, "input") == {"velocity_command", "stiffness"}
    assert _port_names(station, "output") == {"configuration", "wheel_velocities"}
    assert set(STATION_INPUTS) == {"velocity_command", "stiffness"}
    assert set(STATION_OUTPUTS) == {"configuration", "wheel_velocities"}


def test_station_starts_at_the_scenario_configuration():
    q0 = [0.1, -0.2, 0.3, 4.0, -2.0]
    station = MakeRobotStation(Scenario(initial_configuration=q0))
    context = station.CreateDefaultContext()
    np.testing.assert_allclose(station.GetOutputPort("configuration").Eval(context), q0)
    assert station.GetSubsystemByName("plant") is not None
