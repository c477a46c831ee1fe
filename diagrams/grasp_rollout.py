"""The bend into the grasp shape, rolled out with the closed loop's own Drake systems.

    grasp = rollout_grasp_bend(view)   # a grasp task's plan, the approach backed off as the bend needs

The grasp stage of a run (``run_plan.prepare_run`` hands it the run's ScenarioView; its
helpers below take the plain values they need). ``task.grasp_plan`` (``grasping.plan_grasp``)
places the three grasp poses by geometry alone, the approach at
``grasp.approach_offset_m``. The robot bends into the grasp shape standing at the approach
pose, and under the soft kinematics the bend moves more than the bridge: with one LU standing,
the other drags the body frame around it (twosr_drake.kinematics). How far is what the closed
loop does, so it is simulated here with the run's own systems (``bend_diagram``: the station's
plant and thermal bridge, the StiffnessFSM, the M&M controller and the mode-switched MPC,
melting, bending and solidifying as a run does), from the approach pose and straight shape,
segments at ambient temperature, with the task's pre-grasp configuration as the goal (what
the task supervisor asks for after the traverse). The bend is the configurations sampled
every control period from the start until the supervisor is rigid again, and between the
samples so that no body point moves more than ``planning.execution.check_step_m``
(geometry.interpolate_configurations).

The closed loop is invariant under a translation of the plane, so the bend from an approach
further out along the push direction d is the same bend translated. The plan keeps the
smallest approach offset (from approach_offset_m up, in approach_backoff_step_m steps, up to
approach_max_offset_m) from which

- the swept footprint (wheels included, shapely) keeps ``grasp.reshape_clearance_m`` from the
  object,
- the swept footprint keeps ``grasp.reshape_clearance_m`` from every obstacle and the
  workspace walls (planning.execution.footprint_clearances, the planner's check),
- the rigid move from where the bend ends to pre-grasp, shape held, does not touch the object.

No offset: GraspError saying what the bend comes too close to (ConfigError ``goal.grasp``
from rollout_grasp_bend).
"""

from __future__ import annotations

import dataclasses as dc
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import shapely
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorStatus
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from twosr_drake import task
from twosr_drake.clearance import footprints
from twosr_drake.control.supervisor import Phase
from twosr_drake.diagrams.closed_loop import add_controllers, add_stiffness_fsm
from twosr_drake.diagrams.station import MakeSimulatedStation
from twosr_drake.errors import ConfigError
from twosr_drake.geometry import interpolate_configurations, tangent
from twosr_drake.grasping import GraspError, GraspPlan

if TYPE_CHECKING:
    from pydrake.systems.analysis import SimulatorConfig
    from shapely.geometry import Polygon

    from twosr_drake.params import Params
    from twosr_drake.scenario_view import ScenarioView

BEND_PHASES = (Phase.TRANSITION, Phase.SHAPE)
"""The supervisor phases of the bend: from the first melt request until the segments are
solid again; MOVE or REACHED ends it."""

BEND_LOGGER = "log_configuration"
"""Name of the bend diagram's configuration logger."""


def bend_budget_s(grasp_plan: GraspPlan, params: Params) -> float:
    """Simulated time the bend run gets (s): the planner's estimate of the reshape from cold
    segments (its ThermalClock: melt, bend, solidify per the shape strategy) and of the rigid
    move to pre-grasp, times planning.execution.duration_margin (the margin every run's budget has)."""
    from twosr_drake.planning.modegraph import ThermalClock, path_duration_s

    clock = ThermalClock(params, [params.thermal.ambient_degC] * 2)
    reshape_s, _ = clock.reshape((0.0, 0.0), tuple(grasp_plan.curvatures), clock.start)
    move_s = path_duration_s([grasp_plan.approach[:3], grasp_plan.pregrasp[:3]], params)
    return (reshape_s + move_s) * params.planning.execution.duration_margin


def bend_diagram(params: Params, start, goal) -> Diagram:
    """The closed loop of a run without its task and logs, from configuration ``start`` to
    ``goal``: the simulated station (diagrams.station.MakeSimulatedStation: plant, thermal
    bridge, segments at the thermal ambient temperature as the planner's reshape times
    assume; no object, no obstacles: the swept footprint is measured against them afterwards,
    for every approach offset), StiffnessFSM, MotionMorphologyController and
    ModeSwitchedMPC, wired as every run wires them (diagrams.closed_loop), the goal a
    constant source; it exports the station's ``configuration`` and the controller's
    ``phase``. The parameters are the nominal robot's (no noisy twin: the plan is made for
    it). Built here rather than through make_simulation_diagram so that preparing a run
    (run_plan.prepare_run, which the simulation calls) does not import the simulation."""
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeSimulatedStation(params, start))
    fsm = add_stiffness_fsm(builder, station, params)
    estimator, mm, mpc = add_controllers(builder, fsm, params)
    goal_source = builder.AddNamedSystem(
        "goal", ConstantVectorSource(np.asarray(goal, dtype=float))
    )
    builder.Connect(goal_source.get_output_port(), mm.GetInputPort("goal_configuration"))
    builder.Connect(
        station.GetOutputPort("configuration"), estimator.GetInputPort("measured_configuration")
    )
    builder.Connect(mpc.GetOutputPort("velocity_command"), station.GetInputPort("velocity_command"))
    builder.ExportOutput(station.GetOutputPort("configuration"), "configuration")
    builder.ExportOutput(mm.GetOutputPort("phase"), "phase")
    # One sample per control period: the controller's updates and the MPC's held commands.
    LogVectorOutput(
        station.GetOutputPort("configuration"), builder, params.control.control_period_s
    ).set_name(BEND_LOGGER)
    diagram = builder.Build()
    diagram.set_name("twosr_grasp_bend")
    return diagram


def roll_out_bend(
    grasp_plan: GraspPlan, params: Params, simulator_config: SimulatorConfig
) -> np.ndarray:
    """The configurations (n, 5) the closed loop passes through while it bends from the
    approach configuration into the grasp shape (module docstring), the approach first: the
    bend_diagram from grasp_plan.approach to grasp_plan.pregrasp (what the task supervisor
    asks for after the traverse), simulated with the run's ``simulator_config``.

    Raises:
        GraspError: the supervisor was still bending when the budget (bend_budget_s) ran out.
    """
    budget_s = bend_budget_s(grasp_plan, params)
    diagram = bend_diagram(params, grasp_plan.approach, grasp_plan.pregrasp)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(simulator_config, simulator)
    context = simulator.get_mutable_context()
    # Witness functions (phase flips, the chain stop) need an accuracy to be isolated in time.
    context.SetAccuracy(simulator_config.accuracy)
    phase = diagram.GetOutputPort("phase")

    def bent(root_context):
        # The controller starts in TRANSITION; the bend is over once it is rigid again.
        if int(phase.Eval(root_context)[0]) not in BEND_PHASES:
            return EventStatus.ReachedTermination(diagram, "bent")
        return EventStatus.DidNothing()

    simulator.set_monitor(bent)
    simulator.Initialize()
    status = simulator.AdvanceTo(budget_s)
    if status.reason() != SimulatorStatus.ReturnReason.kReachedTerminationCondition:
        raise GraspError(
            f"bending into the grasp shape {np.round(grasp_plan.curvatures, 1).tolist()} "
            f"1/m did not finish within {budget_s:.0f} s of simulated time"
        )
    logger = diagram.GetSubsystemByName(BEND_LOGGER)
    logger.ForcedPublish(logger.GetMyContextFromRoot(context))
    bend = interpolate_configurations(
        logger.FindLog(context).data().T,
        params.robot,
        params.planning.execution.check_step_m,
    )
    # The plant and the interpolation wrap the heading to [-pi, pi); the bend continues on
    # the approach's branch (the rigid move to pre-grasp is interpolated from its end).
    heading = np.unwrap(bend[:, 2])
    bend[:, 2] = (heading - heading[0]) + grasp_plan.approach[2]
    return bend


def approach_at(grasp_plan: GraspPlan, offset_m: float, tangent_offset_m: float) -> np.ndarray:
    """The approach configuration offset_m out from the grasp point along the push direction
    (grasping.plan_grasp's construction: straight shape, the grasp heading)."""
    xy = (
        grasp_plan.grasp_point
        + offset_m * grasp_plan.push_direction
        + tangent_offset_m * tangent(grasp_plan.grasp_heading_rad)
    )
    return np.r_[xy, grasp_plan.grasp_heading_rad, 0.0, 0.0]


def rollout_grasp_bend(view: ScenarioView) -> GraspPlan:
    """The grasp plan of a grasp task's view (``view.grasp``): its poses by geometry
    (task.grasp_plan), the approach backed off where the bend into the grasp shape, rolled out
    with the closed loop's Drake systems, would come too close to the object, an obstacle or a
    wall (module docstring).

    The grasp stage of ``twosr_drake.run_plan.prepare_run``, called once per run with the
    run's view; roll_out_bend simulates the bend once, clear_bend picks the approach offset,
    both from the plain values they need.

    Returns:
        task.grasp_plan's plan with ``approach`` backed off along the push direction to the
        smallest offset that clears (unchanged when the spec's offset does).

    Raises:
        ConfigError: ``goal.grasp`` when there is no grasp of that object (bad input: no
            planner setting can fix it): plan_grasp finds none, no approach offset up to
            grasp.approach_max_offset_m clears the bend (the message names what it comes too
            close to: the object, an obstacle or a wall), or the bend run did not finish.
    """
    params = view.params
    assert view.object_polygon is not None, "a grasp task's scenario has a manipulandum"
    try:
        geometric = task.grasp_plan(view)
        first = approach_at(
            geometric, params.grasp.approach_offset_m, params.grasp.tangent_offset_m
        )
        plan = dc.replace(geometric, approach=first)
        return clear_bend(
            plan,
            roll_out_bend(plan, params, view.simulator_config),
            params,
            view.object_polygon,
            view.obstacles,
            view.workspace_bounds,
        )
    except GraspError as e:
        raise ConfigError("goal.grasp", str(e)) from None


def clear_bend(
    grasp_plan: GraspPlan,
    bend,
    params: Params,
    obj: Polygon,
    obstacles: Sequence[Polygon],
    walls: tuple[float, float, float, float],
) -> GraspPlan:
    """The smallest approach offset from which ``bend`` (roll_out_bend's configurations from
    grasp_plan.approach, at grasp.approach_offset_m), translated along the push direction,
    clears the object (``obj``, placed in the world), the ``obstacles`` and the workspace's
    ``walls`` (x_min, y_min, x_max, y_max); see rollout_grasp_bend."""
    from twosr_drake.planning.execution import footprint_clearances

    grasp, robot = params.grasp, params.robot
    obstacles = list(obstacles)
    first = grasp_plan.approach
    bend = np.asarray(bend, dtype=float)
    blocked: dict[str, list[float]] = {}
    offset = grasp.approach_offset_m
    # The offsets are sums of steps: the last one may land a rounding error past the maximum.
    while offset <= grasp.approach_max_offset_m + 1e-9:
        approach = approach_at(grasp_plan, offset, grasp.tangent_offset_m)
        sweep = bend + np.r_[approach[:2] - first[:2], 0.0, 0.0, 0.0]
        to_object = float(shapely.distance(footprints(sweep, robot), obj).min())
        to_obstacles = float(footprint_clearances(sweep, obstacles, walls, params).min())
        if to_object < grasp.reshape_clearance_m:
            blocked.setdefault("the object", []).append(offset)
        if to_obstacles < grasp.reshape_clearance_m:
            blocked.setdefault("an obstacle or a wall", []).append(offset)
        if to_object >= grasp.reshape_clearance_m and to_obstacles >= grasp.reshape_clearance_m:
            # The rigid move from where the bend ends to pre-grasp, shape held.
            end, target = sweep[-1], grasp_plan.pregrasp
            steps = max(
                2, math.ceil(np.hypot(*(end[:2] - target[:2])) / grasp.approach_backoff_step_m) + 1
            )
            moves = [
                np.r_[(1 - w) * end[:3] + w * target[:3], target[3:]]
                for w in np.linspace(0, 1, steps)
            ]
            if not shapely.intersects(footprints(np.array(moves), robot), obj).any():
                # The approach's own footprint is the sweep's first: checked above.
                return dc.replace(grasp_plan, approach=approach)
            blocked.setdefault("the object on the rigid move to pre-grasp", []).append(offset)
        offset += grasp.approach_backoff_step_m
    where = "; ".join(
        f"{what} at {len(at)} of them ({min(at):.3f}..{max(at):.3f} m)"
        for what, at in blocked.items()
    )
    raise GraspError(
        f"bending into the grasp shape {np.round(grasp_plan.curvatures, 1).tolist()} 1/m comes "
        f"within {grasp.reshape_clearance_m} m of what it must clear from every approach offset "
        f"{grasp.approach_offset_m}..{grasp.approach_max_offset_m} m along the push direction: "
        f"{where}"
    )
