"""The StiffnessFSM carries every field of the thermal monitor's memory in its context, and a
segment resting near ambient (the model's air or another) raises no alarm.

FSM alone: fixed input ports, one periodic update at a time, outputs and state read back.
"""

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from twosr_drake import thermal_monitor
from twosr_drake.params import Params
from twosr_drake.stiffness import FaultReason, FsmState, Request, SegmentFsm
from twosr_drake.systems.stiffness_fsm import MONITOR_FIELDS, StiffnessFSM
from twosr_drake.systems.thermal_bridge import ThermalBridge
from twosr_drake.thermal_monitor import MonitorState


def _tick(fsm, context):
    context.SetDiscreteState(fsm.EvalUniquePeriodicDiscreteUpdate(context))


def test_every_monitor_field_is_in_the_discrete_state():
    assert MONITOR_FIELDS == tuple(f.name for f in dc.fields(MonitorState))


def test_every_monitor_field_round_trips_through_the_context():
    fsm = StiffnessFSM()
    context = fsm.CreateDefaultContext()
    assert all(_same(a, MonitorState()) for a in fsm.monitor_states(context))
    names = [f.name for f in dc.fields(MonitorState)]
    # A distinct value in every field of both segments: a dropped or swapped field shows.
    monitors = [
        MonitorState(**{name: 100.0 * (i + 1) + k for k, name in enumerate(names)}) for i in (0, 1)
    ]
    fsm.set_monitor_states(context, monitors)
    assert fsm.monitor_states(context) == monitors


def _same(a, b):
    return all(
        getattr(a, f.name) == getattr(b, f.name)
        or (math.isnan(getattr(a, f.name)) and math.isnan(getattr(b, f.name)))
        for f in dc.fields(MonitorState)
    )


def test_the_fsm_update_carries_every_monitor_field_like_the_numpy_step():
    # Melt then hold at readings that move a little and then stand still: the still
    # stretch, the full-heating time, the held-sample time and a probe all build up over
    # many periods; after each update the context holds what thermal_monitor.supervised_step
    # gives when its memory is carried in full.
    params = Params()
    p, dt = params.fsm, params.fsm.control_period_s
    fsm = StiffnessFSM(p, params.thermal)
    context = fsm.CreateDefaultContext()
    requests = [float(Request.MELT), float(Request.KEEP)]
    fsm.GetInputPort("stiffness_request").FixValue(context, requests)
    segments = [SegmentFsm(FsmState.FLEXIBLE), SegmentFsm(FsmState.RIGID)]
    fsm.set_segment_states(context, segments)
    monitors, duty = [MonitorState(), MonitorState()], [0.0, 0.0]
    readings = [62.75 + 0.001 * min(k, 10) for k in range(150)]
    for k, reading in enumerate(readings):
        sensor = [reading, 20.0]
        fsm.GetInputPort("sensor_temperature").FixValue(context, sensor)
        context.SetTime(k * dt)
        _tick(fsm, context)
        for i in (0, 1):
            segments[i], monitors[i], duty[i], _, _ = thermal_monitor.supervised_step(
                segments[i],
                monitors[i],
                requests[i],
                sensor[i],
                k * dt,
                duty[i],
                params.thermal.segments[i],
                params.thermal,
                p,
            )
        carried = fsm.monitor_states(context)
        for i in (0, 1):
            assert _same(carried[i], monitors[i]), (k, i, carried[i], monitors[i])
        assert fsm.GetOutputPort("heater_duty").Eval(context).tolist() == duty
    # The stretch really built up (and a probe ran): these fields were live, not left at zero.
    assert monitors[1].still_s > p.still_window_s and monitors[1].unchanged_s > p.still_window_s
    assert fsm.segment_states(context)[0].state == FsmState.FAULT  # frozen at 62.76: probed


