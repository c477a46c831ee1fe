"""TaskSupervisor: the A -> B -> C sequence (traverse, grasp, transport) as a Drake system."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.grasping import GraspPlan
from twosr_drake.params import Params
from twosr_drake.systems.lifetime import weak_callback
from twosr_drake.task import TaskPhase, TaskState, TaskSupervisorLogic


class TaskSupervisor(LeafSystem):
    """Chooses the motion controller's goal through the task's phases.

    Phases (``twosr_drake.task.TaskPhase``): 0 traverse (the VMMP waypoints to the approach
    configuration), 1 pre-grasp (soften, conform, solidify, rigid to the pre-grasp pose: the
    motion controller does this for the pre-grasp goal), 2 final contact (rigid, in to the
    final-contact pose until at it or touching the object), 3 transport (the transport
    controller drives), 4 done.

    Input ports:
        configuration (5): the robot's q.
        object_pose (3): [x, y, yaw] of the object.
        contact_force (3, optional): the robot's force on the object; unconnected (hardware)
            the final contact ends at the final-contact pose only.
        traverse_reference (5): the VMMP source's current waypoint.
        traverse_complete (1): the VMMP source's plan_complete.
        target_reached (1): the motion controller's target_reached.
    Output ports (state, no feedthrough):
        goal_configuration (5): to the motion controller.
        task_phase (1): the phase.
        task_complete (1): 1 once the object is within transport.goal_tolerance_m of the
            path end.

    Args:
        plan: the grasp.
        path_end: [x, y] end of the transport path.
        params: all parameters.
        initial_goal: goal output before the first update (the first waypoint).
    """

    __slots__ = ()

    def __init__(self, plan: GraspPlan, path_end, params: Params, *, initial_goal):
        super().__init__()
        self._logic = TaskSupervisorLogic(plan, path_end, params)
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._object_port = self.DeclareVectorInputPort("object_pose", 3)
        self._force_port = self.DeclareVectorInputPort("contact_force", 3)
        self._reference_port = self.DeclareVectorInputPort("traverse_reference", 5)
        self._complete_port = self.DeclareVectorInputPort("traverse_complete", 1)
        self._reached_port = self.DeclareVectorInputPort("target_reached", 1)
        self._memory_index = self.DeclareDiscreteState(BasicVector(TaskState().to_vector()))
        self._goal_index = self.DeclareDiscreteState(BasicVector(np.asarray(initial_goal, float)))
        self._phase_index = self.DeclareDiscreteState(1)
        self._done_index = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("goal_configuration", self._goal_index)
        self.DeclareStateOutputPort("task_phase", self._phase_index)
        self.DeclareStateOutputPort("task_complete", self._done_index)
        self.DeclarePeriodicDiscreteUpdateEvent(
            params.control.control_period_s, 0.0, weak_callback(self._update)
        )

    def _update(self, context, discrete_state):
        memory = TaskState.from_vector(context.get_discrete_state(self._memory_index).get_value())
        force = self._force_port.Eval(context) if self._force_port.HasValue(context) else None
        memory, goal = self._logic.step(
            memory,
            context.get_time(),
            self._q_port.Eval(context),
            self._object_port.Eval(context),
            force,
            self._reference_port.Eval(context),
            self._complete_port.Eval(context)[0] > 0.5,
            self._reached_port.Eval(context)[0] > 0.5,
        )
        discrete_state.get_mutable_vector(self._memory_index).SetFromVector(memory.to_vector())
        discrete_state.get_mutable_vector(self._goal_index).SetFromVector(goal)
        discrete_state.get_mutable_vector(self._phase_index).SetFromVector([float(memory.phase)])
        discrete_state.get_mutable_vector(self._done_index).SetFromVector(
            [float(memory.phase == TaskPhase.DONE)]
        )
        return EventStatus.Succeeded()
