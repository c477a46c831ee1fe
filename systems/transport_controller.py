"""TransportController: the object-frame MPC of paper 5.3 driving the robot in the transport phase."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.control.transport import (
    ReferencePath,
    TransportMpc,
    adjoint_robot_twist,
    limit_rigid_twist,
    object_heading_offset,
)
from twosr_drake.params import Params
from twosr_drake.systems.lifetime import weak_callback
from twosr_drake.task import TaskPhase


class TransportController(LeafSystem):
    """Pushes the grasped object along the reference path while the task is in transport.

    Every ``transport.control_period_s`` in the transport phase: the object-frame MPC
    (``TransportMpc``) gives the object twist in the object's heading frame; the adjoint of
    the grasp's rigid offset maps it to the robot twist, scaled into the rigid velocity box and
    the wheel limits. The object's heading frame is its frame turned by the path heading minus
    its yaw at the start of transport, so the MPC's yaw error starts at zero.

    Input ports:
        configuration (5): the robot's q.
        object_pose (3): [x, y, yaw] of the object.
        task_phase (1): from the TaskSupervisor.
        motion_command (5): the motion controller's (mode-switched MPC's) velocity command.
    Output ports:
        velocity_command (5): to the robot: the transport command in the transport phase, zero
            once done, else motion_command passed through (direct feedthrough from it and
            from the phase; both are state outputs upstream, so no loop).
        transport_reference (3): [x, y, yaw] of the reference point of the last solve (NaN
            before transport starts).
        transport_solver_stats (2): [solve time s, status 1 solved / 0 failed / -1 idle].

    Args:
        path: (n, 3) reference path [x, y, yaw] (twosr_drake.control.transport.bezier_path).
        speed_m_s: the object's commanded speed along the path.
        params: all parameters (transport, robot, control).
    """

    __slots__ = ()

    def __init__(self, path, speed_m_s: float, params: Params):
        super().__init__()
        self._params = params
        self._path = ReferencePath.from_points(path)
        self._mpc = TransportMpc(params.transport, speed_m_s, params.control.rigid_velocity_limits)
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._object_port = self.DeclareVectorInputPort("object_pose", 3)
        self._phase_port = self.DeclareVectorInputPort("task_phase", 1)
        self._motion_port = self.DeclareVectorInputPort("motion_command", 5)
        self._command_index = self.DeclareDiscreteState(5)
        self._mpc_input_index = self.DeclareDiscreteState(3)
        self._reference_index = self.DeclareDiscreteState(BasicVector(np.full(3, np.nan)))
        # [heading offset (rad), 1 once transport has started]
        self._offset_index = self.DeclareDiscreteState(2)
        self._stats_index = self.DeclareDiscreteState(BasicVector([0.0, -1.0]))
        # It depends on this system's discrete state and two inputs only: declaring so lets
        # Drake cache it across the integrator's derivative evaluations (the plant reads it
        # in every one).
        self.DeclareVectorOutputPort(
            "velocity_command",
            5,
            weak_callback(self._calc_command),
            prerequisites_of_calc={
                self.xd_ticket(),
                self.input_port_ticket(self._phase_port.get_index()),
                self.input_port_ticket(self._motion_port.get_index()),
            },
        )
        self.DeclareStateOutputPort("transport_reference", self._reference_index)
        self.DeclareStateOutputPort("transport_solver_stats", self._stats_index)
        self.DeclarePeriodicDiscreteUpdateEvent(
            params.transport.control_period_s, 0.0, weak_callback(self._update)
        )

    @property
    def path(self) -> ReferencePath:
        return self._path

    def _phase(self, context) -> int:
        return int(round(self._phase_port.Eval(context)[0]))

    def _calc_command(self, context, output):
        phase = self._phase(context)
        if phase == TaskPhase.TRANSPORT:
            output.SetFromVector(context.get_discrete_state(self._command_index).get_value())
        elif phase == TaskPhase.DONE:
            output.SetFromVector(np.zeros(5))
        else:
            output.SetFromVector(self._motion_port.Eval(context))

    def _update(self, context, discrete_state):
        if self._phase(context) != TaskPhase.TRANSPORT:
            discrete_state.get_mutable_vector(self._command_index).SetZero()
            return EventStatus.Succeeded()
        q = self._q_port.Eval(context)
        pose = np.array(self._object_port.Eval(context), dtype=float)
        offset, started = context.get_discrete_state(self._offset_index).get_value()
        if started < 0.5:
            offset = object_heading_offset(self._path, pose)
        heading_pose = pose + [0.0, 0.0, offset]
        u_prev = context.get_discrete_state(self._mpc_input_index).get_value()
        solution = self._mpc.solve(heading_pose, self._path, u_prev)
        twist = adjoint_robot_twist(solution.object_twist, heading_pose, q[:3])
        p = self._params
        command = np.r_[limit_rigid_twist(twist, q, p.robot, p.control), 0.0, 0.0]
        discrete_state.get_mutable_vector(self._command_index).SetFromVector(command)
        discrete_state.get_mutable_vector(self._mpc_input_index).SetFromVector(solution.inputs[0])
        discrete_state.get_mutable_vector(self._reference_index).SetFromVector(solution.reference)
        discrete_state.get_mutable_vector(self._offset_index).SetFromVector([offset, 1.0])
        discrete_state.get_mutable_vector(self._stats_index).SetFromVector(
            [solution.solve_time_s, 1.0 if solution.success else 0.0]
        )
        return EventStatus.Succeeded()
