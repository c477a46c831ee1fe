"""A frozen-thermistor case of ``twosr_drake.thermal_faults`` run through the Drake diagram
users run: the StiffnessFSM closing the loop on the ThermalBridge, the sensor path frozen by
an ``OverrideAfter``::

    request source -> StiffnessFSM --heater_duty--> ThermalBridge (the truth's physics)
                          ^                                 |
                          +---- OverrideAfter <-- sensor_temperature

The case's numpy run (``thermal_faults.run_case``) says when and at what value the reading
froze and when the host asked to solidify; the diagram freezes the reading then and judges
the FSM on the bridge's own outputs (alloy temperature, liquid fraction, physical phase).
The two integrate the same model differently (Euler substeps against Drake's error-controlled
integrator), so the diagram's reading at the freeze differs from the numpy one by
hundredths of a kelvin: the same case, not the same bits.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from twosr_drake import thermal
from twosr_drake.diagrams.thermal_report import ACCURACY
from twosr_drake.params import Params, ThermalParams
from twosr_drake.stiffness import FaultReason, FsmState, Request
from twosr_drake.systems.override_after import OverrideAfter
from twosr_drake.systems.stiffness_fsm import StiffnessFSM
from twosr_drake.systems.thermal_bridge import ThermalBridge
from twosr_drake.thermal_faults import CaseResult, FrozenSensorCase


def run_case_in_drake(
    case: FrozenSensorCase,
    params: Params,
    truth: ThermalParams,
    numpy_result: CaseResult,
    *,
    after_freeze_s: float = 120.0,
) -> CaseResult:
    """The case through the FSM + bridge diagram, until ``after_freeze_s`` after the freeze
    or the FSM's fault, whichever comes first.

    Args:
        case: the case (the other segment rests, request keep).
        params: the FSM's model (nominal).
        truth: the bridge's physics.
        numpy_result: the case's ``thermal_faults.run_case``: freeze time and value, and
            when the FSM turned FLEXIBLE (a SOLIDIFYING case's request comes ``hold_s``
            later).

    Returns:
        The diagram's outcome in the numpy run's terms (``jump_K`` against the diagram's
        own reading at the freeze).
    """
    if math.isinf(numpy_result.frozen_s):
        raise ValueError(
            "run_case_in_drake: numpy_result: the reading never froze in the numpy run"
        )
    p = params.fsm
    period = p.control_period_s
    end_s = numpy_result.frozen_s + after_freeze_s
    solidify_s = numpy_result.flexible_s + case.hold_s
    melt = [0.0, 0.0]
    melt[case.segment] = float(Request.MELT)
    solidify = list(melt)
    solidify[case.segment] = float(Request.SOLIDIFY)
    knots = [0.0, min(solidify_s, end_s + 1.0), end_s + 2.0]
    requests = PiecewisePolynomial.ZeroOrderHold(knots, np.array([melt, solidify, solidify]).T)
    builder = DiagramBuilder()
    fsm = builder.AddSystem(StiffnessFSM(p, params.thermal))
    bridge = builder.AddSystem(ThermalBridge(truth))
    source = builder.AddSystem(TrajectorySource(requests))
    freeze = builder.AddSystem(
        OverrideAfter(case.segment, numpy_result.frozen_degC, numpy_result.frozen_s)
    )
    builder.Connect(source.get_output_port(), fsm.GetInputPort("stiffness_request"))
    builder.Connect(fsm.GetOutputPort("heater_duty"), bridge.GetInputPort("heater_duty"))
    builder.Connect(bridge.GetOutputPort("sensor_temperature"), freeze.get_input_port())
    builder.Connect(freeze.get_output_port(), fsm.GetInputPort("sensor_temperature"))
    # Half a period: the alloy's peak between two FSM updates, and the state after each.
    sinks = {
        name: LogVectorOutput(port, builder, 0.5 * period)
        for name, port in (
            ("alloy", bridge.GetOutputPort("alloy_temperature")),
            ("sensor", bridge.GetOutputPort("sensor_temperature")),
            ("phase", bridge.GetOutputPort("stiffness")),
            ("state", fsm.GetOutputPort("fsm_state")),
        )
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    root.SetAccuracy(ACCURACY)
    bridge.set_temperatures(bridge.GetMyMutableContextFromRoot(root), [case.start_degC] * 2)
    i = case.segment

    def stop_at_the_fault(context):
        state = fsm.segment_states(fsm.GetMyContextFromRoot(context))[i]
        return (
            EventStatus.ReachedTermination(fsm, "faulted")
            if state.state == FsmState.FAULT
            else EventStatus.Succeeded()
        )

    simulator.set_monitor(stop_at_the_fault)
    simulator.AdvanceTo(end_s)
    segment = fsm.segment_states(fsm.GetMyContextFromRoot(root))[i]
    faulted = segment.state == FsmState.FAULT
    fault_s = segment.entered_s if faulted else math.inf
    logs = {name: sink.FindLog(root) for name, sink in sinks.items()}
    times = logs["alloy"].sample_times()
    data = {name: log.data()[i] for name, log in logs.items()}
    before = times <= fault_s
    after_freeze = before & (times >= numpy_result.frozen_s)
    rigid_flexible = (
        float(
            np.sum(
                after_freeze & (data["state"] == float(FsmState.FLEXIBLE)) & (data["phase"] == 0.0)
            )
        )
        * 0.5
        * period
    )
    frozen_at = min(int(np.searchsorted(times, numpy_result.frozen_s)), len(times) - 1)
    liquid = bridge.GetOutputPort("liquid_fraction").Eval(bridge.GetMyContextFromRoot(root))[i]
    return CaseResult(
        segment.reason.name if faulted else "",
        fault_s,
        numpy_result.frozen_s,
        float(np.max(data["alloy"][before], initial=-math.inf)),
        rigid_flexible,
        float(liquid) if faulted else math.nan,
        numpy_result.frozen_degC - float(data["sensor"][max(frozen_at - 1, 0)]),
        period,
        numpy_result.frozen_degC,
        numpy_result.flexible_s,
    )


def run_honest_hold_in_drake(
    params: Params,
    truth: ThermalParams,
    segment: int,
    start_degC: float,
    hold_s: float,
    *,
    cool_s: float = 200.0,
) -> tuple[str, float]:
    """An honest robot through the diagram: segment melted from rest at start_degC, held
    FLEXIBLE for hold_s after the truth's own melt time, then solidified for cool_s (the
    other segment rests). Returns the FaultReason name and time of the first fault ("" and
    math.inf if none): any is a false alarm."""
    melt_s = thermal.transition_duration_s(
        segment + 1, start_degC, True, dc.replace(params, thermal=truth)
    )
    solidify_s = melt_s + params.fsm.control_period_s * 2.0 + hold_s
    end_s = solidify_s + cool_s
    melt = [0.0, 0.0]
    melt[segment] = float(Request.MELT)
    solidify = list(melt)
    solidify[segment] = float(Request.SOLIDIFY)
    requests = PiecewisePolynomial.ZeroOrderHold(
        [0.0, solidify_s, end_s + 1.0], np.array([melt, solidify, solidify]).T
    )
    builder = DiagramBuilder()
    fsm = builder.AddSystem(StiffnessFSM(params.fsm, params.thermal))
    bridge = builder.AddSystem(ThermalBridge(truth))
    source = builder.AddSystem(TrajectorySource(requests))
    builder.Connect(source.get_output_port(), fsm.GetInputPort("stiffness_request"))
    builder.Connect(fsm.GetOutputPort("heater_duty"), bridge.GetInputPort("heater_duty"))
    builder.Connect(
        bridge.GetOutputPort("sensor_temperature"), fsm.GetInputPort("sensor_temperature")
    )
    faults = LogVectorOutput(fsm.GetOutputPort("fault"), builder, params.fsm.control_period_s)
    simulator = Simulator(builder.Build())
    root = simulator.get_mutable_context()
    root.SetAccuracy(ACCURACY)
    bridge.set_temperatures(
        bridge.GetMyMutableContextFromRoot(root), [start_degC, truth.ambient_degC]
    )
    simulator.AdvanceTo(end_s)
    log = faults.FindLog(root)
    codes = log.data()
    hit = np.flatnonzero(np.any(codes != float(FaultReason.NONE), axis=0))
    if not hit.size:
        return "", math.inf
    k = int(hit[0])
    return FaultReason(int(np.max(codes[:, k]))).name, float(log.sample_times()[k])