def _rest_on_bridge(air_degC, start_degC, end_s):
    """Both segments at rest (request keep) on a bridge in `air_degC`, starting at
    `start_degC` (one per segment); the FSM's model keeps its own air (20 degC)."""
    params = Params()
    truth = dc.replace(params.thermal, ambient_degC=air_degC)
    builder = DiagramBuilder()
    fsm = builder.AddSystem(StiffnessFSM(params.fsm, params.thermal))
    bridge = builder.AddSystem(ThermalBridge(truth))
    source = builder.AddSystem(ConstantVectorSource([float(Request.KEEP)] * 2))
    builder.Connect(source.get_output_port(), fsm.GetInputPort("stiffness_request"))
    builder.Connect(fsm.GetOutputPort("heater_duty"), bridge.GetInputPort("heater_duty"))
    builder.Connect(
        bridge.GetOutputPort("sensor_temperature"), fsm.GetInputPort("sensor_temperature")
    )
    faults = LogVectorOutput(fsm.GetOutputPort("fault"), builder, 1.0)
    simulator = Simulator(builder.Build())
    root = simulator.get_mutable_context()
    bridge.set_temperatures(bridge.GetMyMutableContextFromRoot(root), start_degC)
    simulator.AdvanceTo(end_s)
    return faults.FindLog(root).data()


@pytest.mark.parametrize("readings_degC", [[20.0, 19.99], [15.0, 30.0]])
def test_a_segment_resting_near_ambient_raises_no_alarm_for_600_s(readings_degC):
    # open_floor's false SENSOR_IMPLAUSIBLE: 20.00 degC at rest, duty 0 ("holds only with
    # -0.00-0.00"), and a lab at 15 or 30 degC where the model says 20: a reading that
    # stands still there needs no heat. FSM alone, the readings fixed (a rest is still).
    params = Params()
    builder = DiagramBuilder()
    fsm = builder.AddSystem(StiffnessFSM(params.fsm, params.thermal))
    for port, value in (
        ("stiffness_request", [float(Request.KEEP)] * 2),
        ("sensor_temperature", readings_degC),
    ):
        builder.Connect(
            builder.AddSystem(ConstantVectorSource(value)).get_output_port(), fsm.GetInputPort(port)
        )
    faults = LogVectorOutput(fsm.GetOutputPort("fault"), builder, 1.0)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(600.0)
    root = simulator.get_context()
    assert np.all(faults.FindLog(root).data() == float(FaultReason.NONE))
    assert min(m.still_s for m in fsm.monitor_states(fsm.GetMyContextFromRoot(root))) > 590.0


@pytest.mark.parametrize("air_degC, start_degC", [(30.0, [22.0, 30.0]), (15.0, [25.0, 15.0])])
def test_a_segment_drifting_to_air_15_to_30_degC_raises_no_alarm(air_degC, start_degC):
    # The lab is warmer or colder than the model's 20 degC, and a segment is still drifting
    # towards it (the other one rests there).
    data = _rest_on_bridge(air_degC, start_degC, 200.0)
    assert np.all(data == float(FaultReason.NONE)), set(data.ravel())


@pytest.mark.parametrize(
    "wall_s, expected_unheated_s",
    [
        (None, 2 * Params().fsm.control_period_s),  # unconnected: the control period
        ([0.0, 0.25, 1.0], 1.0),
    ],
)  # the host's wall clock: a stall of 0.75 s
def test_the_monitor_times_the_heat_by_the_measurements_wall_clock(wall_s, expected_unheated_s):
    # A host that fell behind real time runs its periods in a burst after a stall; the robot's
    # heater held its duty for the stall's length, which the hardware interface's
    # measurement_wall_s says and the monitor counts.
    fsm = StiffnessFSM()
    context = fsm.CreateDefaultContext()
    fsm.GetInputPort("stiffness_request").FixValue(context, [0.0, 0.0])
    fsm.GetInputPort("sensor_temperature").FixValue(context, [25.0, 25.0])
    for k in range(3):
        if wall_s is not None:
            fsm.GetInputPort("measurement_wall_s").FixValue(context, [wall_s[k]])
        _tick(fsm, context)
    # The first update starts the monitor; the heater was off over the other two.
    assert [m.unheated_s for m in fsm.monitor_states(context)] == pytest.approx(
        [expected_unheated_s] * 2
    )
