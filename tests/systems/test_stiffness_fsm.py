"""StiffnessFSM alone with fixed inputs, its fault timing, and closed on the thermal bridge."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from twosr_drake.diagrams.thermal_report import simulate_transition_s
from twosr_drake.params import Params, StiffnessFSMParams
from twosr_drake.stiffness import FaultReason, FsmState, SegmentFsm
from twosr_drake.systems.stiffness_fsm import StiffnessFSM
from twosr_drake.systems.thermal_bridge import ThermalBridge
from twosr_drake.thermal import transition_duration_s

PERIOD_S = StiffnessFSMParams().control_period_s


def _fsm_context(fsm, request, sensor):
    context = fsm.CreateDefaultContext()
    fsm.GetInputPort("stiffness_request").FixValue(context, request)
    fsm.GetInputPort("sensor_temperature").FixValue(context, sensor)
    return context


def _tick(fsm, context):
    context.SetDiscreteState(fsm.EvalUniquePeriodicDiscreteUpdate(context))


def _outputs(fsm, context):
    return {
        name: fsm.GetOutputPort(name).Eval(context).tolist()
        for name in (
            "heater_duty",
            "believed_stiffness",
            "transition_in_progress",
            "fsm_state",
            "fault",
        )
    }


def test_ports_and_no_feedthrough():
    fsm = StiffnessFSM(StiffnessFSMParams())
    assert [fsm.get_input_port(i).get_name() for i in range(fsm.num_input_ports())] == [
        "stiffness_request",
        "sensor_temperature",
        "measurement_wall_s",
    ]
    assert [fsm.get_output_port(i).get_name() for i in range(fsm.num_output_ports())] == [
        "heater_duty",
        "believed_stiffness",
        "transition_in_progress",
        "fsm_state",
        "fault",
    ]
    assert not fsm.HasAnyDirectFeedthrough()


def test_fixed_inputs_walk_through_melt_hold_and_solidify():
    # The sensor teleports between readings here, which the thermal monitor would rightly
    # call implausible; its bounds (the residual, and the jump bound through the reading's
    # resolution step) are opened wide so this test sees the transition table only (the
    # monitor has its own tests below).
    fsm = StiffnessFSM(StiffnessFSMParams(observer_residual_bound_K=1e3, sensor_resolution_K=100.0))
    context = _fsm_context(fsm, [1.0, 0.0], [40.0, 40.0])
    assert _outputs(fsm, context)["fsm_state"] == [FsmState.RIGID] * 2
    _tick(fsm, context)
    assert _outputs(fsm, context) == {
        "heater_duty": [1.0, 0.0],
        "believed_stiffness": [0.0, 0.0],
        "transition_in_progress": [1.0],
        "fsm_state": [FsmState.MELTING, FsmState.RIGID],
        "fault": [0.0, 0.0],
    }
    fsm.GetInputPort("sensor_temperature").FixValue(context, [62.5, 40.0])
    _tick(fsm, context)
    out = _outputs(fsm, context)
    assert out["fsm_state"] == [FsmState.FLEXIBLE, FsmState.RIGID]
    assert out["believed_stiffness"] == [1.0, 0.0] and out["transition_in_progress"] == [0.0]
    assert out["heater_duty"][0] == pytest.approx(0.5)  # thermostat, 0.5 K below 63 degC
    fsm.GetInputPort("stiffness_request").FixValue(context, [-1.0, -1.0])
    _tick(fsm, context)
    assert _outputs(fsm, context)["fsm_state"] == [FsmState.SOLIDIFYING, FsmState.RIGID]
    assert _outputs(fsm, context)["heater_duty"] == [0.0, 0.0]
    fsm.GetInputPort("sensor_temperature").FixValue(context, [52.0, 40.0])
    _tick(fsm, context)
    assert _outputs(fsm, context)["fsm_state"] == [FsmState.RIGID] * 2


class _StepSignal(LeafSystem):
    """Outputs `before` until `at_s`, then `after`: a sensor that fails at a known instant."""

    def __init__(self, before, after, at_s):
        super().__init__()
        self._before, self._after, self._at_s = before, after, at_s
        self.DeclareVectorOutputPort("y", 2, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(self._after if context.get_time() >= self._at_s else self._before)


def _fsm_with_sensor(params, sensor_system, request):
    builder = DiagramBuilder()
    fsm = builder.AddSystem(StiffnessFSM(params))
    sensor = builder.AddSystem(sensor_system)
    source = builder.AddSystem(ConstantVectorSource(request))
    builder.Connect(sensor.get_output_port(), fsm.GetInputPort("sensor_temperature"))
    builder.Connect(source.get_output_port(), fsm.GetInputPort("stiffness_request"))
    simulator = Simulator(builder.Build())
    return simulator, fsm, fsm.GetMyContextFromRoot(simulator.get_context())


@pytest.mark.parametrize(
    "bad_reading, reason",
    [
        (90.0, FaultReason.OVER_TEMPERATURE),
        (math.nan, FaultReason.SENSOR_NOT_A_NUMBER),
        (-60.0, FaultReason.SENSOR_OUT_OF_RANGE),
        (400.0, FaultReason.SENSOR_OUT_OF_RANGE),
    ],
)
def test_sensor_fault_turns_the_heater_off_within_one_period_and_latches(bad_reading, reason):
    fails_at_s = 1.234  # between two updates
    simulator, fsm, context = _fsm_with_sensor(
        StiffnessFSMParams(), _StepSignal([40.0, 40.0], [bad_reading, 40.0], fails_at_s), [1.0, 1.0]
    )
    simulator.AdvanceTo(fails_at_s - 1e-6)
    assert fsm.GetOutputPort("heater_duty").Eval(context).tolist() == [1.0, 1.0]
    simulator.AdvanceTo(fails_at_s + PERIOD_S)
    assert fsm.GetOutputPort("heater_duty").Eval(context).tolist() == [0.0, 1.0]
    assert fsm.fault_reason(context) == [reason, FaultReason.NONE]
    assert fsm.GetOutputPort("fault").Eval(context).tolist() == [float(reason), 0.0]
    assert fsm.GetOutputPort("transition_in_progress").Eval(context).tolist() == [1.0]
    # Latched: the melt request keeps coming, yet the segment stays faulted and unheated.
    simulator.AdvanceTo(fails_at_s + 20 * PERIOD_S)
    assert fsm.segment_states(context)[0].state == FsmState.FAULT
    assert fsm.GetOutputPort("heater_duty").Eval(context)[0] == 0.0


def test_timeout_turns_the_heater_off_within_one_period_and_latches():
    params = StiffnessFSMParams(melt_timeout_s=2.05)
    simulator, fsm, context = _fsm_with_sensor(
        params, _StepSignal([40.0, 40.0], [40.0, 40.0], 0.0), [1.0, 0.0]
    )
    simulator.AdvanceTo(params.melt_timeout_s - 1e-6)
    assert fsm.GetOutputPort("heater_duty").Eval(context).tolist() == [1.0, 0.0]
    simulator.AdvanceTo(params.melt_timeout_s + PERIOD_S)
    assert fsm.GetOutputPort("heater_duty").Eval(context).tolist() == [0.0, 0.0]
    assert fsm.fault_reason(context) == [FaultReason.TIMEOUT, FaultReason.NONE]
    simulator.AdvanceTo(params.melt_timeout_s + 20 * PERIOD_S)
    assert fsm.fault_reason(context)[0] == FaultReason.TIMEOUT


def test_reset_request_clears_a_latched_fault():
    fsm = StiffnessFSM(StiffnessFSMParams())
    context = _fsm_context(fsm, [1.0, 1.0], [math.nan, 40.0])
    _tick(fsm, context)
    assert fsm.fault_reason(context) == [FaultReason.SENSOR_NOT_A_NUMBER, FaultReason.NONE]
    fsm.GetInputPort("sensor_temperature").FixValue(context, [45.0, 40.0])
    _tick(fsm, context)
    assert fsm.segment_states(context)[0].state == FsmState.FAULT
    fsm.GetInputPort("stiffness_request").FixValue(context, [2.0, 1.0])
    _tick(fsm, context)
    assert fsm.segment_states(context)[0] == SegmentFsm(FsmState.RIGID, FaultReason.NONE, 0.0)


# Closed loop on the thermal bridge: the in-robot durations the authors measured, per segment.
@pytest.mark.parametrize(
    "start_degC, to_flexible, ranges",
    [
        (20.0, True, [(45.0, 63.0), (45.0, 63.0)]),
        (33.5, True, [(33.0, 40.0), (33.0, 40.0)]),
        (53.0, True, [(13.0, 18.0), (13.0, 18.0)]),
        (63.0, False, [(45.0, 58.0), (69.0, 79.0)]),
    ],
)
def test_simulated_durations_hit_the_targets(start_degC, to_flexible, ranges):
    measured = simulate_transition_s(Params(), start_degC, to_flexible)
    for i, (low, high) in enumerate(ranges):
        assert low <= measured[i] <= high, (i, measured[i])
        # The FSM samples every period: it flips at most two periods after the closed form.
        expected = transition_duration_s(i + 1, start_degC, to_flexible)
        assert expected - 1e-3 <= measured[i] <= expected + 2 * PERIOD_S + 1e-3


def test_holding_flexible_for_ten_minutes_stays_molten_and_below_the_limit():
    params = Params()
    builder = DiagramBuilder()
    fsm = builder.AddSystem(StiffnessFSM(params.fsm))
    bridge = builder.AddSystem(ThermalBridge(params.thermal))
    source = builder.AddSystem(ConstantVectorSource([1.0, 1.0]))
    builder.Connect(source.get_output_port(), fsm.GetInputPort("stiffness_request"))
    builder.Connect(fsm.GetOutputPort("heater_duty"), bridge.GetInputPort("heater_duty"))
    builder.Connect(
        bridge.GetOutputPort("sensor_temperature"), fsm.GetInputPort("sensor_temperature")
    )
    logs = {
        name: LogVectorOutput(bridge.GetOutputPort(name), builder)
        for name in ("liquid_fraction", "stiffness", "alloy_temperature", "sensor_temperature")
    }
    state_log = LogVectorOutput(fsm.GetOutputPort("fsm_state"), builder)
    simulator = Simulator(builder.Build())
    root = simulator.get_mutable_context()
    root.SetAccuracy(1e-6)
    # Melt from room temperature with the request held, then 10 minutes of FLEXIBLE.
    hold_from_s = transition_duration_s(2, 20.0, True, params) + 2 * params.fsm.control_period_s
    simulator.AdvanceTo(hold_from_s + 600.0)
    data = {name: log.FindLog(root).data() for name, log in logs.items()}
    times = logs["stiffness"].FindLog(root).sample_times()
    states = state_log.FindLog(root).data()
    held = times >= hold_from_s
    assert np.all(states[:, held] == FsmState.FLEXIBLE)
    assert np.all(data["stiffness"][:, held] == 1.0)
    assert data["liquid_fraction"][:, held].min() >= params.thermal.flexible_liquid_fraction
    assert data["alloy_temperature"].max() < params.fsm.max_temperature_degC
    assert data["sensor_temperature"].max() < params.fsm.max_temperature_degC
    # And it holds near the 63 degC setpoint at the end.
    np.testing.assert_allclose(data["sensor_temperature"][:, -1], 63.0, atol=0.5)


def test_set_segment_states_starts_the_fsm_in_given_states():
    fsm = StiffnessFSM(StiffnessFSMParams())
    context = fsm.CreateDefaultContext()
    fsm.set_segment_states(
        context,
        [
            SegmentFsm(FsmState.FLEXIBLE, FaultReason.NONE, 4.0),
            SegmentFsm(FsmState.FAULT, FaultReason.TIMEOUT, 5.0),
        ],
    )
    assert fsm.fault_reason(context) == [FaultReason.NONE, FaultReason.TIMEOUT]
    assert fsm.GetOutputPort("believed_stiffness").Eval(context).tolist() == [1.0, 1.0]
    assert fsm.GetOutputPort("fsm_state").Eval(context).tolist() == [
        FsmState.FLEXIBLE,
        FsmState.FAULT,
    ]


@pytest.mark.parametrize("bad", [math.nan, 7.0, -3.0])
def test_invalid_request_faults_the_segment_with_heater_off(bad):
    fsm = StiffnessFSM(StiffnessFSMParams())
    context = _fsm_context(fsm, [1.0, 1.0], [40.0, 40.0])
    _tick(fsm, context)
    assert _outputs(fsm, context)["heater_duty"] == [1.0, 1.0]
    fsm.GetInputPort("stiffness_request").FixValue(context, [bad, 1.0])
    _tick(fsm, context)
    out = _outputs(fsm, context)
    assert out["fsm_state"] == [FsmState.FAULT, FsmState.MELTING]
    assert out["fault"] == [FaultReason.INVALID_REQUEST, FaultReason.NONE]
    assert out["heater_duty"][0] == 0.0 and out["heater_duty"][1] > 0.0
    # Latched: a valid request other than reset does not clear it; reset does.
    fsm.GetInputPort("stiffness_request").FixValue(context, [1.0, 1.0])
    _tick(fsm, context)
    assert _outputs(fsm, context)["fsm_state"][0] == FsmState.FAULT
    fsm.GetInputPort("stiffness_request").FixValue(context, [2.0, 1.0])
    _tick(fsm, context)
    assert _outputs(fsm, context)["fsm_state"][0] == FsmState.RIGID
