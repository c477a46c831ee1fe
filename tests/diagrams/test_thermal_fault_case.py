"""Frozen thermistors in and around the former blind band (62.2-62.9 degC) through the Drake
diagram users run (StiffnessFSM + ThermalBridge), on TEST robots 15 % off the model in air at
15-30 degC: latched in time, as in the numpy family (the two integrate differently and the holds
are probed at their own instants, so the readings at the freeze differ slightly: the same
case, not the same bits)."""

import dataclasses as dc
import math

import pytest

from twosr_drake.diagrams.thermal_fault_case import run_case_in_drake
from twosr_drake.params import Params
from twosr_drake.thermal_faults import (
    FLEXIBLE,
    SOLIDIFYING,
    TEST_SEEDS,
    frozen_sensor_robots,
    run_case,
)

# The blind band was a FLEXIBLE one; MELTING is the numpy family's (test_thermal_faults.py).
ROBOTS = [
    (t, truth)
    for t, truth in frozen_sensor_robots(TEST_SEEDS[3], 2, spread=0.15)
    if t.when in (FLEXIBLE, SOLIDIFYING)
]


@pytest.mark.parametrize("robot", range(len(ROBOTS)))
def test_a_sensor_frozen_in_the_former_blind_band_is_latched_in_the_drake_diagram(robot):
    template, truth = ROBOTS[robot]
    params = Params()
    for value in (62.3, 62.6, 62.9, math.nan):
        case = dc.replace(template, value_degC=value)
        numpy_result = run_case(case, params, truth)
        assert numpy_result.frozen_s < math.inf, case
        result = run_case_in_drake(case, params, truth, numpy_result)
        assert result.caught_in_time, (case, result)
        # The alloy is judged on the bridge's own outputs: liquid when a FLEXIBLE case latches.
        if case.when == FLEXIBLE:
            assert result.liquid_fraction_at_fault > params.thermal.rigid_liquid_fraction, result
