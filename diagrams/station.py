"""The robot station: everything that is "the robot", behind a fixed set of exported ports.

Following manipulation's ``MakeHardwareStation`` pattern, the rest of a diagram talks to the
station only through these exported port names, so a hardware interface with the same ports
can replace the simulated robot without touching the controller side. Both stations are built
here, the simulated one (``MakeRobotStation``) and the real robot's
(``MakeHardwareStationInterface``, whose one LeafSystem is
``systems/hardware_station_interface.py``'s ``LUHardwareInterface``)::

    link = LULink.open(scenario.params)
    station = MakeHardwareStationInterface(scenario, link=link, marker_source=my_natnet_source)
    ...
    simulator.set_target_realtime_rate(1.0)   # the robot runs in real time
    try:
        simulator.AdvanceTo(scenario.duration_s)
    finally:
        hardware_interface(station).SendStop()
        link.close()

(``simulation.run_diagram`` is that loop.) The hardware interface's ``fault`` port is exported
as ``hardware_fault`` and its ``measurement_wall_s`` as itself (HARDWARE_ONLY_OUTPUTS); the
fault's reason is read from the subsystem itself (``hardware_interface``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from pydrake.systems.framework import Diagram, DiagramBuilder

from twosr_drake.hardware_interface.mocap import MarkerSource
from twosr_drake.scenario import Scenario
from twosr_drake.scenario_view import ScenarioView, view_of
from twosr_drake.systems.plant import HybridKinematicPlant
from twosr_drake.systems.thermal_bridge import ThermalBridge

if TYPE_CHECKING:
    from shapely.geometry import Polygon

    from twosr_drake.hardware_interface.link import LULink
    from twosr_drake.params import Params

STATION_INPUTS = ("velocity_command", "heater_duty")
"""Input ports every station exports (simulated or hardware)."""

STATION_OUTPUTS = ("configuration", "wheel_velocities", "sensor_temperature")
"""Output ports every station exports (simulated or hardware)."""

SIMULATION_ONLY_OUTPUTS = ("stiffness", "alloy_temperature", "liquid_fraction")
"""Ground truth only a simulation knows: the physical phase and the alloy's state."""

HARDWARE_ONLY_OUTPUTS = ("hardware_fault", "measurement_wall_s")
"""What only the hardware station has: the interface's latched HardwareFault code (0 while
healthy), logged so a run's log (and its run.mcap's /faults) says when the robot was stopped;
and the wall-clock time of the latest measurement (s since the run started), logged so a
run's history is on the robot's time even where the host fell behind real time."""

OBJECT_OUTPUTS = ("object_pose",)
"""Outputs of a station whose scenario has a manipulandum (simulated or motion capture)."""

SIMULATION_ONLY_OBJECT_OUTPUTS = ("contact_force",)
"""The robot's force on the object, which only the simulation knows."""

HARDWARE_INTERFACE = "hardware_interface"
"""Name of the hardware station's LUHardwareInterface (systems/hardware_station_interface.py)."""


def hardware_interface(station: Diagram):
    """The LUHardwareInterface of a hardware station, None for a simulated station: what the
    run loop stops the robot through (``SendStop``) and reads the latched fault from."""
    return (
        station.GetSubsystemByName(HARDWARE_INTERFACE)
        if station.HasSubsystemNamed(HARDWARE_INTERFACE)
        else None
    )


def MakeRobotStation(
    scenario: Scenario | ScenarioView, *, hardware: bool = False, link=None, marker_source=None
) -> Diagram:
    """The 2SR robot station: simulated (HybridKinematicPlant + ThermalBridge) or the real robot.

    With ``hardware=True`` the station is ``MakeHardwareStationInterface(scenario, link=link,
    marker_source=marker_source)`` (below): the same name and
    the same STATION_INPUTS / STATION_OUTPUTS, without the simulation-only outputs.

    The plant's stiffness comes from the bridge's physical phase, never from a controller's
    belief. Exported inputs: ``velocity_command`` (5), ``heater_duty`` (2). Exported outputs:
    ``configuration`` (5), ``wheel_velocities`` (4), ``sensor_temperature`` (2), and the
    simulation-only ``stiffness``, ``alloy_temperature``, ``liquid_fraction`` (2 each).
    The bridge starts at the thermal ambient temperature; ``simulate`` applies a scenario's
    ``initial_temperatures_degC`` through ``ThermalBridge.set_temperatures``.

    With a manipulandum the simulated station also holds ``object_contact`` (ObjectContact:
    the object in a MultibodyPlant, pushed by the robot's collision bodies, stopped by the
    obstacles) and exports ``object_pose`` (3) and ``contact_force`` (3); the hardware station
    exports ``object_pose`` from the object's motion-capture rigid body.

    ``scenario``: a loaded Scenario (resolved here, once) or the run's view (RunPlan.view),
    used as it is (twosr_drake.scenario_view's convention).
    """
    if hardware:
        if link is None or marker_source is None:
            raise ValueError("a hardware station needs an open LULink and a MarkerSource")
        return MakeHardwareStationInterface(scenario, link=link, marker_source=marker_source)
    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    return MakeSimulatedStation(
        view.params,
        view.start,
        object_outline=view.object_outline,
        object_pose=view.object_pose,
        obstacles=view.obstacles,
    )


