"""The robot station: everything that is "the robot", behind a fixed set of exported ports.

Following manipulation's ``MakeHardwareStation`` pattern, the rest of a diagram talks to the
station only through these exported port names, so a hardware interface with the same ports
can replace the simulated robot without touching the controller side.
"""

from __future__ import annotations

from pydrake.systems.framework import Diagram, DiagramBuilder

from twosr_drake.scenario import Scenario
from twosr_drake.systems.plant import HybridKinematicPlant

STATION_INPUTS = ("velocity_command", "stiffness")
"""Input ports every station exports."""

STATION_OUTPUTS = ("configuration", "wheel_velocities")
"""Output ports every station exports."""


def MakeRobotStation(scenario: Scenario) -> Diagram:
    """The simulated 2SR robot: a HybridKinematicPlant starting at the scenario's q0.

    Exported inputs: ``velocity_command`` (5), ``stiffness`` (2).
    Exported outputs: ``configuration`` (5), ``wheel_velocities`` (4).
    """
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HybridKinematicPlant(
        scenario.params.robot, initial_configuration=scenario.initial_configuration))
    for name in STATION_INPUTS:
        builder.ExportInput(plant.GetInputPort(name), name)
    for name in STATION_OUTPUTS:
        builder.ExportOutput(plant.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram
