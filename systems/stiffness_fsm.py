"""StiffnessFSM: the LU firmware's stiffness state machine for both segments."""

from __future__ import annotations

import dataclasses as dc
import logging
from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake import stiffness, thermal_monitor
from twosr_drake.parameter_vector import ParameterLayout
from twosr_drake.params import StiffnessFSMParams, ThermalParams
from twosr_drake.stiffness import FaultReason, FsmState, SegmentFsm
from twosr_drake.systems.lifetime import weak_callback
from twosr_drake.systems.parameter_view import declare_parameter_view
from twosr_drake.thermal_monitor import MonitorState

_log = logging.getLogger(__name__)

FSM_PARAMETER_FIELDS = tuple(
    f.name for f in dc.fields(StiffnessFSMParams) if f.name != "control_period_s"
)
"""StiffnessFSMParams fields in the FSM's ``fsm_parameters`` numeric parameter: every
threshold, duty, timeout and monitor bound; the update period stays structural (it is the
period of the FSM's event and the monitor's time step)."""

MONITOR_FIELDS = tuple(f.name for f in dc.fields(MonitorState))
"""The MonitorState fields in the FSM's monitor discrete state, all of them: a field left out
would restart every period (its check would never see more than one period)."""


class StiffnessFSM(LeafSystem):
    """One stiffness FSM per segment (twosr_drake.stiffness), updated every control period.

    Input ports:
        stiffness_request (2): per segment -1 solidify, 0 keep, +1 melt, 2 reset a FAULT.
        sensor_temperature (2): the thermistor readings (degC).
        measurement_wall_s (1, optional): when the readings were taken on the wall clock (s;
            the hardware interface's port of that name). Connected, the thermal monitor
            times the heat applied since the previous update by it instead of by the
            control period: a host that fell behind real time runs several periods at once
            after a stall, and the robot heated for the stall's length, not one period's.
    Output ports:
        heater_duty (2): duty held until the next update (zero-order hold), 0..1.
        believed_stiffness (2): 1 where the FSM believes the segment can bend, else 0.
        transition_in_progress (1): 1 while any segment is melting, solidifying or faulted
            (the wheels must be held still).
        fsm_state (2): FsmState codes (RIGID 0, MELTING 1, FLEXIBLE 2, SOLIDIFYING 3, FAULT 4).
        fault (2): FaultReason codes (NONE 0, OVER_TEMPERATURE 1, SENSOR_NOT_A_NUMBER 2,
            SENSOR_OUT_OF_RANGE 3, TIMEOUT 4, INVALID_REQUEST 5: a request value that is not
            exactly -1, 0, +1 or 2, SENSOR_IMPLAUSIBLE 6, HEATER_STUCK 7, HEATING_TOO_LONG 8:
            the thermal monitor's verdicts, twosr_drake.thermal_monitor).

    Discrete state: state codes, fault reasons, entry times and heater duties, all per
    segment, and the thermal monitor's memory (every ``MonitorState`` field, per segment:
    ``MONITOR_FIELDS``), and the previous update's ``measurement_wall_s``. Every output depends
    on state only, so the FSM closes a loop with the thermal bridge without an algebraic loop.

    Numeric parameter ``fsm_parameters``: the numbers of ``FSM_PARAMETER_FIELDS`` (default
    from ``params``), read from the context at every update, so contexts of one FSM can run
    different thresholds (``set_fsm_params``).

    Args:
        params: the FSM parameters.
        thermal: the bridge model the thermal monitor predicts the sensor with (defaults).
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(
        self, params: StiffnessFSMParams | None = None, thermal: ThermalParams | None = None
    ):
        super().__init__()
        self._params = params if params is not None else StiffnessFSMParams()
        self._thermal = thermal if thermal is not None else ThermalParams()
        self._layout = ParameterLayout.of(self._params, FSM_PARAMETER_FIELDS)
        self._parameter_index = self.DeclareNumericParameter(
            BasicVector(self._layout.vector(self._params))
        )
        self._view_index = declare_parameter_view(
            self, "fsm_params", weak_callback(self._fsm_params_of_parameter)
        )
        self._request_port = self.DeclareVectorInputPort("stiffness_request", 2)
        self._sensor_port = self.DeclareVectorInputPort("sensor_temperature", 2)
        self._state_index = self.DeclareDiscreteState(BasicVector([float(FsmState.RIGID)] * 2))
        self._reason_index = self.DeclareDiscreteState(BasicVector([float(FaultReason.NONE)] * 2))
        self._entered_index = self.DeclareDiscreteState(2)
        self._duty_index = self.DeclareDiscreteState(2)
        self._monitor_index = self.DeclareDiscreteState(
            BasicVector([getattr(MonitorState(), name) for name in MONITOR_FIELDS for _ in (0, 1)])
        )
        self._measured_port = self.DeclareVectorInputPort("measurement_wall_s", 1)
        # The previous update's measurement_wall_s (NaN before the first, or unconnected).
        self._measured_index = self.DeclareDiscreteState(BasicVector([np.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(
            self._params.control_period_s, 0.0, weak_callback(self._update)
        )
        self.DeclareStateOutputPort("heater_duty", self._duty_index)
        states_only = {self.discrete_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort(
            "believed_stiffness",
            2,
            weak_callback(self._calc_belief),
            prerequisites_of_calc=states_only,
        )
        self.DeclareVectorOutputPort(
            "transition_in_progress",
            1,
            weak_callback(self._calc_in_transition),
            prerequisites_of_calc=states_only,
        )
        self.DeclareStateOutputPort("fsm_state", self._state_index)
        self.DeclareStateOutputPort("fault", self._reason_index)

    def fsm_params(self, context) -> StiffnessFSMParams:
        """This context's FSM parameters (its numeric parameter over the defaults), rebuilt
        once per parameter change (systems/parameter_view.py); read-only."""
        return self.get_cache_entry(self._view_index).Eval(context)

    def _fsm_params_of_parameter(self, context) -> StiffnessFSMParams:
        return self._layout.apply(
            self._params, context.get_numeric_parameter(self._parameter_index).CopyToVector()
        )

    def set_fsm_params(self, context, params: StiffnessFSMParams) -> None:
        """Run this context with other thresholds (``params.control_period_s`` must be the
        FSM's own: the period is structural)."""
        if params.control_period_s != self._params.control_period_s:
            raise ValueError(
                f"control_period_s {params.control_period_s} differs from the "
                f"FSM's {self._params.control_period_s}; build another FSM"
            )
        context.get_mutable_numeric_parameter(self._parameter_index).SetFromVector(
            self._layout.vector(params)
        )

    def segment_states(self, context) -> list[SegmentFsm]:
        """The FSM's memory of each segment in a context of this system."""
        states = context.get_discrete_state(self._state_index).get_value()
        reasons = context.get_discrete_state(self._reason_index).get_value()
        entered = context.get_discrete_state(self._entered_index).get_value()
        return [
            SegmentFsm(FsmState(int(states[i])), FaultReason(int(reasons[i])), float(entered[i]))
            for i in (0, 1)
        ]

    def set_segment_states(self, context, segments: Sequence[SegmentFsm]) -> None:
        """Start the FSM in given states (e.g. FLEXIBLE for a robot that starts soft).

        The heater duty is left as it is; the first update sets it.

        Args:
            context: this system's context.
            segments: the memory of segment 1 and segment 2.
        """
        context.SetDiscreteState(self._state_index, [float(s.state) for s in segments])
        context.SetDiscreteState(self._reason_index, [float(s.reason) for s in segments])
        context.SetDiscreteState(self._entered_index, [s.entered_s for s in segments])

    def fault_reason(self, context) -> list[FaultReason]:
        """Why each segment is in FAULT (FaultReason.NONE where it is not)."""
        return [s.reason for s in self.segment_states(context)]

    def monitor_states(self, context) -> list[MonitorState]:
        """The thermal monitor's memory of each segment in a context of this system."""
        values = context.get_discrete_state(self._monitor_index).get_value()
        return [
            MonitorState(
                **{name: float(values[2 * k + i]) for k, name in enumerate(MONITOR_FIELDS)}
            )
            for i in (0, 1)
        ]

    def set_monitor_states(self, context, monitors: Sequence[MonitorState]) -> None:
        """Put the thermal monitor's memory of each segment into a context (a test's set-up,
        or resuming a run)."""
        context.SetDiscreteState(
            self._monitor_index,
            [getattr(monitors[i], name) for name in MONITOR_FIELDS for i in (0, 1)],
        )

    def _update(self, context, discrete_state):
        params = self.fsm_params(context)
        requests = self._request_port.Eval(context)
        sensor = self._sensor_port.Eval(context)
        now = context.get_time()
        applied = context.get_discrete_state(self._duty_index).get_value()
        monitors = self.monitor_states(context)
        measured = (
            float(self._measured_port.Eval(context)[0])
            if self._measured_port.HasValue(context)
            else np.nan
        )
        elapsed = measured - context.get_discrete_state(self._measured_index).GetAtIndex(0)
        # The wall time between the readings where the station says it; the period otherwise.
        dt_s = elapsed if np.isfinite(elapsed) and elapsed >= 0.0 else params.control_period_s
        new, duty = [], []
        for i, old in enumerate(self.segment_states(context)):
            segment, monitors[i], d, verdict, reason = thermal_monitor.supervised_step(
                old,
                monitors[i],
                requests[i],
                float(sensor[i]),
                now,
                float(applied[i]),
                self._thermal.segments[i],
                self._thermal,
                params,
                dt_s=dt_s,
            )
            if verdict:
                _log.error("stiffness FSM segment %d: %s: %s", i + 1, verdict, reason)
            new.append(segment)
            duty.append(d)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(
            [float(s.state) for s in new]
        )
        discrete_state.get_mutable_vector(self._reason_index).SetFromVector(
            [float(s.reason) for s in new]
        )
        discrete_state.get_mutable_vector(self._entered_index).SetFromVector(
            [s.entered_s for s in new]
        )
        discrete_state.get_mutable_vector(self._duty_index).SetFromVector(duty)
        discrete_state.get_mutable_vector(self._monitor_index).SetFromVector(
            [getattr(monitors[i], name) for name in MONITOR_FIELDS for i in (0, 1)]
        )
        discrete_state.get_mutable_vector(self._measured_index).SetAtIndex(0, measured)
        return EventStatus.Succeeded()

    def _calc_belief(self, context, output):
        output.SetFromVector(
            [stiffness.believed_stiffness(s.state) for s in self.segment_states(context)]
        )

    def _calc_in_transition(self, context, output):
        busy = any(stiffness.in_transition(s.state) for s in self.segment_states(context))
        output.SetFromVector(np.array([1.0 if busy else 0.0]))
