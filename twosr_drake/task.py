"""The A -> B -> C task of paper 5: traverse, full-body grasp, transport (pure logic, no system).

    plan = grasp_plan(view)                   # GraspPlan of the view's object and transport
    traverse = traverse_scenario(view, plan)  # the same view (or scenario), the approach its goal

The run path's functions here take the scenario's view (twosr_drake.scenario_view) or plain
values, and call nothing back in scenario_view: the run's stages hand them the view they
received. ``reference_path`` (the reports') and ``traverse_scenario`` take a Scenario too
(scenario_view's convention).

Phases (the ``task_phase`` signal): 0 traverse (VMMP to the approach configuration),
1 pre-grasp (soften, conform, solidify, rigid to the pre-grasp pose), 2 final contact (rigid,
in to the final-contact pose until the bridge touches the object), 3 transport (the
object-frame MPC pushes the object along the path), 4 done.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import enum
import math
import typing
from typing import TYPE_CHECKING

import numpy as np

from twosr_drake.control.transport import ReferencePath, bezier_path
from twosr_drake.geometry import wrap_angle
from twosr_drake.grasping import GraspPlan, plan_grasp
from twosr_drake.scenario_view import ScenarioView, view_of

if TYPE_CHECKING:
    from twosr_drake.params import Params
    from twosr_drake.scenario import Scenario


class TaskPhase(enum.IntEnum):
    """The task's phase; the value is the ``task_phase`` signal."""

    TRAVERSE = 0
    PREGRASP = 1
    FINAL_CONTACT = 2
    TRANSPORT = 3
    DONE = 4


def transport_heading_rad(control_points) -> float:
    """psi_0: heading of a transport path at its start (first toward second of its Bezier
    ``control_points``)."""
    p = np.asarray(control_points, dtype=float)
    return math.atan2(*(p[1] - p[0])[::-1])


def reference_path(scenario: Scenario | ScenarioView) -> ReferencePath:
    """The sampled Bezier reference path of the scenario's transport block (a Scenario is
    resolved here: the reports draw it from theirs)."""
    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    return ReferencePath.from_points(
        bezier_path(view.transport_points, view.params.transport.path_samples)
    )


def grasp_plan(view: ScenarioView) -> GraspPlan:
    """The grasp of the view's manipulandum for its transport path by geometry alone
    (grasping.plan_grasp; raises GraspError), the approach at grasp.approach_offset_m.

    The grasp stage of ``run_plan.prepare_run`` (diagrams.grasp_rollout.rollout_grasp_bend)
    starts from it and rolls the bend into the grasp shape out once per run.
    """
    p = view.params
    return plan_grasp(
        view.object_outline,
        view.object_pose,
        transport_heading_rad(view.transport_points),
        robot=p.robot,
        grasp=p.grasp,
        obstacles=list(view.obstacles),
    )


@typing.overload
def traverse_scenario(scenario: Scenario, plan: GraspPlan | None) -> Scenario: ...
@typing.overload
def traverse_scenario(scenario: ScenarioView, plan: GraspPlan | None) -> ScenarioView: ...
def traverse_scenario(
    scenario: Scenario | ScenarioView, plan: GraspPlan | None
) -> Scenario | ScenarioView:
    """What a grasp task's VMMP plan is made for (task A's target): a copy of the scenario (or
    of its view) whose goal is the approach configuration of ``plan`` (its grasp plan), from
    the same start among the same obstacles and object, without the grasp and the transport.

    A scenario without a grasp goal is returned unchanged (``plan`` None).
    """
    if isinstance(scenario, ScenarioView):
        grasp, name = scenario.grasp, scenario.name
    else:
        grasp, name = scenario.goal.grasp, scenario.name
    if not grasp:
        return scenario
    if plan is None:
        raise ValueError(f"scenario {name!r} is a grasp task: its traverse needs its grasp plan")
    if isinstance(scenario, ScenarioView):
        return dc.replace(
            scenario,
            goal=[float(v) for v in plan.approach],
            grasp=False,
            transport_points=None,
            transport_speed_m_s=None,
        )
    out = copy.deepcopy(scenario)
    out.goal.grasp = False
    out.goal.configuration = plan.approach.tolist()
    out.transport = None
    return out


@dc.dataclass
class TaskState:
    """What the task supervisor remembers: its phase and when the phase began (s)."""

    phase: TaskPhase = TaskPhase.TRAVERSE
    started_s: float = 0.0

    def to_vector(self) -> np.ndarray:
        return np.array([float(self.phase), self.started_s])

    @classmethod
    def from_vector(cls, v) -> TaskState:
        return cls(TaskPhase(int(round(v[0]))), float(v[1]))


class TaskSupervisorLogic:
    """The A -> B -> C sequence as a pure step function.

    Args:
        plan: the grasp (pre-grasp and final-contact configurations, grasp shape).
        path_end: [x, y] end of the transport path.
        params: all parameters (grasp, transport, control and the settle time of
            planning.source.settle_s are used).
    """

    def __init__(self, plan: GraspPlan, path_end, params):
        self.plan = plan
        self.path_end = np.asarray(path_end, dtype=float)
        self.params = params

    def step(
        self,
        state: TaskState,
        time_s: float,
        q,
        object_pose,
        contact_force,
        traverse_reference,
        traverse_complete: bool,
        target_reached: bool,
    ) -> tuple[TaskState, np.ndarray]:
        """(the new state, the goal configuration for the motion controller)."""
        q = np.asarray(q, dtype=float)
        p = self.params
        # The controller's target_reached answers the previous goal for up to two periods
        # after a switch (each system sees the other's value of the last period).
        settled = time_s - state.started_s >= p.planning.source.settle_s
        phase = state.phase
        if phase == TaskPhase.TRAVERSE and traverse_complete:
            phase = TaskPhase.PREGRASP
        elif phase == TaskPhase.PREGRASP and settled and target_reached:
            phase = TaskPhase.FINAL_CONTACT
        elif phase == TaskPhase.FINAL_CONTACT and settled and self._in_contact(q, contact_force):
            phase = TaskPhase.TRANSPORT
        elif phase == TaskPhase.TRANSPORT and (
            np.hypot(*(np.asarray(object_pose[:2], float) - self.path_end))
            <= p.transport.goal_tolerance_m
        ):
            phase = TaskPhase.DONE
        if phase != state.phase:
            state = TaskState(phase, time_s)
        return state, self.goal(phase, q, traverse_reference)

    def _in_contact(self, q, contact_force) -> bool:
        """At the final-contact pose, or the bridge pushes on the object already."""
        g, c = self.params.grasp, self.params.control
        target = self.plan.final_contact
        at_pose = (
            np.hypot(*(q[:2] - target[:2])) <= g.final_contact_tolerance_m
            and abs(float(wrap_angle(q[2] - target[2]))) <= c.angle_tolerance_rad
        )
        touching = (
            contact_force is not None
            and np.hypot(*np.asarray(contact_force, float)[:2]) > g.contact_force_threshold_n
        )
        return bool(at_pose or touching)

    def goal(self, phase: TaskPhase, q, traverse_reference) -> np.ndarray:
        if phase == TaskPhase.TRAVERSE:
            return np.asarray(traverse_reference, dtype=float)
        if phase == TaskPhase.PREGRASP:
            return self.plan.pregrasp.copy()
        if phase == TaskPhase.FINAL_CONTACT:
            return self.plan.final_contact.copy()
        # Transport and done: the motion controller holds the grasp shape where the robot is
        # (the transport controller drives the wheels).
        return np.r_[q[:3], self.plan.curvatures]


def grasp_and_transport_duration_s(
    view: ScenarioView, plan: GraspPlan, robot: Params | None = None
) -> float:
    """Expected time of the task after the traverse (s): the reshape to the grasp shape from
    cold segments (the planner's ThermalClock: melt, bend, solidify per the shape strategy),
    the rigid moves approach -> pre-grasp -> final contact at what the robot achieves of the
    MPC's limits (``robot``, default the scenario's params: modegraph.achieved_params), and
    the transport path at its speed."""
    from twosr_drake.planning.modegraph import ThermalClock, achieved_params, path_duration_s

    # A grasp task: a transport block is part of its validation.
    assert view.transport_speed_m_s is not None
    params = achieved_params(view.params if robot is None else robot)
    clock = ThermalClock(params, [params.thermal.ambient_degC] * 2)
    reshape_s, _ = clock.reshape((0.0, 0.0), tuple(plan.curvatures), clock.start)
    moves_s = path_duration_s(
        [plan.approach[:3], plan.pregrasp[:3], plan.final_contact[:3]], params
    )
    return reshape_s + moves_s + reference_path(view).length_m / view.transport_speed_m_s
