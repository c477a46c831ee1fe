"""The stiffness FSM's thermal monitor against a frozen thermistor, on the numpy bridge model:
every frozen value 40-70 degC in 1 degC steps, while heating and while flexible, each case on
its own robot whose thermal parameters are off the FSM's model by up to 10 %.

The monitor's numbers were tuned with benchmarks/thermal_monitor.py on TUNING_SEEDS with
15 % errors; these are TEST_SEEDS. Judged on the truth model: the alloy's peak temperature,
its liquid fraction and physical phase, never the monitor's own quantities.
"""

import math

import numpy as np
import pytest

from twosr_drake.params import Params
from twosr_drake.thermal_faults import (ALLOY_LIMIT_DEGC, FLEXIBLE, HEATING, TEST_SEEDS,
                                        frozen_sensor_cases, perturbed_thermal,
                                        run_case, run_honest_cycle)

SPREAD = 0.10
VALUES_DEGC = range(40, 71)


@pytest.fixture(scope="module")
def results():
    params = Params()
    return [(case, run_case(case, params, truth))
            for case, truth in frozen_sensor_cases(TEST_SEEDS[0], VALUES_DEGC, spread=SPREAD,
                                                   params=params)]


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
    verdict, reason, at = run_honest_cycle(params, truth, int(rng.integers(2)),
                                           float(rng.uniform(15.0, 40.0)),
                                           float(rng.uniform(60.0, 150.0)), 260.0)
    assert verdict == "", f"{verdict} at {at:.1f} s: {reason}"
