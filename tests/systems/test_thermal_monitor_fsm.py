"""The FSM's thermal monitor on the simulated bridge: a lying sensor or a stuck heater is
caught before the alloy passes 75 degC, and an honest robot whose physics differ from the
model by 10 % is never flagged.

Cases are seeded families (the monitor's gain and bound were tuned on a separate seed of a
numpy model with 15 % parameter errors, not on these).
"""

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from twosr_drake import thermal
from twosr_drake.params import Params
from twosr_drake.stiffness import FaultReason, FsmState
from twosr_drake.systems.override_after import OverrideAfter
from twosr_drake.systems.stiffness_fsm import StiffnessFSM
from twosr_drake.systems.thermal_bridge import ThermalBridge

ALLOY_LIMIT_DEGC = 75.0
"""Field's metal housings and the silicone chain: the figure of issue 10."""


def _frozen_sensor(segment, value_degC, at_s):
    return OverrideAfter(segment, value_degC, at_s)


def _stuck_heater(segment, at_s):
    return OverrideAfter(segment, 1.0, at_s)


def _run(params, request, end_s, *, sensor=None, heater=None, truth=None, start_degC=20.0):
    """FSM + bridge (the truth, `truth` thermal params if given), optional fault injectors."""
    builder = DiagramBuilder()
    fsm = builder.AddSystem(StiffnessFSM(params.fsm, params.thermal))
    bridge = builder.AddSystem(ThermalBridge(truth if truth is not None else params.thermal))
    source = builder.AddSystem(request)
    builder.Connect(source.get_output_port(), fsm.GetInputPort("stiffness_request"))
    duty = fsm.GetOutputPort("heater_duty")
    if heater is not None:
        builder.AddSystem(heater)
        builder.Connect(duty, heater.get_input_port())
        duty = heater.get_output_port()
    builder.Connect(duty, bridge.GetInputPort("heater_duty"))
    reading = bridge.GetOutputPort("sensor_temperature")
    if sensor is not None:
        builder.AddSystem(sensor)
        builder.Connect(reading, sensor.get_input_port())
        reading = sensor.get_output_port()
    builder.Connect(reading, fsm.GetInputPort("sensor_temperature"))
    alloy = LogVectorOutput(bridge.GetOutputPort("alloy_temperature"), builder, 0.05)
    faults = LogVectorOutput(fsm.GetOutputPort("fault"), builder, 0.05)
    states = LogVectorOutput(fsm.GetOutputPort("fsm_state"), builder, 0.05)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    root.SetAccuracy(1e-6)
    bridge.set_temperatures(bridge.GetMyMutableContextFromRoot(root), [start_degC, start_degC])
    simulator.AdvanceTo(end_s)
    log = {
        name: sink.FindLog(root)
        for name, sink in (("alloy", alloy), ("fault", faults), ("state", states))
    }
    return log["alloy"].sample_times(), {k: v.data() for k, v in log.items()}


def _first(times, mask):
    return times[np.argmax(mask)] if np.any(mask) else math.inf


def _assert_caught_before_limit(times, data, segment, reason, *, heater_obeys=True):
    fault_at = _first(times, data["fault"][segment] == float(reason))
    hot_at = _first(times, data["alloy"][segment] > ALLOY_LIMIT_DEGC)
    assert fault_at < math.inf, f"never caught; fault codes {set(data['fault'][segment])}"
    assert fault_at < hot_at
    if heater_obeys:  # a stuck heater heats on whatever the FSM does: detection is all
        assert data["alloy"][segment].max() < ALLOY_LIMIT_DEGC
    # Heater off from the fault on: the state is FAULT to the end.
    assert np.all(data["state"][segment][times >= fault_at + 0.1] == FsmState.FAULT)


def _melt_request():
    return ConstantVectorSource([1.0, 1.0])


@pytest.mark.parametrize("seed", range(6))
def test_a_sensor_freezing_while_melting_is_caught_before_75_degC(seed):
    rng = np.random.default_rng(100 + seed)
    params = Params()
    segment = seed % 2
    start = float(rng.uniform(15.0, 35.0))
    frozen = float(rng.uniform(40.0, params.fsm.melt_threshold_degC - 0.1))
    seg = params.thermal.segments[segment]
    # The sensor freezes the instant it reads `frozen` while heating at the melt duty.
    at_s = thermal.sensor_crossing_s(
        seg,
        params.thermal,
        thermal.enthalpy_J(seg, params.thermal, start),
        start,
        params.fsm.melt_duty,
        frozen,
        rising=True,
    )
    times, data = _run(
        params,
        _melt_request(),
        at_s + 90.0,
        start_degC=start,
        sensor=_frozen_sensor(segment, frozen, at_s),
    )
    _assert_caught_before_limit(times, data, segment, FaultReason.SENSOR_IMPLAUSIBLE)


@pytest.mark.parametrize("seed", range(6))
def test_a_sensor_frozen_at_40_to_70_degC_while_flexible_is_caught_before_75_degC(seed):
    rng = np.random.default_rng(200 + seed)
    params = Params()
    segment = seed % 2
    frozen = float(rng.uniform(40.0, 70.0))
    flexible_s = thermal.transition_duration_s(segment + 1, 20.0, True, params)
    at_s = flexible_s + float(rng.uniform(1.0, 30.0))
    times, data = _run(
        params, _melt_request(), at_s + 120.0, sensor=_frozen_sensor(segment, frozen, at_s)
    )
    assert data["state"][segment][np.searchsorted(times, at_s) - 2] == FsmState.FLEXIBLE
    _assert_caught_before_limit(times, data, segment, FaultReason.SENSOR_IMPLAUSIBLE)


@pytest.mark.parametrize("seed", range(3))
def test_a_heater_stuck_on_while_rigid_is_caught_before_75_degC(seed):
    rng = np.random.default_rng(300 + seed)
    params = Params()
    segment = seed % 2
    at_s = float(rng.uniform(1.0, 30.0))
    times, data = _run(
        params, ConstantVectorSource([0.0, 0.0]), at_s + 120.0, heater=_stuck_heater(segment, at_s)
    )
    _assert_caught_before_limit(times, data, segment, FaultReason.HEATER_STUCK, heater_obeys=False)


class _MeltThenSolidify(LeafSystem):
    def __init__(self, solidify_at_s):
        super().__init__()
        self._at = solidify_at_s
        self.DeclareVectorOutputPort(
            "y",
            2,
            lambda c, o: o.SetFromVector([-1.0, -1.0] if c.get_time() >= self._at else [1.0, 1.0]),
        )


@pytest.mark.parametrize("seed", range(2))
def test_a_heater_that_stays_on_after_the_solidify_request_is_caught_before_75_degC(seed):
    rng = np.random.default_rng(400 + seed)
    params = Params()
    segment = seed % 2
    solidify_s = thermal.transition_duration_s(2, 20.0, True, params) + float(
        rng.uniform(2.0, 20.0)
    )
    times, data = _run(
        params,
        _MeltThenSolidify(solidify_s),
        solidify_s + 120.0,
        heater=_stuck_heater(segment, solidify_s),
    )
    _assert_caught_before_limit(times, data, segment, FaultReason.HEATER_STUCK, heater_obeys=False)


@pytest.mark.parametrize("seed", range(4))
def test_an_honest_robot_10_percent_off_the_model_is_never_flagged(seed):
    # The truth's capacity, latent heat, losses, sensor lag and supply voltage each differ
    # from the FSM's model by up to 10 %: a full melt -> hold -> solidify cycle stays healthy.
    rng = np.random.default_rng(500 + seed)
    params = Params()
    f = lambda: float(rng.uniform(0.9, 1.1))  # noqa: E731
    truth = dc.replace(
        params.thermal,
        supply_voltage_V=params.thermal.supply_voltage_V * f(),
        segments=[
            dc.replace(
                s,
                heat_capacity_J_per_K=s.heat_capacity_J_per_K * f(),
                latent_heat_J=s.latent_heat_J * f(),
                loss_conductance_W_per_K=s.loss_conductance_W_per_K * f(),
                sensor_time_constant_s=s.sensor_time_constant_s * f(),
            )
            for s in params.thermal.segments
        ],
    )
    start = float(rng.uniform(15.0, 40.0))
    solidify_s = 75.0 + float(rng.uniform(0.0, 60.0))
    times, data = _run(
        params, _MeltThenSolidify(solidify_s), solidify_s + 110.0, truth=truth, start_degC=start
    )
    assert np.all(data["fault"] == 0.0), {float(c) for c in data["fault"].ravel()}
    for segment in (0, 1):
        states = set(data["state"][segment].tolist())
        assert FsmState.FLEXIBLE in states
    assert np.all(data["state"][:, -1] == FsmState.RIGID)


def test_full_duty_for_too_long_while_flexible_latches_heating_too_long():
    # A sensor stuck at 61 degC would also be caught as SENSOR_IMPLAUSIBLE; with the observer,
    # the jump bound and the still-reading check made blind (huge bound, resolution step and
    # window) the heating-time limit alone still stops it.
    params = Params()
    params.fsm.observer_residual_bound_K = 1e3
    params.fsm.sensor_resolution_K = 100.0
    params.fsm.still_window_s = 1e3
    flexible_s = thermal.transition_duration_s(1, 20.0, True, params)
    at_s = flexible_s + 5.0
    times, data = _run(params, _melt_request(), at_s + 60.0, sensor=_frozen_sensor(0, 61.0, at_s))
    fault_at = _first(times, data["fault"][0] == float(FaultReason.HEATING_TOO_LONG))
    assert fault_at == pytest.approx(at_s + params.fsm.flexible_max_full_heating_s, abs=0.35)
