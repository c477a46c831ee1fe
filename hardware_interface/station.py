"""The hardware station: the real robot behind the simulated station's exported ports.

As in manipulation's ``MakeHardwareStation(..., hardware=True)``, the diagram has the same
name and exports the same port names as the simulated station, so a controller diagram built
against one runs unchanged against the other::

    link = LULink.open(scenario.params)
    station = MakeHardwareStationInterface(scenario, link=link, marker_source=my_natnet_source)
    ...
    simulator.set_target_realtime_rate(1.0)   # the robot runs in real time
    try:
        simulator.AdvanceTo(scenario.duration_s)
    finally:
        station.GetSubsystemByName("hardware_interface").SendStop()
        link.close()

The interface's ``fault`` port is not exported (the simulated station has no such port); read
it from the subsystem named "hardware_interface".
"""

from __future__ import annotations

import time
from typing import Callable

from pydrake.systems.framework import Diagram, DiagramBuilder

from twosr_drake.diagrams.station import (HARDWARE_ONLY_OUTPUTS, OBJECT_OUTPUTS, STATION_INPUTS,
                                         STATION_OUTPUTS)
from twosr_drake.hardware_interface.link import LULink
from twosr_drake.hardware_interface.mocap import MarkerSource
from twosr_drake.scenario import Scenario
from twosr_drake.systems.hardware_station_interface import LUHardwareInterface


def MakeHardwareStationInterface(scenario: Scenario, *, link: LULink, marker_source: MarkerSource,
                                 clock: Callable[[], float] = time.monotonic) -> Diagram:
    """A Diagram named "station" that talks to the real robot.

    Args:
        scenario: its params and initial_configuration are used; with a manipulandum the
            station also exports ``object_pose`` (MocapObjectPose: the object's rigid body
            from ``marker_source.object_pose()``).
        link: the open serial link to the LUs (LULink.open(scenario.params)).
        marker_source: the motion-capture frames.
        clock: the watchdogs' monotonic clock (a fake one in tests).
    """
    builder = DiagramBuilder()
    interface = builder.AddNamedSystem("hardware_interface", LUHardwareInterface(
        scenario.params, link, marker_source,
        initial_configuration=scenario.initial_configuration, clock=clock))
    for name in STATION_INPUTS:
        builder.ExportInput(interface.GetInputPort(name), name)
    for name in STATION_OUTPUTS:
        builder.ExportOutput(interface.GetOutputPort(name), name)
    (fault,) = HARDWARE_ONLY_OUTPUTS
    builder.ExportOutput(interface.GetOutputPort("fault"), fault)
    if scenario.manipulandum is not None:
        from twosr_drake.systems.mocap_object_pose import MocapObjectPose

        tracker = builder.AddNamedSystem("object_mocap", MocapObjectPose(
            marker_source, scenario.manipulandum.pose, scenario.params.hardware.control_period_s))
        for name in OBJECT_OUTPUTS:
            builder.ExportOutput(tracker.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram
