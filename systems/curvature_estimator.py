"""CurvatureEstimator: the one curvature estimate the M&M controller and the MPC both act on."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer

from twosr_drake.control.estimate import commanded_move_per_m, estimate_update
from twosr_drake.params import Params
from twosr_drake.systems.lifetime import weak_callback


class CurvatureEstimator(LeafSystem):
    """Estimates each segment's curvature from the measured configuration and the MPC's
    commands (twosr_drake.control.estimate).

    Input ports:
        measured_configuration (5): the measured q (the station's, or the mocap sensor's).
        velocity_command (5): the MPC's command, held over the last control period.
        mode (2): the stiffness the MPC planned that command for (the M&M controller's
            ``mode``).
    Output ports:
        estimated_configuration (5): the measured pose and the estimated curvatures: the
            ``configuration`` of the M&M controller and of the MPC.
        curvature_std (2): the estimate's standard deviation per segment (1/m).

    Once per control period, at the controllers' updates, the sample is taken into the
    estimate (``estimate_update``): the shape can have moved by what the commands of the last
    two periods move it (``commanded_move_per_m``: the sample closing a period is taken up to
    one period before that period's end, so the command before it still moves the shape after
    the previous sample; a measurement latency of more than one control period would need
    more: the measured twin's is 0.1 s of 0.21 s). The outputs are that update computed from the state and the inputs
    (they feed through from the measurement, not from the controllers, whose outputs are
    state), so the controllers act on the estimate that includes their period's sample.
    Discrete state: the estimate, its variance, the last period's move, and the time of the
    last sample taken (NaN before the first: the first estimate is the sample). Read at the
    instant of an update after it, the outputs are that state (the sample is taken once); the
    update is computed once per context (a cache entry on the inputs and the state).

    With ControlParams.curvature_measurement_std_per_m 0 the output is the measurement itself.

    Args:
        params: all parameters (``robot`` and ``control``: the measurement's standard
            deviation and the control period).
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, params: Params | None = None):
        super().__init__()
        params = params if params is not None else Params()
        self._robot = params.robot
        self._std_per_m = params.control.curvature_measurement_std_per_m
        self._period_s = params.control.control_period_s
        self._measured_port = self.DeclareVectorInputPort("measured_configuration", 5)
        self._command_port = self.DeclareVectorInputPort("velocity_command", 5)
        self._mode_port = self.DeclareVectorInputPort("mode", 2)
        # [estimate (2), variance (2), last period's move (2), time of the last sample (1)]
        self._state_index = self.DeclareDiscreteState(BasicVector(np.r_[np.zeros(6), np.nan]))
        # Only the index is kept: a CacheEntry held on the system would keep it alive.
        self._next_index = self.DeclareCacheEntry(
            "next_state",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(7)),
                calc=weak_callback(self._calc_next_state),
            ),
            {self.all_input_ports_ticket(), self.xd_ticket(), self.time_ticket()},
        ).cache_index()
        self.DeclareVectorOutputPort(
            "estimated_configuration",
            5,
            weak_callback(self._calc_configuration),
            prerequisites_of_calc={
                self.all_input_ports_ticket(),
                self.xd_ticket(),
                self.time_ticket(),
            },
        )
        self.DeclareVectorOutputPort(
            "curvature_std",
            2,
            weak_callback(self._calc_std),
            prerequisites_of_calc={
                self.all_input_ports_ticket(),
                self.xd_ticket(),
                self.time_ticket(),
            },
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self._period_s, 0.0, weak_callback(self._update))

    def _calc_next_state(self, context, value):
        value.set_value(self._next_state(context))

    def _next_state(self, context) -> np.ndarray:
        """The state after taking this period's sample (class docstring)."""
        state = context.get_discrete_state(self._state_index).get_value()
        if state[6] == context.get_time():
            return state.copy()  # this instant's sample is taken already
        measured = self._measured_port.Eval(context)
        if self._std_per_m <= 0.0:
            return np.r_[measured[3:5], np.zeros(4), context.get_time()]
        move = commanded_move_per_m(
            np.r_[measured[:3], state[0:2]],
            self._command_port.Eval(context),
            self._mode_port.Eval(context),
            self._period_s,
            self._robot,
        )
        if np.isnan(state[6]):
            estimate, variance = measured[3:5].copy(), np.full(2, self._std_per_m**2)
        else:
            estimate, variance = estimate_update(
                state[0:2], state[2:4], measured[3:5], move + state[4:6], self._std_per_m
            )
        return np.r_[estimate, variance, move, context.get_time()]

    def _cached_next_state(self, context) -> np.ndarray:
        return self.get_cache_entry(self._next_index).Eval(context)

    def _calc_configuration(self, context, output):
        measured = self._measured_port.Eval(context)
        if self._std_per_m <= 0.0:
            output.SetFromVector(measured)
            return
        output.SetFromVector(np.r_[measured[:3], self._cached_next_state(context)[0:2]])

    def _calc_std(self, context, output):
        output.SetFromVector(np.sqrt(self._cached_next_state(context)[2:4]))

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(
            self._cached_next_state(context)
        )
        return EventStatus.Succeeded()