def MakeSimulatedStation(
    params: Params,
    initial_configuration,
    *,
    object_outline=None,
    object_pose=None,
    obstacles: Sequence[Polygon] = (),
) -> Diagram:
    """The simulated station (MakeRobotStation) from the plain data it is built from: the
    parameters, the robot's initial configuration, the manipulandum's outline (object frame)
    and pose [x, y, theta] (both or neither) and the static obstacles that stop the object.
    What a run's station of a ScenarioView is, and what the grasp rollout's bend runs on
    (diagrams.grasp_rollout: no object, no obstacles)."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        "plant",
        HybridKinematicPlant(params.robot, initial_configuration=initial_configuration),
    )
    bridge = builder.AddNamedSystem("thermal_bridge", ThermalBridge(params.thermal))
    builder.Connect(bridge.GetOutputPort("stiffness"), plant.GetInputPort("stiffness"))
    builder.ExportInput(plant.GetInputPort("velocity_command"), "velocity_command")
    builder.ExportInput(bridge.GetInputPort("heater_duty"), "heater_duty")
    builder.ExportOutput(plant.GetOutputPort("configuration"), "configuration")
    builder.ExportOutput(plant.GetOutputPort("wheel_velocities"), "wheel_velocities")
    for name in ("sensor_temperature",) + SIMULATION_ONLY_OUTPUTS:
        builder.ExportOutput(bridge.GetOutputPort(name), name)
    if object_outline is not None and object_pose is not None:
        from twosr_drake.systems.object_contact import ObjectContact

        contact = builder.AddNamedSystem(
            "object_contact",
            ObjectContact(
                object_outline,
                object_pose,
                list(obstacles),
                params.robot,
                params.object,
            ),
        )
        builder.Connect(plant.GetOutputPort("configuration"), contact.GetInputPort("configuration"))
        for name in OBJECT_OUTPUTS + SIMULATION_ONLY_OBJECT_OUTPUTS:
            builder.ExportOutput(contact.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram


def MakeHardwareStationInterface(
    scenario: Scenario | ScenarioView,
    *,
    link: LULink,
    marker_source: MarkerSource,
    clock: Callable[[], float] = time.monotonic,
) -> Diagram:
    """A Diagram named "station" that talks to the real robot.

    Args:
        scenario: a loaded Scenario (resolved here, once) or the run's view, used as it is;
            its params and start are used; with an object the station also exports ``object_pose`` (MocapObjectPose: the object's rigid body
            from ``marker_source.object_pose()``).
        link: the open serial link to the LUs (LULink.open(scenario.params)).
        marker_source: the motion-capture frames.
        clock: the watchdogs' monotonic clock (a fake one in tests).
    """
    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    builder = DiagramBuilder()
    # Imported here: the interface's serial link needs pyserial (the [hardware] extra), which
    # simulating and planning must not (tests/test_cli.py test_simulation_needs_no_pyserial).
    from twosr_drake.systems.hardware_station_interface import LUHardwareInterface

    interface = builder.AddNamedSystem(
        HARDWARE_INTERFACE,
        LUHardwareInterface(
            view.params,
            link,
            marker_source,
            initial_configuration=view.start,
            clock=clock,
        ),
    )
    for name in STATION_INPUTS:
        builder.ExportInput(interface.GetInputPort(name), name)
    for name in STATION_OUTPUTS:
        builder.ExportOutput(interface.GetOutputPort(name), name)
    fault, measured_at = HARDWARE_ONLY_OUTPUTS
    builder.ExportOutput(interface.GetOutputPort("fault"), fault)
    builder.ExportOutput(interface.GetOutputPort(measured_at), measured_at)
    if view.object_pose is not None:
        from twosr_drake.systems.mocap_object_pose import MocapObjectPose

        tracker = builder.AddNamedSystem(
            "object_mocap",
            MocapObjectPose(marker_source, view.object_pose, view.params.hardware.control_period_s),
        )
        for name in OBJECT_OUTPUTS:
            builder.ExportOutput(tracker.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram
