"""The full simulation diagram of a scenario, and a headless run that returns its log.

Closed loop (the default)::

    goal (or VMMP source) --> MotionMorphologyController --stiffness_request--> StiffnessFSM
                                 |  reference, mode, hold                          | heater_duty
                                 v                                                 v
                           ModeSwitchedMPC --velocity_command--> station (plant + thermal bridge)
                                 ^                                   | configuration, sensor_temperature
                                 +-----------------------------------+

The open-loop ``schedule`` controller replays a scenario's velocity/stiffness schedule instead
(stiffness 1 becomes a melt request, 0 a solidify request to the same FSM).
"""

from __future__ import annotations

import dataclasses as dc
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorStatus
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    RandomSource,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from twosr_drake.control.transport import bezier_path
from twosr_drake.diagrams.closed_loop import add_controllers, add_stiffness_fsm
from twosr_drake.diagrams.station import MakeRobotStation, hardware_interface
from twosr_drake.noise import (
    NoiseParams,
    calibrated_noise,
    context_generator,
    controller_params,
    true_params,
)
from twosr_drake.params import Params
from twosr_drake.run_plan import RunPlan, default_duration_s, prepare_run
from twosr_drake.scenario import Scenario, ScheduleStep
from twosr_drake.scenario_view import ScenarioView, view_of
from twosr_drake.systems.footprint_clearance import COLLISION, FootprintClearance
from twosr_drake.systems.mocap_sensor import MocapSensor

if TYPE_CHECKING:
    from twosr_drake.grasping import GraspPlan
    from twosr_drake.planning.pipeline import VmmpPlan

PROGRESS_CHUNK_S = 1.0
"""Simulated time between progress reports (s)."""


LOGGER_PREFIX = "log_"
"""Name prefix of the diagram's VectorLogSinks; the rest of the name is the log field."""

MPC_SOLVE_LOGGER = "mpc_solve_log"
"""Name of the sink that samples the MPC's ``solver_stats`` once per control period."""

GOAL_REACHED_PORT = "goal_reached"
"""Output port of a closed-loop diagram that reads 1 once the run's goal is reached (for a
grasp task: once the task is complete)."""

TASK_SUPERVISOR = "task_supervisor"
"""Name of the TaskSupervisor subsystem of a grasp-task diagram."""

LIVE_VIEW = "live_view"
"""Name of the MeshcatLiveView subsystem of a diagram built with a Meshcat (``--meshcat``)."""


FOOTPRINT_CLEARANCE = "footprint_clearance"
"""Name of the FootprintClearance subsystem (the collision witness) of every diagram."""


def footprint_clearance_system(view: ScenarioView, params: Params) -> FootprintClearance:
    """The run's FootprintClearance (``view``: RunPlan.view): the scenario's obstacles, the
    manipulandum too unless the run grasps it (a grasp ends pressing on it by design), and the
    workspace walls."""
    obstacles = list(view.obstacles)
    if view.object_polygon is not None and not view.grasp:
        obstacles.append(view.object_polygon)
    return FootprintClearance(obstacles, view.workspace_bounds, params)


def _schedule_sources(builder: DiagramBuilder, steps: Sequence[ScheduleStep]) -> tuple[Any, Any]:
    """ZOH trajectory sources replaying the scenario's velocity and stiffness schedule."""
    breaks = np.concatenate([[0.0], np.cumsum([s.duration_s for s in steps])])
    # ZeroOrderHold takes one sample per break; the last one only closes the final step.
    velocity = np.array([s.velocity_command for s in steps] + [steps[-1].velocity_command]).T
    stiffness = np.array([s.stiffness for s in steps] + [steps[-1].stiffness]).T
    velocity_source = builder.AddNamedSystem(
        "velocity_schedule", TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, velocity))
    )
    # stiffness 1 -> +1 (melt), 0 -> -1 (solidify): the FSM's request encoding.
    request_source = builder.AddNamedSystem(
        "stiffness_request_schedule",
        TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, 2.0 * stiffness - 1.0)),
    )
    return velocity_source.get_output_port(), request_source.get_output_port()


def _goal_reference(
    builder: DiagramBuilder,
    goal_configuration: list[float] | None,
    grasp: bool,
    plan: VmmpPlan | None,
    params: Params,
) -> tuple[Any, Any]:
    """The controller's goal: the VMMP plan's waypoints when planned, else the scenario's goal
    (``goal_configuration``); ``grasp``: the run is a grasp task."""
    if plan is None:
        goal = builder.AddNamedSystem(
            "goal", ConstantVectorSource(np.asarray(goal_configuration, dtype=float))
        )
        return goal.get_output_port(), None
    from twosr_drake.control.tracking import local_tolerances
    from twosr_drake.systems.vmmp_source import VmmpTrajectorySource

    # A grasp task's supervisor sets goals of its own after the traverse: its source keeps
    # the loose tolerances (the MPC and the controller do not read them, _add_task).
    tolerances = (
        None
        if grasp
        else local_tolerances(plan.waypoints, plan.waypoint_clearances_m, plan.margin_m, params)
    )
    source = builder.AddNamedSystem(
        "vmmp_source", VmmpTrajectorySource(plan.waypoints, params, tolerances=tolerances)
    )
    return source.GetOutputPort("reference_configuration"), source


def _add_mocap(
    builder: DiagramBuilder, configuration: Any, noise: NoiseParams, period_s: float
) -> Any:
    """MocapSensor fed by Drake RandomSources (seeded by SetRandomContext); its output port."""
    sensor = builder.AddNamedSystem("mocap", MocapSensor(noise, period_s))
    normal = builder.AddNamedSystem(
        "mocap_noise", RandomSource(RandomDistribution.kGaussian, 5, period_s)
    )
    uniform = builder.AddNamedSystem(
        "mocap_dropout", RandomSource(RandomDistribution.kUniform, 1, period_s)
    )
    builder.Connect(configuration, sensor.GetInputPort("configuration"))
    builder.Connect(normal.get_output_port(), sensor.GetInputPort("standard_normal"))
    builder.Connect(uniform.get_output_port(), sensor.GetInputPort("uniform"))
    return sensor.GetOutputPort("measured_configuration")


@dc.dataclass(frozen=True)
class _Task:
    """What a grasp task's systems are made from (make_simulation_diagram reads it off the
    run): the grasp plan, the transport path (bezier_path samples, (n, 3)), the object's
    speed along it (m/s) and the supervisor's first goal (the VMMP plan's first waypoint)."""

    grasp_plan: GraspPlan
    path: np.ndarray
    speed_m_s: float
    initial_goal: np.ndarray


def _add_task(
    builder: DiagramBuilder,
    task: _Task,
    params: Params,
    station: Any,
    measured: Any,
    mm: Any,
    mpc: Any,
    vmmp_source: Any,
    logged: dict,
) -> None:
    """The grasp task's supervisor and transport controller between the controllers and the
    station (paper 5: traverse, pre-grasp, final contact, transport)."""
    from twosr_drake.systems.task_supervisor import TaskSupervisor
    from twosr_drake.systems.transport_controller import TransportController

    supervisor = builder.AddNamedSystem(
        TASK_SUPERVISOR,
        TaskSupervisor(task.grasp_plan, task.path[-1, :2], params, initial_goal=task.initial_goal),
    )
    transport = builder.AddNamedSystem(
        "transport_controller", TransportController(task.path, task.speed_m_s, params)
    )
    for target in (supervisor, transport):
        builder.Connect(measured, target.GetInputPort("configuration"))
        builder.Connect(station.GetOutputPort("object_pose"), target.GetInputPort("object_pose"))
    if station.HasOutputPort("contact_force"):
        builder.Connect(
            station.GetOutputPort("contact_force"), supervisor.GetInputPort("contact_force")
        )
    builder.Connect(
        vmmp_source.GetOutputPort("reference_configuration"),
        supervisor.GetInputPort("traverse_reference"),
    )
    builder.Connect(
        vmmp_source.GetOutputPort("plan_complete"), supervisor.GetInputPort("traverse_complete")
    )
    builder.Connect(mm.GetOutputPort("target_reached"), supervisor.GetInputPort("target_reached"))
    builder.Connect(mm.GetOutputPort("target_reached"), vmmp_source.GetInputPort("target_reached"))
    builder.Connect(
        supervisor.GetOutputPort("goal_configuration"), mm.GetInputPort("goal_configuration")
    )
    builder.Connect(supervisor.GetOutputPort("task_phase"), transport.GetInputPort("task_phase"))
    builder.Connect(mpc.GetOutputPort("velocity_command"), transport.GetInputPort("motion_command"))
    builder.Connect(
        transport.GetOutputPort("velocity_command"), station.GetInputPort("velocity_command")
    )
    builder.ExportOutput(supervisor.GetOutputPort("task_complete"), GOAL_REACHED_PORT)
    logged.update(
        velocity_command=transport.GetOutputPort("velocity_command"),
        task_phase=supervisor.GetOutputPort("task_phase"),
        transport_reference=transport.GetOutputPort("transport_reference"),
        waypoint_index=vmmp_source.GetOutputPort("waypoint_index"),
    )


def _connect_live_view(builder: DiagramBuilder, live_view: Any, logged: dict) -> None:
    """The MeshcatLiveView fed by the logged ports: the physical stiffness when simulated, the
    FSM's belief on the robot (which measures no phase), the object's pose when it moves."""
    shown = builder.AddNamedSystem(LIVE_VIEW, live_view)
    builder.Connect(logged["configuration"], shown.GetInputPort("configuration"))
    builder.Connect(
        logged.get("stiffness", logged["believed_stiffness"]), shown.GetInputPort("stiffness")
    )
    if shown.HasInputPort("object_pose"):
        builder.Connect(logged["object_pose"], shown.GetInputPort("object_pose"))


def _run_plan(
    run: RunPlan | Scenario,
    controller: str | None,
    plan: VmmpPlan | None,
    duration_s: float | None = None,
) -> RunPlan:
    """``run`` itself, or a Scenario prepared (``prepare_run``) with these settings."""
    if isinstance(run, RunPlan):
        if controller not in (None, run.controller) or plan is not None or duration_s is not None:
            raise ValueError(
                "a RunPlan has its controller, plan and budget decided: pass them to prepare_run"
            )
        return run
    return prepare_run(
        run, controller=controller or "closed_loop", duration_s=duration_s, vmmp_plan=plan
    )


def make_simulation_diagram(
    run: RunPlan | Scenario,
    *,
    controller: str | None = None,
    plan: VmmpPlan | None = None,
    station: Diagram | None = None,
    meshcat: Any = None,
) -> Diagram:
    """Build the simulation diagram of a run, named ``twosr_<scenario name>``.

    Its subsystems are named (``station``, ``stiffness_fsm``, ``curvature_estimator``,
    ``mm_controller``, ``mpc``, ``goal`` or ``vmmp_source``, the schedule sources, and one
    ``log_<field>`` VectorLogSink per SimulationLog field). A closed-loop diagram exports the output port ``goal_reached``.

    A grasp scenario (``goal: {grasp: true}``) runs the whole task: VMMP to the grasp's
    approach configuration (``RunPlan.vmmp_plan``), then the ``task_supervisor`` (TaskSupervisor)
    sets the motion controller's goal through pre-grasp and final contact, and the
    ``transport_controller`` (TransportController) drives the robot during transport;
    ``goal_reached`` is the supervisor's ``task_complete``.

    Args:
        run: the run (``run_plan.prepare_run``); a Scenario is prepared here with
            ``controller`` and ``plan``.
        controller: with a Scenario, "closed_loop" (the default: M&M controller +
            mode-switched MPC + stiffness FSM) or "schedule" (replay ``scenario.schedule``
            open loop through the FSM).
        plan: with a Scenario, a VmmpPlan to follow instead of planning one.
        station: the robot station to control; default the simulated
            ``MakeRobotStation(scenario)``. Pass ``MakeRobotStation(scenario, hardware=True,
            ...)`` to run the same controllers on the real robot (real-time rate 1).
        meshcat: a pydrake Meshcat to show the run in live (the ``live_view`` subsystem,
            systems/meshcat_live_view.py); None: no live view.
    """
    run = _run_plan(run, controller, plan)
    view, controller, plan = run.view, run.controller, run.vmmp_plan
    # Everything is read from the run first, as plain values, and the systems made from its
    # view (the collision witness, the station, the live view) are made before the builder
    # wires them: nothing below reads the run again.
    # The collision witness measures the robot's own footprint (params.robot, the scenario's).
    clearance_system = footprint_clearance_system(view, view.params)
    # The noisy twin (scenario.noise, off by default): the controllers get the nominal
    # parameters at the noisy loop's period; the simulated robot's drawn gains and thermal
    # numbers go into each context (randomize_context), only the object's caster drag (a
    # MultibodyPlant number) is drawn into the station here.
    noise = calibrated_noise(view.noise, view.params)
    params = controller_params(view.params, noise)
    noisy, mocap = noise.enabled, noise.mocap_enabled
    transport_path = (
        None
        if view.transport_points is None
        else bezier_path(view.transport_points, params.transport.path_samples)
    )
    task = None
    if controller == "closed_loop" and view.grasp:
        # A task run: prepare_run planned its grasp and route, and the scenario has a transport.
        assert (
            transport_path is not None
            and view.transport_speed_m_s is not None
            and run.grasp_plan is not None
            and plan is not None
        )
        task = _Task(run.grasp_plan, transport_path, view.transport_speed_m_s, plan.waypoints[0])
    simulated = station is None
    if simulated:
        station_params = view.params
        if noisy:
            truth = true_params(view.params, noise, view.random_seed)
            station_params = dc.replace(view.params, object=truth.object)
        station = MakeRobotStation(dc.replace(view, params=station_params))
    assert station is not None
    live_view = None
    if meshcat is not None:
        from twosr_drake.systems.meshcat_live_view import MeshcatLiveView

        live_view = MeshcatLiveView(
            meshcat,
            view,
            waypoints=None if plan is None else plan.waypoints,
            transport_xy=None if transport_path is None else transport_path[:, :2],
            moving_object=station.HasOutputPort("object_pose"),
        )
    builder = DiagramBuilder()
    station = builder.AddSystem(station)
    fsm = add_stiffness_fsm(builder, station, params)
    logged = {
        name: station.GetOutputPort(name)
        for name in (
            "configuration",
            "wheel_velocities",
            "sensor_temperature",
            "stiffness",
            "alloy_temperature",
            "object_pose",
            "contact_force",
            "hardware_fault",
            "measurement_wall_s",
        )
        if station.HasOutputPort(name)
    }
    if station.HasOutputPort("measurement_wall_s"):
        # The robot's heat is applied in wall time: the monitor times it so (StiffnessFSM).
        builder.Connect(
            station.GetOutputPort("measurement_wall_s"), fsm.GetInputPort("measurement_wall_s")
        )
    logged.update(
        {
            name: fsm.GetOutputPort(name)
            for name in ("heater_duty", "believed_stiffness", "transition_in_progress", "fsm_state")
        }
    )
    clearance = builder.AddNamedSystem(FOOTPRINT_CLEARANCE, clearance_system)
    builder.Connect(station.GetOutputPort("configuration"), clearance.GetInputPort("configuration"))
    logged.update(footprint_clearance=clearance.GetOutputPort("footprint_clearance"))
    if controller == "schedule":
        velocity, request = _schedule_sources(builder, view.schedule)
        builder.Connect(velocity, station.GetInputPort("velocity_command"))
        builder.Connect(request, fsm.GetInputPort("stiffness_request"))
        logged.update(velocity_command=velocity, stiffness_request=request)
    else:
        goal, vmmp_source = _goal_reference(builder, view.goal, view.grasp, plan, params)
        estimator, mm, mpc = add_controllers(builder, fsm, params)
        if task is None:
            builder.Connect(goal, mm.GetInputPort("goal_configuration"))
        measured = station.GetOutputPort("configuration")
        if simulated and mocap:
            measured = _add_mocap(builder, measured, noise, params.control.control_period_s)
            logged.update(measured_configuration=measured)
        builder.Connect(measured, estimator.GetInputPort("measured_configuration"))
        if vmmp_source is not None and task is None:
            # Follow the plan between waypoints: the leg for the MPC's horizon, each
            # waypoint's tolerances and speed (control.tracking). A grasp task's supervisor
            # sets goals of its own after the traverse, so its MPC aims at them directly.
            builder.Connect(vmmp_source.GetOutputPort("leg_start"), mpc.GetInputPort("leg_start"))
            builder.Connect(
                vmmp_source.GetOutputPort("speed_fraction"), mpc.GetInputPort("speed_fraction")
            )
            builder.Connect(vmmp_source.GetOutputPort("tolerances"), mm.GetInputPort("tolerances"))
        logged.update(
            {
                name: mm.GetOutputPort(name)
                for name in (
                    "stiffness_request",
                    "reference_configuration",
                    "mode",
                    "hold",
                    "target_reached",
                    "phase",
                )
            }
        )
        logged.update(
            velocity_command=mpc.GetOutputPort("velocity_command"),
            solver_stats=mpc.GetOutputPort("solver_stats"),
        )
        # One sample per MPC update gives each solve's time once (after a collision the log
        # ends on an extra sample at the touch, which would repeat the last one).
        LogVectorOutput(
            mpc.GetOutputPort("solver_stats"), builder, params.control.control_period_s
        ).set_name(MPC_SOLVE_LOGGER)
        if task is not None:
            _add_task(builder, task, params, station, measured, mm, mpc, vmmp_source, logged)
        elif vmmp_source is None:
            builder.Connect(
                mpc.GetOutputPort("velocity_command"), station.GetInputPort("velocity_command")
            )
            builder.ExportOutput(mm.GetOutputPort("target_reached"), GOAL_REACHED_PORT)
        else:
            builder.Connect(
                mpc.GetOutputPort("velocity_command"), station.GetInputPort("velocity_command")
            )
            builder.Connect(
                mm.GetOutputPort("target_reached"), vmmp_source.GetInputPort("target_reached")
            )
            logged.update(waypoint_index=vmmp_source.GetOutputPort("waypoint_index"))
            builder.ExportOutput(vmmp_source.GetOutputPort("plan_complete"), GOAL_REACHED_PORT)
    if live_view is not None:
        _connect_live_view(builder, live_view, logged)
    # Sampled on the controllers' instants, one sample per command: a sample between them
    # would end an integrator step there (a publish is an event), for no new command.
    for name, port in logged.items():
        LogVectorOutput(port, builder, params.control.control_period_s).set_name(
            LOGGER_PREFIX + name
        )
    diagram = builder.Build()
    diagram.set_name(f"twosr_{view.name}")
    return diagram


def set_run_parameters(
    diagram: Diagram,
    context: Any,
    *,
    physics: Params | None = None,
    controller: Params | None = None,
    noise: NoiseParams | None = None,
) -> None:
    """Give one context of a simulation diagram its own numbers (Drake numeric parameters).

    Every number written here is read from the context in every calculation, so two
    contexts of one diagram run different physics and control numbers side by side.

    Args:
        diagram: built by make_simulation_diagram.
        context: the diagram's root context.
        physics: the simulated robot: the plant's actuation gains (``robot.efficiency``) and
            the thermal bridge (``thermal``; its state restarts at that ambient temperature).
        controller: the controllers: the FSM's thresholds (``fsm``), the MPC's weights and
            limits and the supervisor's tolerances (``control``). Periods, horizons, solver
            and strategy are the diagram's own.
        noise: the motion-capture sensor's standard deviations and dropout probability.
    """

    def sub(system: Any) -> Any:
        return system.GetMyMutableContextFromRoot(context)

    if physics is not None:
        station = diagram.GetSubsystemByName("station")
        plant = station.GetSubsystemByName("plant")
        bridge = station.GetSubsystemByName("thermal_bridge")
        eff = physics.robot.efficiency
        plant.set_actuation_gains(sub(plant), list(eff.rigid) + list(eff.soft))
        bridge.set_thermal_params(sub(bridge), physics.thermal)
    if controller is not None:
        fsm = diagram.GetSubsystemByName("stiffness_fsm")
        fsm.set_fsm_params(sub(fsm), controller.fsm)
        if diagram.HasSubsystemNamed("mpc"):
            mpc = diagram.GetSubsystemByName("mpc")
            mpc.set_mpc_params(sub(mpc), controller.control)
            mm = diagram.GetSubsystemByName("mm_controller")
            mm.set_supervisor_params(sub(mm), controller.control)
    if noise is not None and diagram.HasSubsystemNamed("mocap"):
        mocap = diagram.GetSubsystemByName("mocap")
        mocap.set_mocap_noise(sub(mocap), noise)


def randomize_context(diagram: Diagram, context: Any, scenario: Scenario | ScenarioView) -> None:
    """Draw a run's randomness into a context of its diagram, from ``scenario.random_seed``
    (the run's view or its Scenario: both carry the seed, the noise and the parameters).

    ``Diagram.SetRandomContext`` (the motion-capture RandomSources; it also resets state and
    parameters to their defaults), then, with the noisy twin on and a simulated station, the
    run's drawn actuation gains and thermal numbers (``noise.true_params``) as the context's
    numeric parameters. pydrake does not let a Python system override SetRandomParameters
    (checked with Drake 1.51), so the per-run draws are written right after it.
    """
    diagram.SetRandomContext(context, context_generator(scenario.random_seed))
    station = diagram.GetSubsystemByName("station")
    if scenario.noise.enabled and station.HasSubsystemNamed("plant"):
        set_run_parameters(
            diagram,
            context,
            physics=true_params(scenario.params, scenario.noise, scenario.random_seed),
        )


def diagram_loggers(diagram: Diagram) -> dict:
    """Log field name -> VectorLogSink of a diagram built by make_simulation_diagram."""
    return {
        system.get_name()[len(LOGGER_PREFIX) :]: system
        for system in diagram.GetSystems()
        if system.get_name().startswith(LOGGER_PREFIX)
    }


@dc.dataclass
class SimulationLog:
    """Time-aligned arrays of one run; every signal's first axis matches ``time``.

    Fields:
        time: sample times (s), every ``control.control_period_s`` on the controllers' instants
            (each sample is taken before that instant's updates: a command logged at t_k is the
            one held over the period that ends there).
        signals: name -> array (n_samples, width): ``configuration`` (5), ``stiffness``
            (physical, 2), ``believed_stiffness`` (2), ``sensor_temperature`` (2, degC),
            ``alloy_temperature`` (2), ``heater_duty`` (2), ``velocity_command`` (5),
            ``wheel_velocities`` (4, rad/s), ``stiffness_request`` (2), ``fsm_state`` (2),
            ``transition_in_progress`` (1) and, in closed loop, ``target_reached`` (1),
            ``reference_configuration`` (5), ``mode`` (2), ``hold`` (1), ``phase`` (1),
            ``solver_stats`` (4: solve time s, status, iterations, failures). With a
            manipulandum: ``object_pose`` (3: x, y, yaw) and, simulated, ``contact_force``
            (3: the robot's force on the object fx, fy in N and moment tau_z in N m, world).
            A hardware run adds ``hardware_fault`` (1: the interface's latched HardwareFault
            code, 0 while healthy) and ``measurement_wall_s`` (1: the wall-clock time of the
            latest measurement, s since the run started; NaN before the first). A grasp task adds ``task_phase`` (1: 0 traverse, 1 pre-grasp, 2 final contact,
            3 transport, 4 done) and ``transport_reference`` (3: the transport MPC's reference
            point x, y, path heading; NaN before transport); its ``velocity_command`` is the
            command applied (the transport controller's during transport). Every run logs
            ``footprint_clearance`` (1: the wheel-inclusive footprint's distance to the
            obstacles, the manipulandum unless the run grasps it, and the walls, m;
            systems/footprint_clearance.py). Each is also an attribute: ``log.configuration``.
        solve_times_s: wall time of every MPC solve of the run (not time-aligned), sampled once
            per control period from the MPC's context.
        termination: why the run ended: "goal_reached", "task_complete" (a grasp task),
            "collision" (the footprint met an obstacle or a wall: the run ends at that
            instant, its last sample), "time_budget" or "schedule_complete".
        wall_time_s: wall-clock time of the simulation.
        scenario_name: the scenario's name.
        cpu_time_s: CPU time of this process during the simulation (NaN when not measured);
            on a loaded machine the closed-loop speed figure to prefer over the wall time.
        step_counts: what the simulator did (STEP_COUNTS keys: integrator steps, steps shortened
            by error control, derivative evaluations, publishes, discrete and unrestricted
            updates); empty for a loaded log (not saved).
    """

    time: np.ndarray
    signals: dict[str, np.ndarray]
    termination: str
    wall_time_s: float
    scenario_name: str
    solve_times_s: np.ndarray = dc.field(default_factory=lambda: np.zeros(0))
    cpu_time_s: float = math.nan
    step_counts: dict[str, int] = dc.field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        signals: dict[str, np.ndarray] = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name]
        raise AttributeError(name)

    @property
    def min_clearance_m(self) -> float:
        """The smallest ``footprint_clearance`` over the logged samples (m), 0 after a
        collision; NaN for a log saved without it."""
        values = self.signals.get("footprint_clearance")
        return float(np.min(values)) if values is not None and len(values) else math.nan

    @property
    def simulated_s(self) -> float:
        return float(self.time[-1] - self.time[0]) if len(self.time) else 0.0

    @property
    def realtime_factor(self) -> float:
        return self.simulated_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    @property
    def cpu_realtime_factor(self) -> float:
        """Simulated seconds per CPU second (NaN when the CPU time was not measured)."""
        return self.simulated_s / self.cpu_time_s if self.cpu_time_s > 0 else math.nan

    def stiffness_transitions(self) -> np.ndarray:
        """Number of physical phase changes of each segment during the run."""
        transitions: np.ndarray = np.abs(np.diff(self.signals["stiffness"], axis=0)).sum(axis=0)
        return transitions.astype(int)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        # One dict: mypy matches a ** of arrays against savez_compressed's allow_pickle.
        arrays: dict[str, Any] = dict(
            time=self.time,
            termination=self.termination,
            wall_time_s=self.wall_time_s,
            scenario_name=self.scenario_name,
            solve_times_s=self.solve_times_s,
            cpu_time_s=self.cpu_time_s,
            **self.signals,
        )
        np.savez_compressed(path, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationLog:
        data = np.load(path, allow_pickle=False)
        meta = {
            "time",
            "termination",
            "wall_time_s",
            "scenario_name",
            "solve_times_s",
            "cpu_time_s",
        }
        # Logs saved before cpu_time_s was measured load with NaN.
        cpu = float(data["cpu_time_s"]) if "cpu_time_s" in data.files else math.nan
        return cls(
            time=data["time"],
            signals={k: data[k] for k in data.files if k not in meta},
            termination=str(data["termination"]),
            wall_time_s=float(data["wall_time_s"]),
            scenario_name=str(data["scenario_name"]),
            solve_times_s=data["solve_times_s"],
            cpu_time_s=cpu,
        )


STEP_COUNTS = (
    "integrator_steps",
    "error_control_shrinkages",
    "derivative_evaluations",
    "publishes",
    "discrete_updates",
    "unrestricted_updates",
)
"""Keys of SimulationLog.step_counts."""


def _step_counts(simulator: Simulator) -> dict[str, int]:
    """The simulator's and its integrator's counters (STEP_COUNTS) after a run."""
    integrator = simulator.get_integrator()
    return dict(
        zip(
            STEP_COUNTS,
            (
                integrator.get_num_steps_taken(),
                integrator.get_num_step_shrinkages_from_error_control(),
                integrator.get_num_derivative_evaluations(),
                simulator.get_num_publishes(),
                simulator.get_num_discrete_updates(),
                simulator.get_num_unrestricted_updates(),
            ),
        )
    )


def _collect(loggers: dict, root_context: Any) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    logs = {name: logger.FindLog(root_context) for name, logger in loggers.items()}
    times = next(iter(logs.values())).sample_times()
    # Every sink shares one periodic publish, so the samples line up.
    return times, {name: log.data().T[: len(times)] for name, log in logs.items()}


def _solve_times(diagram: Diagram, root_context: Any) -> np.ndarray:
    """Wall time of each MPC solve of the run (held periods, status -1, left out)."""
    stats: np.ndarray = diagram.GetSubsystemByName(MPC_SOLVE_LOGGER).FindLog(root_context).data()
    return np.array(stats[0, stats[1] >= 0.0], dtype=float)


def simulate(
    run: RunPlan | Scenario,
    duration_s: float | None = None,
    *,
    controller: str | None = None,
    plan: VmmpPlan | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> SimulationLog:
    """Simulate a run headlessly and return its log.

    A closed-loop run ends by itself when the goal is reached (the controller's
    ``target_reached``, or the VMMP source's ``plan_complete``) or when its time budget runs
    out; ``SimulationLog.termination`` says which.

    Args:
        run: the run (``run_plan.prepare_run``: its plans and time budget), or a Scenario
            prepared here with ``duration_s``, ``controller`` and ``plan`` (see prepare_run).
        duration_s: with a Scenario, the simulated time budget; default
            ``run_plan.default_duration_s`` (the scenario's duration_s, else the plan's
            expected duration times a margin; the schedule's length for a replay).
        controller: with a Scenario, see make_simulation_diagram.
        plan: with a Scenario, an existing VmmpPlan to follow instead of planning one.
        progress: called as progress(t_s, end_s) about once per simulated second.
    """
    run = _run_plan(run, controller, plan, duration_s)
    diagram = make_simulation_diagram(run)
    return run_simulation(diagram, run.view, run.time_budget_s, progress=progress)


def run_simulation(
    diagram: Diagram,
    scenario: Scenario | ScenarioView,
    duration_s: float | None = None,
    *,
    progress: Callable[[float, float], None] | None = None,
    realtime_rate: float | None = None,
) -> SimulationLog:
    """Simulate a diagram built by make_simulation_diagram for ``scenario`` (the run's view,
    or a Scenario read into one here); see ``simulate`` and ``run_diagram`` (the loop).
    ``duration_s`` defaults to ``run_plan.default_duration_s`` of the scenario (no plan)."""
    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    if duration_s is None:
        closed_loop = diagram.HasOutputPort(GOAL_REACHED_PORT)
        duration_s = default_duration_s(view, "closed_loop" if closed_loop else "schedule")
    return run_diagram(
        diagram, view, duration_s, progress=progress, realtime_rate=realtime_rate
    ).log


HARDWARE_CHUNK_S = 0.1
"""Wall (= simulated) time between a run on the robot's checks of its latched fault and of
its journal's flush."""

LOG_FLUSH_S = 1.0
"""The journal (log.csv) of a run on the robot is appended this often (wall s): a crash loses
at most this much."""

FAULT_LINGER_S = 1.0
"""After a hardware fault the run goes on this long (robot stopped) so the log shows it."""

STOPPED = "stopped"
"""Termination of a run ended by a stop request (SIGINT/SIGTERM in the CLI)."""

GOAL_TERMINATIONS = ("goal_reached", "task_complete")
"""Terminations of a closed loop that reached its goal (``task_complete``: a grasp task)."""


@dc.dataclass(frozen=True)
class RunResult:
    """What ``run_diagram`` returns: the log and, on the robot, the latched fault."""

    log: SimulationLog
    fault: str = ""
    """The hardware interface's latched fault, "NAME: reason"; "" when none or simulated."""


def run_diagram(
    diagram: Diagram,
    view: ScenarioView,
    end_s: float,
    *,
    progress: Callable[[float, float], None] | None = None,
    realtime_rate: float | None = None,
    stop_requested: Callable[[], bool] | None = None,
    journal: Any = None,
) -> RunResult:
    """The run loop of the simulated robot and of the real one (diagrams/run_loop.py has the
    rest of a run: signals, arming, the report), of the diagram built for the run's ``view``
    (its simulator settings, seed, noise and start temperatures; RunPlan.view).

    - pacing: ``realtime_rate`` simulated seconds per wall second (a live view,
      ``--realtime``; None or 0: as fast as it runs); a hardware station always runs at 1;
    - ends on the goal (the diagram's ``goal_reached``: "goal_reached", for a grasp task
      "task_complete"), a collision (the footprint witness: "collision", its touching sample
      ends the log), ``end_s`` ("time_budget", a replay "schedule_complete"), a stop request
      (``stop_requested()`` asked after every step: STOPPED) or on the robot a latched
      hardware fault FAULT_LINGER_S after it latched ("hardware_fault": the robot is stopped
      by then; the log shows it);
    - on the robot the stop frame goes last, whatever ended the run (an exception too): the
      legacy firmware keeps executing its last frame;
    - the log: the diagram's log sinks; ``journal`` (an IncrementalLog, diagrams/
      incremental_log.py) is appended every LOG_FLUSH_S of wall time and at the end, so a
      crash loses at most that much.

    ``progress(t_s, end_s)`` is called about once per PROGRESS_CHUNK_S simulated seconds (on
    the robot every HARDWARE_CHUNK_S).
    """
    closed_loop = diagram.HasOutputPort(GOAL_REACHED_PORT)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(view.simulator_config, simulator)
    context = simulator.get_mutable_context()
    # The run's random draws (the noisy twin's RandomSources and drawn physics) from its
    # seed, before any other initial state is set: SetRandomContext also resets the state.
    randomize_context(diagram, context, view)
    # Witness functions (phase flips, the chain stop) need an accuracy to be isolated in time.
    context.SetAccuracy(view.simulator_config.accuracy)
    station = diagram.GetSubsystemByName("station")
    interface = hardware_interface(station)
    if realtime_rate is not None:
        simulator.set_target_realtime_rate(realtime_rate)
    if interface is not None:
        # The real robot runs in real time whatever the scenario's simulator settings say.
        simulator.set_target_realtime_rate(1.0)
    elif view.start_temperatures_degC is not None:
        bridge = station.GetSubsystemByName("thermal_bridge")
        bridge.set_temperatures(
            bridge.GetMyMutableContextFromRoot(context), view.start_temperatures_degC
        )
    goal = diagram.GetOutputPort(GOAL_REACHED_PORT) if closed_loop else None
    if goal is not None or stop_requested is not None:

        def monitor(root_context: Any) -> Any:
            if stop_requested is not None and stop_requested():
                return EventStatus.ReachedTermination(diagram, STOPPED)
            if goal is not None and goal.Eval(root_context)[0] > 0.5:
                return EventStatus.ReachedTermination(diagram, "goal reached")
            return EventStatus.DidNothing()

        simulator.set_monitor(monitor)
    chunk_s = PROGRESS_CHUNK_S if interface is None else HARDWARE_CHUNK_S
    termination = "time_budget" if closed_loop else "schedule_complete"
    fault_at = None
    try:
        simulator.Initialize()
        wall_start, cpu_start = time.perf_counter(), time.process_time()
        next_flush = wall_start + LOG_FLUSH_S
        t = context.get_time()
        while t < end_s:
            status = simulator.AdvanceTo(min(end_s, t + chunk_s))
            t = context.get_time()
            if progress is not None:
                progress(t, end_s)
            if journal is not None and time.perf_counter() >= next_flush:
                journal.append(context)
                next_flush += LOG_FLUSH_S
            if status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition:
                if status.message() == COLLISION:
                    termination = COLLISION
                    # The touching configuration ends the log (the periodic samples miss it).
                    for logger in diagram_loggers(diagram).values():
                        logger.ForcedPublish(logger.GetMyContextFromRoot(context))
                elif status.message() == STOPPED:
                    termination = STOPPED
                else:
                    termination = (
                        "task_complete"
                        if diagram.HasSubsystemNamed(TASK_SUPERVISOR)
                        else "goal_reached"
                    )
                break
            if interface is not None:
                if fault_at is None and interface.GetFault(interface.GetMyContextFromRoot(context)):
                    fault_at = t
                if fault_at is not None and t >= fault_at + FAULT_LINGER_S:
                    termination = "hardware_fault"
                    break
    finally:
        if interface is not None:
            # The firmware keeps executing its last frame: always leave the robot stopped.
            interface.SendStop()
            # The periodic log sample of the last instant was taken before that instant's
            # measurement (a publish precedes the updates of its time): one more, forced, so
            # the log ends on the measurement the run ended on.
            diagram.ForcedPublish(context)
        if journal is not None:
            journal.append(context)
    wall, cpu = time.perf_counter() - wall_start, time.process_time() - cpu_start
    times, signals = _collect(diagram_loggers(diagram), context)
    solve_times = _solve_times(diagram, context) if closed_loop else np.zeros(0)
    log = SimulationLog(
        time=times,
        signals=signals,
        termination=termination,
        wall_time_s=wall,
        scenario_name=view.name,
        solve_times_s=solve_times,
        cpu_time_s=cpu,
        step_counts=_step_counts(simulator),
    )
    fault = ""
    if interface is not None:
        interface_context = interface.GetMyContextFromRoot(context)
        code = interface.GetFault(interface_context)
        if code:
            fault = f"{code.name}: {interface.GetFaultReason(interface_context)}"
    return RunResult(log=log, fault=fault)
