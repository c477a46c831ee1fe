"""MotionMorphologyController: the M&M supervisor of paper section 3.2 as a Drake system."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.control.supervisor import Phase, Supervisor, SupervisorState
from twosr_drake.parameter_vector import ParameterLayout
from twosr_drake.params import ControlParams, Params
from twosr_drake.systems.lifetime import weak_callback
from twosr_drake.systems.parameter_view import declare_parameter_view

SUPERVISOR_PARAMETER_FIELDS = (
    "dkappa_min_per_m",
    "shape_tolerance_per_m",
    "shape_stall_s",
    "shape_progress_per_m",
    "position_tolerance_m",
    "angle_tolerance_rad",
)
"""ControlParams fields in the controller's ``supervisor_parameters`` numeric parameter
(tolerances and shaping thresholds); the shape strategy and the period stay structural."""


class MotionMorphologyController(LeafSystem):
    """Decides the stiffness requests, the MPC's reference and mode, and the wheel hold.

    Input ports:
        configuration (5): q with the controllers' curvature estimate (the
            CurvatureEstimator's ``estimated_configuration``, or a measured q taken as exact).
        goal_configuration (5): the target q* (scenario goal or a planner's reference).
        believed_stiffness (2): from the StiffnessFSM, 1 flexible.
        transition_in_progress (1): from the StiffnessFSM, 1 while any segment changes.
        tolerances (3, optional): [position m, heading rad, shape 1/m] arrival tolerances of
            the current goal (a VMMP plan's local tolerances,
            twosr_drake.control.tracking.local_tolerances); they replace the supervisor
            parameters' position_tolerance_m, angle_tolerance_rad and shape_tolerance_per_m.
            Left unconnected, those hold.
        curvature_std (2, optional): the curvature estimate's standard deviation (the
            CurvatureEstimator's): a shape is judged on it (control.supervisor). Left
            unconnected, 0: the configuration is taken as exact.
    Output ports:
        stiffness_request (2): to the FSM, per segment -1 solidify, 0 keep, +1 melt.
        reference_configuration (5): to the MPC.
        mode (2): to the MPC, the believed stiffness the MPC must plan for.
        hold (1): to the MPC's ``hold`` input, 1 while a transition is pending or about to
            start, or while a shape near its target is measured at rest: the wheels stay at
            zero. It is also 1 before the first update, so the MPC
            never moves on the initial (empty) reference.
        target_reached (1): 1 when the robot is rigid with pose and shape within tolerance
            (ControlParams position_tolerance_m, angle_tolerance_rad, dkappa_min_per_m).
        phase (1): twosr_drake.control.supervisor.Phase (MOVE 0, TRANSITION 1, SHAPE 2,
            REACHED 3).

    Every output is discrete state written by a periodic update at the control period, so
    nothing feeds through: the loops with the FSM and with the MPC build without algebraic
    loops, and each sees the other's value of the previous period.

    Numeric parameter ``supervisor_parameters``: the numbers of
    ``SUPERVISOR_PARAMETER_FIELDS`` (default from ``params.control``), read from the context
    at every update (``set_supervisor_params``).

    Args:
        params: all parameters (``robot`` and ``control`` are used).
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, params: Params | None = None):
        super().__init__()
        params = params if params is not None else Params()
        self._supervisor = Supervisor(params.robot, params.control)
        self._layout = ParameterLayout.of(params.control, SUPERVISOR_PARAMETER_FIELDS)
        self._parameter_index = self.DeclareNumericParameter(
            BasicVector(self._layout.vector(params.control))
        )
        self._view_index = declare_parameter_view(
            self, "supervisor_params", weak_callback(self._supervisor_params_of_parameter)
        )
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._goal_port = self.DeclareVectorInputPort("goal_configuration", 5)
        self._believed_port = self.DeclareVectorInputPort("believed_stiffness", 2)
        self._transition_port = self.DeclareVectorInputPort("transition_in_progress", 1)
        self._tolerance_port = self.DeclareVectorInputPort("tolerances", 3)
        self._std_port = self.DeclareVectorInputPort("curvature_std", 2)
        self._request_index = self.DeclareDiscreteState(2)
        self._reference_index = self.DeclareDiscreteState(5)
        self._mode_index = self.DeclareDiscreteState(2)
        self._hold_index = self.DeclareDiscreteState(BasicVector([1.0]))
        self._reached_index = self.DeclareDiscreteState(1)
        self._phase_index = self.DeclareDiscreteState(BasicVector([float(Phase.TRANSITION)]))
        self._memory_index = self.DeclareDiscreteState(
            BasicVector(self._supervisor.initial_state().to_vector())
        )
        self.DeclareStateOutputPort("stiffness_request", self._request_index)
        self.DeclareStateOutputPort("reference_configuration", self._reference_index)
        self.DeclareStateOutputPort("mode", self._mode_index)
        self.DeclareStateOutputPort("hold", self._hold_index)
        self.DeclareStateOutputPort("target_reached", self._reached_index)
        self.DeclareStateOutputPort("phase", self._phase_index)
        self.DeclarePeriodicDiscreteUpdateEvent(
            params.control.control_period_s, 0.0, weak_callback(self._update)
        )

    def supervisor_params(self, context) -> ControlParams:
        """This context's tolerances and thresholds over the controller's control params,
        rebuilt once per parameter change (systems/parameter_view.py); read-only."""
        return self.get_cache_entry(self._view_index).Eval(context)

    def _supervisor_params_of_parameter(self, context) -> ControlParams:
        return self._layout.apply(
            self._supervisor.control,
            context.get_numeric_parameter(self._parameter_index).CopyToVector(),
        )

    def set_supervisor_params(self, context, control: ControlParams) -> None:
        """Decide this context's updates with ``control``'s tolerances and thresholds."""
        context.get_mutable_numeric_parameter(self._parameter_index).SetFromVector(
            self._layout.vector(control)
        )

    def _update(self, context, discrete_state):
        memory = SupervisorState.from_vector(
            context.get_discrete_state(self._memory_index).get_value()
        )
        control = self.supervisor_params(context)
        if self._tolerance_port.HasValue(context):
            position, heading, shape = self._tolerance_port.Eval(context)
            control = dc.replace(
                control,
                position_tolerance_m=float(position),
                angle_tolerance_rad=float(heading),
                shape_tolerance_per_m=float(shape),
            )
        supervisor = Supervisor(self._supervisor.robot, control)
        memory, command = supervisor.step(
            memory,
            context.get_time(),
            self._q_port.Eval(context),
            self._goal_port.Eval(context),
            self._believed_port.Eval(context),
            self._transition_port.Eval(context)[0] > 0.5,
            self._std_port.Eval(context) if self._std_port.HasValue(context) else (0.0, 0.0),
        )
        values = {
            self._request_index: command.stiffness_request,
            self._reference_index: command.reference,
            self._mode_index: command.mode,
            self._hold_index: [float(command.hold)],
            self._reached_index: [float(command.target_reached)],
            self._phase_index: [float(command.phase)],
            self._memory_index: memory.to_vector(),
        }
        for index, value in values.items():
            discrete_state.get_mutable_vector(index).SetFromVector(np.asarray(value, float))
        return EventStatus.Succeeded()
