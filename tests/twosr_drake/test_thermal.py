"""The thermal model without Drake: node equations, closed-form durations, calibration."""

import dataclasses as dc
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from twosr_drake import thermal
from twosr_drake.errors import ConfigError
from twosr_drake.params import Params, SegmentThermalParams, ThermalParams, load_params

# In-robot durations the authors measured, written out here, independent of the module.
HEATING_TARGETS = [
    (20.0, 45.0, 63.0),
    (30.0, 33.0, 40.0),
    (33.5, 33.0, 40.0),
    (37.0, 33.0, 40.0),
    (53.0, 13.0, 18.0),
]
COOLING_TARGETS = {1: (45.0, 58.0), 2: (69.0, 79.0)}


def test_heater_is_four_modules_of_1_7_ohm_at_about_one_amp():
    p = ThermalParams()
    assert p.heater_resistance_ohm == pytest.approx(6.8)
    assert p.heater_current_A == pytest.approx(1.0, abs=0.05)
    assert thermal.heater_power_W(p, 0.5) == pytest.approx(0.5 * 6.8**2 / 6.8)
    assert thermal.heater_power_W(p, 1.7) == thermal.heater_power_W(p, 1.0)
    assert thermal.heater_power_W(p, -0.3) == 0.0


def test_enthalpy_and_temperature_are_inverse_with_a_plateau_at_the_melting_point():
    p = ThermalParams()
    seg = p.segments[0]
    for t in (20.0, 45.0, 61.9, 62.1, 80.0):
        e = thermal.enthalpy_J(seg, p, t)
        assert thermal.alloy_temperature_degC(seg, p, e) == pytest.approx(t)
    assert thermal.liquid_fraction(seg, thermal.enthalpy_J(seg, p, 61.0)) == 0.0
    assert thermal.liquid_fraction(seg, thermal.enthalpy_J(seg, p, 63.0)) == 1.0
    half = 0.5 * seg.latent_heat_J
    assert thermal.alloy_temperature_degC(seg, p, half) == p.melting_point_degC
    assert thermal.liquid_fraction(seg, half) == pytest.approx(0.5)


def test_node_equations_match_a_hand_energy_balance():
    p = ThermalParams()
    seg = p.segments[1]
    e = thermal.enthalpy_J(seg, p, 40.0)
    de, ds = thermal.time_derivatives(seg, p, e, 35.0, 0.25)
    assert de == pytest.approx(0.25 * 6.8 - seg.loss_conductance_W_per_K * (40.0 - 20.0))
    assert ds == pytest.approx((40.0 - 35.0) / seg.sensor_time_constant_s)
    # On the plateau the temperature is fixed: the net power goes into melting.
    de, _ = thermal.time_derivatives(seg, p, 0.3 * seg.latent_heat_J, 62.0, 0.0)
    assert de == pytest.approx(-seg.loss_conductance_W_per_K * 42.0)


def test_segment_2_cools_markedly_slower():
    one, two = ThermalParams().segments
    assert two.loss_conductance_W_per_K < 0.8 * one.loss_conductance_W_per_K
    cool_1 = thermal.transition_duration_s(1, 63.0, False)
    cool_2 = thermal.transition_duration_s(2, 63.0, False)
    assert cool_2 > 1.25 * cool_1


def _integrated_crossing_s(seg, p, start_degC, duty, threshold, rising):
    """The same question answered by brute-force numerical integration of the node equations."""

    def rhs(t, x):
        return thermal.time_derivatives(seg, p, x[0], x[1], duty)

    def event(t, x):
        return x[1] - threshold

    event.terminal = True
    event.direction = 1 if rising else -1
    sol = solve_ivp(
        rhs,
        (0.0, 600.0),
        [thermal.enthalpy_J(seg, p, start_degC), start_degC],
        events=event,
        rtol=1e-10,
        atol=1e-10,
        max_step=0.05,
    )
    return sol.t_events[0][0]


