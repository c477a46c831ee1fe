"""VmmpTrajectorySource: feeds the VMMP waypoints to the controller, one at a time."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.control.tracking import TOLERANCE_COLUMNS, loose_tolerances
from twosr_drake.params import Params
from twosr_drake.systems.lifetime import weak_callback


class VmmpTrajectorySource(LeafSystem):
    """The current waypoint of a VMMP plan, advanced each time the controller reports arrival.

    The waypoints come from the planner: ``VmmpPlan.waypoints`` (the execution stage, shape
    changes only at key configurations), or the key configurations Q* with interpolated
    configurations between them (paper 5.1,
    twosr_drake.planning.keyconfigs.interpolate_key_configurations).

    Input ports:
        target_reached (1): from the controller, 1 when the current waypoint is reached.
    Output ports:
        reference_configuration (5): the current waypoint q = [x, y, theta, k1, k2].
        plan_complete (1): 1 once target_reached has risen on the last waypoint.
        waypoint_index (1): index of the current waypoint (the number of waypoints once
            the plan is complete).
        leg_start (5): the waypoint before the current one (the start of the leg the robot
            drives; the first waypoint itself at the start), for the MPC's path following.
        tolerances (3): [position m, heading rad, shape 1/m] arrival tolerances of the current
            waypoint, for the controller (twosr_drake.control.tracking.local_tolerances).
        speed_fraction (1): the share of the rigid velocity limits the move into the current
            waypoint may use, for the MPC.

    Discrete state: the waypoint index, the last sampled target_reached and the time of the
    last advance, updated every params.planning.source.update_period_s. The index moves on a
    rising edge, so one arrival advances by one waypoint; and when target_reached stays high
    for params.planning.source.settle_s after an advance (the controller has judged the new
    waypoint and finds it reached too), it moves again rather than waiting for an edge that
    never comes. Every output reads state only: the loop with the controller builds without
    an algebraic loop.

    Args:
        waypoints: (w, 5) waypoints in order, e.g. VmmpPlan.waypoints.
        params: all parameters (``planning`` is used).
        tolerances: (w, 4) per waypoint [position m, heading rad, shape 1/m, speed fraction]
            (control.tracking.local_tolerances of the plan); default the loose tolerances
            (control.tracking.loose_tolerances) at full speed everywhere.
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, waypoints, params: Params | None = None, tolerances=None):
        super().__init__()
        params = params if params is not None else Params()
        self._waypoints = np.array(waypoints, dtype=float)
        if self._waypoints.ndim != 2 or self._waypoints.shape[1] != 5 or len(self._waypoints) == 0:
            raise ValueError(
                f"waypoints must be a (w, 5) array with w >= 1, got {self._waypoints.shape}"
            )
        if tolerances is None:
            tolerances = np.tile(np.r_[loose_tolerances(params), 1.0], (len(self._waypoints), 1))
        self._tolerances = np.array(tolerances, dtype=float)
        if self._tolerances.shape != (len(self._waypoints), len(TOLERANCE_COLUMNS)):
            raise ValueError(
                f"tolerances must be a ({len(self._waypoints)}, "
                f"{len(TOLERANCE_COLUMNS)}) array, got {self._tolerances.shape}"
            )
        self._reached_port = self.DeclareVectorInputPort("target_reached", 1)
        self._index_index = self.DeclareDiscreteState(1)
        self._last_input_index = self.DeclareDiscreteState(1)
        self._advanced_at_index = self.DeclareDiscreteState(1)
        self._settle_s = params.planning.source.settle_s
        self.DeclarePeriodicDiscreteUpdateEvent(
            params.planning.source.update_period_s, 0.0, weak_callback(self._update)
        )
        index_only = {self.discrete_state_ticket(self._index_index)}
        self.DeclareVectorOutputPort(
            "reference_configuration",
            5,
            weak_callback(self._calc_reference),
            prerequisites_of_calc=index_only,
        )
        self.DeclareVectorOutputPort(
            "plan_complete", 1, weak_callback(self._calc_complete), prerequisites_of_calc=index_only
        )
        self.DeclareStateOutputPort("waypoint_index", self._index_index)
        self.DeclareVectorOutputPort(
            "leg_start", 5, weak_callback(self._calc_leg_start), prerequisites_of_calc=index_only
        )
        self.DeclareVectorOutputPort(
            "tolerances", 3, weak_callback(self._calc_tolerances), prerequisites_of_calc=index_only
        )
        self.DeclareVectorOutputPort(
            "speed_fraction", 1, weak_callback(self._calc_speed), prerequisites_of_calc=index_only
        )

    @property
    def waypoints(self) -> np.ndarray:
        """(w, 5) the waypoints in order (a copy)."""
        return self._waypoints.copy()

    @property
    def tolerances(self) -> np.ndarray:
        """(w, 4) each waypoint's tolerances and speed fraction (TOLERANCE_COLUMNS; a copy)."""
        return self._tolerances.copy()

    def _index(self, context) -> int:
        return int(context.get_discrete_state(self._index_index).get_value()[0])

    def _update(self, context, discrete_state):
        reached = self._reached_port.Eval(context)[0] > 0.5
        was_reached = context.get_discrete_state(self._last_input_index).get_value()[0] > 0.5
        index = self._index(context)
        now = context.get_time()
        advanced_at = context.get_discrete_state(self._advanced_at_index).get_value()[0]
        settled = was_reached and now - advanced_at >= self._settle_s
        if reached and (not was_reached or settled) and index < len(self._waypoints):
            index, advanced_at = index + 1, now
        discrete_state.get_mutable_vector(self._index_index).SetFromVector([float(index)])
        discrete_state.get_mutable_vector(self._last_input_index).SetFromVector([float(reached)])
        discrete_state.get_mutable_vector(self._advanced_at_index).SetFromVector([advanced_at])
        return EventStatus.Succeeded()

    def _calc_reference(self, context, output: BasicVector):
        output.SetFromVector(self._waypoints[self._current(context)])

    def _current(self, context) -> int:
        return min(self._index(context), len(self._waypoints) - 1)

    def _calc_leg_start(self, context, output: BasicVector):
        output.SetFromVector(self._waypoints[max(self._current(context) - 1, 0)])

    def _calc_tolerances(self, context, output: BasicVector):
        output.SetFromVector(self._tolerances[self._current(context), :3])

    def _calc_speed(self, context, output: BasicVector):
        output.SetFromVector(self._tolerances[self._current(context), 3:])

    def _calc_complete(self, context, output: BasicVector):
        output.SetFromVector([float(self._index(context) >= len(self._waypoints))])
