"""The hardware station exports the simulated station's ports and closes loops without feedthrough."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from twosr_drake.diagrams.station import (
    HARDWARE_ONLY_OUTPUTS,
    STATION_INPUTS,
    STATION_OUTPUTS,
    MakeHardwareStationInterface,
)
from twosr_drake.errors import ConfigError
from twosr_drake.hardware_interface.link import FakeLU, LULink, loopback_pair
from twosr_drake.hardware_interface.mocap import ReplayMarkerSource
from twosr_drake.hardware_interface.protocol import make_framing
from twosr_drake.params import load_params
from twosr_drake.scenario import Scenario


def _port_names(system, kind):
    count = getattr(system, f"num_{kind}_ports")()
    return {getattr(system, f"get_{kind}_port")(i).get_name() for i in range(count)}


def _station(clock):
    scenario = Scenario(initial_configuration=[0.1, 0.2, 0.3, 0.0, 0.0])
    host, robot = loopback_pair()
    link = LULink(
        host,
        make_framing("legacy"),
        wheel_speed_clip_rad_s=scenario.params.robot.wheel_speed_clip_rad_s,
    )
    station = MakeHardwareStationInterface(
        scenario, link=link, marker_source=ReplayMarkerSource([]), clock=clock
    )
    return scenario, station, FakeLU(robot, make_framing("legacy"))


def test_exports_exactly_the_station_ports():
    _, station, _ = _station(lambda: 0.0)
    assert station.get_name() == "station"
    assert _port_names(station, "input") == {"velocity_command", "heater_duty"}
    assert _port_names(station, "output") == {
        "configuration",
        "wheel_velocities",
        "sensor_temperature",
        "hardware_fault",
        "measurement_wall_s",
    }
    # The same contract the simulated station declares, and the latched fault.
    assert _port_names(station, "input") == set(STATION_INPUTS)
    assert _port_names(station, "output") == set(STATION_OUTPUTS) | set(HARDWARE_ONLY_OUTPUTS)
    assert station.GetSubsystemByName("hardware_interface") is not None


def test_feedback_through_the_station_builds_and_runs():
    now = [0.0]
    scenario, station, robot = _station(lambda: now[0])
    builder = DiagramBuilder()
    builder.AddSystem(station)
    # Direct-feedthrough controllers on both loops: Build() throws if the station fed through.
    motion = builder.AddSystem(MatrixGain(np.zeros((5, 5))))
    heat = builder.AddSystem(MatrixGain(np.zeros((2, 2))))
    builder.Connect(station.GetOutputPort("configuration"), motion.get_input_port())
    builder.Connect(motion.get_output_port(), station.GetInputPort("velocity_command"))
    builder.Connect(station.GetOutputPort("sensor_temperature"), heat.get_input_port())
    builder.Connect(heat.get_output_port(), station.GetInputPort("heater_duty"))
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    simulator.AdvanceTo(0.1)
    (command,) = robot.step()
    np.testing.assert_array_equal(command.wheel_speeds_rad_s, np.zeros(4))
    context = station.GetMyContextFromRoot(simulator.get_context())
    np.testing.assert_allclose(
        station.GetOutputPort("configuration").Eval(context), scenario.initial_configuration
    )


@pytest.mark.parametrize(
    "override",
    [
        "hardware: {framing: json}",
        "hardware: {link_timeout_s: 0.1}",
        "hardware: {mocap_timeout_s: 0.1}",
        "hardware: {watchdog_timeout_s: 0.05}",
        "hardware: {watchdog_timeout_s: 70.0}",
        "hardware: {write_timeout_s: 0.5}",
        "hardware: {agent_id: 300}",
        "hardware: {mocap_min_bridge_markers: 3}",
    ],
)
def test_hardware_params_reject_unusable_values(override):
    with pytest.raises(ConfigError, match="hardware"):
        load_params(data=override)


class _ObjectOnlySource(ReplayMarkerSource):
    """No bridge frames; the object's rigid body at a fixed pose once it is 'tracked'."""

    def __init__(self, pose):
        super().__init__([])
        self.pose = pose

    def object_pose(self):
        return None if self.pose is None else np.asarray(self.pose, dtype=float)


def test_with_a_manipulandum_both_stations_export_object_pose_and_hardware_reads_mocap():
    from twosr_drake.diagrams.station import MakeRobotStation
    from twosr_drake.scenario import Manipulandum

    square = [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]
    scenario = Scenario(
        initial_configuration=[0.1, 0.2, 0.3, 0.0, 0.0],
        manipulandum=Manipulandum(outline=square, pose=[0.5, 0.5, 0.1]),
    )
    simulated = MakeRobotStation(scenario)
    assert {"object_pose", "contact_force"} <= _port_names(simulated, "output")
    host, _ = loopback_pair()
    link = LULink(
        host,
        make_framing("legacy"),
        wheel_speed_clip_rad_s=scenario.params.robot.wheel_speed_clip_rad_s,
    )
    source = _ObjectOnlySource(None)
    hardware = MakeHardwareStationInterface(
        scenario, link=link, marker_source=source, clock=lambda: 0.0
    )
    assert _port_names(hardware, "output") == (
        set(STATION_OUTPUTS) | set(HARDWARE_ONLY_OUTPUTS) | {"object_pose"}
    )
    tracker = hardware.GetSubsystemByName("object_mocap")
    context = tracker.CreateDefaultContext()
    port = tracker.GetOutputPort("object_pose")
    context.SetDiscreteState(tracker.EvalUniquePeriodicDiscreteUpdate(context))
    assert port.Eval(context) == pytest.approx([0.5, 0.5, 0.1])  # not tracked yet
    source.pose = [0.6, 0.4, 0.1 + 2 * np.pi - 0.05]  # yaw kept continuous
    context.SetDiscreteState(tracker.EvalUniquePeriodicDiscreteUpdate(context))
    assert port.Eval(context) == pytest.approx([0.6, 0.4, 0.05])
    # The run's view makes the same hardware station (MakeRobotStation takes a view whether
    # simulated or not).
    from twosr_drake.scenario_view import view_of

    from_view = MakeRobotStation(
        view_of(scenario), hardware=True, link=link, marker_source=_ObjectOnlySource(None)
    )
    assert _port_names(from_view, "output") == _port_names(hardware, "output")
