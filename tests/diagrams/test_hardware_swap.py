"""The same closed-loop diagram drives a (fake) real robot when the station is swapped."""

import numpy as np

from twosr_drake.diagrams.simulation import diagram_loggers, make_simulation_diagram, run_simulation
from twosr_drake.diagrams.station import MakeRobotStation
from twosr_drake.geometry import segment_point
from twosr_drake.hardware_interface.link import FakeLU, LULink, loopback_pair
from twosr_drake.hardware_interface.mocap import ReplayMarkerSource
from twosr_drake.hardware_interface.protocol import make_framing
from twosr_drake.scenario import Goal, Scenario

Q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0])


def _bridge_markers(q, robot):
    """Motive-frame markers on both arcs, head -> tail (world x = -X, y = Z)."""
    length = robot.segment_length_m
    ell = np.linspace(length, 0.0, 4)
    world = np.vstack([segment_point(q, 1, ell, robot), segment_point(q, 2, ell[::-1][1:], robot)])
    return np.column_stack([-world[:, 0], np.zeros(len(world)), world[:, 1]])


class _LabMarkers(ReplayMarkerSource):
    """A motion-capture stream that also runs one firmware loop of the fake LUs per poll."""

    def __init__(self, frame, robot_end: FakeLU):
        super().__init__([frame] * 10_000)
        self._robot_end = robot_end

    def poll(self):
        self._robot_end.step()
        return super().poll()


def test_closed_loop_on_the_hardware_station_commands_the_lus_and_stops_them():
    scenario = Scenario(
        name="bench",
        initial_configuration=list(Q0),
        goal=Goal(configuration=[0.2, 0.0, 0.0, 0.0, 0.0]),
    )
    host, robot_port = loopback_pair()
    framing = scenario.params.hardware.framing
    lu = FakeLU(robot_port, make_framing(framing), temperatures_degC=(25.0, 25.0))
    link = LULink(
        host,
        make_framing(framing),
        wheel_speed_clip_rad_s=scenario.params.robot.wheel_speed_clip_rad_s,
    )
    station = MakeRobotStation(
        scenario,
        hardware=True,
        link=link,
        marker_source=_LabMarkers(_bridge_markers(Q0, scenario.params.robot), lu),
    )
    diagram = make_simulation_diagram(scenario, station=station)
    assert "stiffness" not in diagram_loggers(diagram)  # simulation-only ports are not there
    log = run_simulation(diagram, scenario, duration_s=1.2)
    assert log.wall_time_s >= 1.0  # the real robot runs in real time
    lu.step()
    driving = [c for c in lu.commands if np.any(np.asarray(c.wheel_speeds_rad_s) != 0.0)]
    assert driving, "the MPC's command never reached the LUs"
    assert all(c.stiffness == (0, 0) for c in lu.commands)
    np.testing.assert_array_equal(lu.commands[-1].wheel_speeds_rad_s, np.zeros(4))
    assert lu.commands[-1].stiffness == (0, 0)