@pytest.mark.parametrize("segment", [1, 2])
@pytest.mark.parametrize(
    "start_degC, to_flexible", [(20.0, True), (53.0, True), (63.0, False), (75.0, False)]
)
def test_closed_form_duration_matches_numerical_integration(segment, start_degC, to_flexible):
    params = Params()
    seg = params.thermal.segments[segment - 1]
    duty = params.fsm.melt_duty if to_flexible else 0.0
    threshold = (
        params.fsm.melt_threshold_degC if to_flexible else params.fsm.solidify_threshold_degC
    )
    expected = _integrated_crossing_s(seg, params.thermal, start_degC, duty, threshold, to_flexible)
    assert thermal.transition_duration_s(segment, start_degC, to_flexible, params) == pytest.approx(
        expected, abs=0.01
    )


@pytest.mark.parametrize("segment", [1, 2])
@pytest.mark.parametrize("start_degC, low_s, high_s", HEATING_TARGETS)
def test_rigid_to_flexible_durations_hit_the_targets(segment, start_degC, low_s, high_s):
    assert low_s <= thermal.transition_duration_s(segment, start_degC, True) <= high_s


@pytest.mark.parametrize("segment", [1, 2])
def test_flexible_to_rigid_durations_hit_the_targets(segment):
    low_s, high_s = COOLING_TARGETS[segment]
    assert low_s <= thermal.transition_duration_s(segment, 63.0, False) <= high_s


def test_durations_at_or_past_the_threshold_and_unreachable_ones():
    assert thermal.transition_duration_s(1, 62.0, True) == 0.0
    assert thermal.transition_duration_s(2, 50.0, False) == 0.0
    weak = Params()
    weak.thermal.supply_voltage_V = 2.0  # 0.59 W: the full-power equilibrium is about 33 degC
    assert thermal.transition_duration_s(1, 20.0, True, weak) == math.inf
    with pytest.raises(ValueError, match="1 or 2"):
        thermal.transition_duration_s(0, 20.0, True)


def test_overheated_segment_takes_longer_to_solidify():
    # the authors' in-robot measurements: 65-146 s after overheating to 68-80 degC, against 45-79 s from 63 degC.
    for segment in (1, 2):
        assert (
            thermal.transition_duration_s(segment, 75.0, False)
            > thermal.transition_duration_s(segment, 63.0, False) + 10.0
        )


def test_calibration_table_lists_every_target_inside_its_range():
    rows = thermal.calibration_table()
    assert len(rows) == 12
    assert all(row.inside for row in rows), [(r.target, r.model_s) for r in rows if not r.inside]
    # The bench average of 35.9 s corresponds to a warm start, between 30 and 37 degC.
    for segment in (1, 2):
        t0 = thermal.start_temperature_for_duration_degC(
            segment, thermal.PAPER_BENCH_RIGID_TO_FLEXIBLE_S
        )
        assert 30.0 < t0 < 37.0


def test_validation_names_the_field():
    bad = ThermalParams()
    bad.segments = [dc.replace(bad.segments[0], sensor_time_constant_s=500.0), bad.segments[1]]
    with pytest.raises(ConfigError, match=r"segments\[0\].sensor_time_constant_s"):
        bad.validate()
    with pytest.raises(ConfigError, match="fsm.melt_threshold_degC: must be above solidify"):
        load_params(data="fsm: {solidify_threshold_degC: 70.0}")
    with pytest.raises(ConfigError, match="rigid_liquid_fraction"):
        load_params(data="thermal: {rigid_liquid_fraction: 0.95}")
    loaded = load_params(data="thermal: {segments: [{latent_heat_J: 20.0}, {latent_heat_J: 30.0}]}")
    assert loaded.thermal.segments[1].latent_heat_J == 30.0
    assert isinstance(loaded.thermal.segments[0], SegmentThermalParams)
    assert np.isfinite(loaded.thermal.segments[0].heat_capacity_J_per_K)
