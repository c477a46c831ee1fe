"""The stiffness FSM's thermal monitor against a frozen thermistor, on the numpy bridge model:
every frozen value 40-70 degC in 1 degC steps, while heating and while flexible, each case on
its own robot whose thermal parameters are off the FSM's model by up to 10 %.

The monitor's numbers were tuned with benchmarks/thermal_monitor.py on TUNING_SEEDS with
15 % errors; these are TEST_SEEDS. Judged on the truth model: the alloy's peak temperature,
its liquid fraction and physical phase, never the monitor's own quantities.
"""

import dataclasses as dc
import math

import numpy as np
import pytest

from twosr_drake.params import Params
from twosr_drake.thermal_faults import (
    ALLOY_LIMIT_DEGC,
    FLEXIBLE,
    HEATING,
    SOLIDIFYING,
    TEST_SEEDS,
    corner_robots,
    frozen_sensor_cases,
    frozen_sensor_robots,
    honest_envelope,
    perturbed_robot,
    perturbed_thermal,
    run_case,
    run_cases,
    run_honest_cycle,
    slowest_melt_s,
    slowest_robot,
)

SPREAD = 0.10
VALUES_DEGC = range(40, 71)


@pytest.fixture(scope="module")
def results():
    params = Params()
    return [
        (case, run_case(case, params, truth))
        for case, truth in frozen_sensor_cases(
            TEST_SEEDS[0], VALUES_DEGC, spread=SPREAD, params=params
        )
    ]


@pytest.mark.parametrize("when", [HEATING, FLEXIBLE])
def test_a_sensor_frozen_at_any_value_from_40_to_70_degC_is_caught_before_75_degC(results, when):
    cases = [(c, r) for c, r in results if c.when == when]
    assert sorted(c.value_degC for c, _ in cases) == [float(v) for v in VALUES_DEGC]
    for case, r in cases:
        assert r.frozen_s < math.inf, f"{case}: the fault came before the freeze ({r.verdict})"
        assert r.verdict == "SENSOR_IMPLAUSIBLE", (case, r)
        assert r.frozen_s <= r.fault_s < math.inf, (case, r)
        assert r.peak_degC < ALLOY_LIMIT_DEGC, (case, r)


def test_a_sensor_frozen_while_flexible_is_caught_before_the_alloy_turns_rigid(results):
    # The FSM believes the segment flexible from the freeze to the fault: the alloy must
    # still be molten then (the LUs would bend a solid segment).
    for case, r in results:
        if case.when == FLEXIBLE:
            assert r.believed_flexible_while_rigid_s == 0.0, (case, r)
            assert r.liquid_fraction_at_fault > Params().thermal.rigid_liquid_fraction, (case, r)


def test_the_frozen_thermostat_band_is_caught_within_seconds(results):
    # 63-67 degC while flexible: the thermostat's duty drops to zero and the alloy cools onto
    # the melting plateau, where the residual alone never passes its bound. The still
    # reading is caught while most of the alloy is liquid.
    band = [r for c, r in results if c.when == FLEXIBLE and 63.0 <= c.value_degC <= 67.0]
    assert len(band) == 5
    for r in band:
        assert r.fault_s - r.frozen_s <= 10.0, r
        assert r.liquid_fraction_at_fault > 0.5, r


@pytest.mark.parametrize("seed", TEST_SEEDS[10:22])
def test_an_honest_robot_off_the_model_is_never_flagged(seed):
    # Melt, hold flexible, solidify: the still-reading check must leave the thermostat's hold,
    # the melting plateau and the turning points of the lagging reading alone.
    params = Params()
    rng = np.random.default_rng(seed)
    truth = perturbed_thermal(params.thermal, rng, SPREAD)
    verdict, reason, at = run_honest_cycle(
        params,
        truth,
        int(rng.integers(2)),
        float(rng.uniform(15.0, 40.0)),
        float(rng.uniform(60.0, 150.0)),
        260.0,
    )
    assert verdict == "", f"{verdict} at {at:.1f} s: {reason}"


# Issue 17: no blind band. Robots 15 % off the model in air at 15-30 degC, every frozen value
# (here 0.1 degC steps), in MELTING, FLEXIBLE and SOLIDIFYING; benchmarks/thermal_monitor.py
# sweeps 40-75 degC on TUNING robots.

DENSE_DEGC = [round(40.0 + 0.1 * k, 1) for k in range(351)]
BLIND_BAND_DEGC = [round(62.0 + 0.1 * k, 1) for k in range(11)]


def _judge(cases_and_results):
    missed = [(c, r) for c, r in cases_and_results if not r.caught_in_time]
    assert not missed, missed[:5]


def test_every_value_40_to_75_degC_in_steps_of_0_1_is_caught_in_time():
    params = Params()
    template_truths = frozen_sensor_robots(TEST_SEEDS[1], 1, spread=0.15, params=params)
    assert [t.when for t, _ in template_truths] == [HEATING, FLEXIBLE, SOLIDIFYING]
    for template, truth in template_truths:
        cases = [dc.replace(template, value_degC=v) for v in DENSE_DEGC]
        results = run_cases(cases, params, truth)
        assert all(r.frozen_s < math.inf for r in results), template
        _judge(zip(cases, results))


def test_the_former_blind_band_and_a_stuck_reading_are_caught_on_robots_15_percent_off():
    # 62.2-62.9 degC while FLEXIBLE was never latched (the alloy to 80-138 degC, or
    # solidifying under a FLEXIBLE FSM); a reading stuck at its own value during the hold
    # was often an honest-looking hold. The probe tells them apart.
    params = Params()
    for template, truth in frozen_sensor_robots(TEST_SEEDS[2], 3, spread=0.15, params=params):
        cases = [dc.replace(template, value_degC=v) for v in BLIND_BAND_DEGC + [math.nan]]
        results = run_cases(cases, params, truth)
        _judge(zip(cases, results))
        if template.when == FLEXIBLE:
            stuck = results[-1]
            assert (
                stuck.jump_K == 0.0
                and stuck.liquid_fraction_at_fault > params.thermal.rigid_liquid_fraction
            )


@pytest.mark.parametrize("corner", range(0, 64, 9))
def test_an_honest_600_s_hold_on_a_corner_robot_raises_no_alarm(corner):
    # The corners of the accepted robots (every parameter 15 % one way, air 15 or 30 degC),
    # a melt, a 600 s hold (probed every time its reading stands still), a solidify; every
    # ninth corner here, all 64 in benchmarks/thermal_monitor.py.
    params = Params()
    truth = corner_robots(params)[corner]
    segment = corner % 2
    melt_s = params.fsm.melt_max_heating_s
    verdict, reason, at = run_honest_cycle(
        params, truth, segment, truth.ambient_degC, melt_s + 600.0, melt_s + 700.0
    )
    assert verdict == "", f"{verdict} at {at:.1f} s: {reason}"


def test_the_melt_heating_limit_covers_the_slowest_accepted_robot():
    # An honest melt of the slowest robot the monitor accepts, from the coldest air it
    # allows, must not trip HEATING_TOO_LONG (it did at 75 s), nor the melt timeout.
    params = Params()
    slowest = slowest_melt_s(params)
    assert slowest < params.fsm.melt_max_heating_s < params.fsm.melt_timeout_s
    slow = slowest_robot(params).thermal
    for segment in (0, 1):
        verdict, reason, at = run_honest_cycle(
            params, slow, segment, slow.ambient_degC, slowest + 5.0, slowest + 5.0
        )
        assert verdict == "", f"{verdict} at {at:.1f} s: {reason}"


@pytest.mark.parametrize("seed", TEST_SEEDS[30:33])
def test_the_monitors_numbers_lie_above_the_honest_envelope(seed):
    # observer_gate_K, observer_residual_bound_K, flexible_max_unheated_s and
    # melt_max_heating_s are derived from the worst honest figures over TUNING robots
    # (benchmarks/thermal_envelope.py); a TEST robot 15 % off, with the numbers out of the
    # way, stays below them (and the gate below the bound).
    params = Params()
    rng = np.random.default_rng(seed)
    truth = perturbed_robot(params.thermal, rng, params.fsm.model_error_fraction)
    hold = float(rng.uniform(5.0, 600.0))
    melt = params.fsm.melt_timeout_s
    envelope, verdict = honest_envelope(
        params,
        truth,
        int(rng.integers(2)),
        truth.ambient_degC + float(rng.uniform(0.0, 15.0)),
        melt + hold,
        melt + hold + 100.0,
    )
    assert verdict == ""
    p = params.fsm
    assert envelope.residual_K < p.observer_gate_K < p.observer_residual_bound_K
    assert envelope.flexible_unheated_s < p.flexible_max_unheated_s
    assert 0.0 < envelope.melt_full_heating_s < p.melt_max_heating_s
