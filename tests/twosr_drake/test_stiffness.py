"""The stiffness FSM as plain functions: every table row, thresholds, hysteresis, faults."""

import math

import pytest

from twosr_drake.params import StiffnessFSMParams
from twosr_drake.stiffness import (
    FaultReason,
    FsmState,
    Request,
    SegmentFsm,
    believed_stiffness,
    decode_request,
    heater_duty,
    in_transition,
    step,
)

P = StiffnessFSMParams()
R, M, F, S, X = (
    FsmState.RIGID,
    FsmState.MELTING,
    FsmState.FLEXIBLE,
    FsmState.SOLIDIFYING,
    FsmState.FAULT,
)
COLD, MID, HOT = 40.0, 57.0, 63.0  # below 53, inside the 53-62 band, above 62 (degC)


def _next(state, request, temperature, now=1.0, entered=0.0):
    return step(SegmentFsm(state, FaultReason.NONE, entered), request, temperature, now, P)


# (state, request, reading) -> next state: the FSM table of paper §2, with the
# in-between states, written out by hand.
TABLE = [
    (R, Request.KEEP, COLD, R),
    (R, Request.SOLIDIFY, COLD, R),
    (R, Request.KEEP, HOT, R),
    (R, Request.MELT, COLD, M),
    (R, Request.MELT, HOT, M),
    (M, Request.MELT, MID, M),
    (M, Request.KEEP, MID, M),
    (M, Request.MELT, HOT, F),
    (M, Request.KEEP, HOT, F),
    (M, Request.SOLIDIFY, MID, S),
    (M, Request.SOLIDIFY, HOT, S),
    (F, Request.KEEP, HOT, F),
    (F, Request.MELT, HOT, F),
    (F, Request.KEEP, MID, F),
    (F, Request.SOLIDIFY, HOT, S),
    (F, Request.SOLIDIFY, COLD, S),
    (S, Request.SOLIDIFY, MID, S),
    (S, Request.KEEP, MID, S),
    (S, Request.SOLIDIFY, COLD, R),
    (S, Request.KEEP, COLD, R),
    (S, Request.MELT, MID, M),
    (S, Request.MELT, COLD, M),
    (R, Request.RESET, COLD, R),
    (F, Request.RESET, HOT, F),
]


@pytest.mark.parametrize("state, command, temperature, expected", TABLE)
def test_transition_table_row(state, command, temperature, expected):
    assert _next(state, command, temperature).state == expected


def test_thresholds_are_inclusive_at_62_and_53():
    assert _next(M, Request.MELT, 62.0).state == F
    assert _next(M, Request.MELT, 61.99).state == M
    assert _next(S, Request.SOLIDIFY, 53.0).state == R
    assert _next(S, Request.SOLIDIFY, 53.01).state == S


@pytest.mark.parametrize("temperature", [53.01, 55.0, 57.5, 60.0, 61.99])
@pytest.mark.parametrize("state", [R, M, F, S])
def test_hysteresis_band_never_flips(state, temperature):
    keep = {R: Request.SOLIDIFY, M: Request.MELT, F: Request.MELT, S: Request.SOLIDIFY}[state]
    assert _next(state, keep, temperature).state == state
    assert _next(state, Request.KEEP, temperature).state == state


def test_entry_time_is_kept_while_the_state_is_kept():
    melting = _next(R, Request.MELT, COLD, now=3.0)
    assert melting.entered_s == 3.0
    assert step(melting, Request.KEEP, MID, 5.0, P).entered_s == 3.0
    assert step(melting, Request.KEEP, HOT, 9.0, P).entered_s == 9.0


def test_heater_duty_per_state():
    assert heater_duty(R, COLD, P) == 0.0
    assert heater_duty(M, COLD, P) == 1.0
    assert heater_duty(S, HOT, P) == 0.0
    assert heater_duty(X, COLD, P) == 0.0
    # Thermostat: proportional below 63 degC, off at and above it, never above full duty.
    assert heater_duty(F, 63.0, P) == 0.0
    assert heater_duty(F, 64.0, P) == 0.0
    assert heater_duty(F, 62.75, P) == pytest.approx(0.25 * P.thermostat_gain_per_K)
    assert heater_duty(F, 30.0, P) == 1.0


def test_belief_and_transition_flags():
    assert [believed_stiffness(s) for s in (R, M, F, S, X)] == [0.0, 0.0, 1.0, 1.0, 1.0]
    assert [in_transition(s) for s in (R, M, F, S, X)] == [False, True, False, True, True]


@pytest.mark.parametrize(
    "reading, reason",
    [
        (math.nan, FaultReason.SENSOR_NOT_A_NUMBER),
        (-40.0, FaultReason.SENSOR_OUT_OF_RANGE),
        (200.0, FaultReason.SENSOR_OUT_OF_RANGE),
        (85.5, FaultReason.OVER_TEMPERATURE),
    ],
)
@pytest.mark.parametrize("state", [R, M, F, S])
def test_sensor_faults_from_every_state_turn_the_heater_off(state, reading, reason):
    faulted = _next(state, Request.MELT, reading)
    assert (faulted.state, faulted.reason) == (X, reason)
    assert heater_duty(faulted.state, reading, P) == 0.0


def test_85_degC_itself_is_not_a_fault():
    assert _next(F, Request.KEEP, 85.0).state == F


@pytest.mark.parametrize("state, timeout", [(M, P.melt_timeout_s), (S, P.solidify_timeout_s)])
def test_timeout_faults_a_transition_that_lasts_too_long(state, timeout):
    assert _next(state, Request.KEEP, MID, now=timeout - 0.1).state == state
    late = _next(state, Request.KEEP, MID, now=timeout + 0.1)
    assert (late.state, late.reason) == (X, FaultReason.TIMEOUT)


def test_fault_is_latched_until_a_reset_with_a_valid_reading():
    fault = _next(F, Request.KEEP, 90.0)
    for request in (Request.KEEP, Request.MELT, Request.SOLIDIFY):
        kept = step(fault, request, COLD, 2.0, P)
        assert (kept.state, kept.reason) == (X, FaultReason.OVER_TEMPERATURE)
    # A reset while the reading is still bad keeps the fault and its original reason.
    assert step(fault, Request.RESET, math.nan, 2.0, P) == fault
    assert step(fault, Request.RESET, 90.0, 2.0, P) == fault
    # A valid reset: still hot -> SOLIDIFYING (the alloy may be molten), cold -> RIGID.
    hot = step(fault, Request.RESET, 70.0, 3.0, P)
    assert (hot.state, hot.reason, hot.entered_s) == (S, FaultReason.NONE, 3.0)
    assert step(fault, Request.RESET, COLD, 3.0, P).state == R


def test_request_decoding_takes_exact_integers_only():
    assert [decode_request(v) for v in (-1.0, 0.0, 1.0, 2.0, 1)] == [
        Request.SOLIDIFY,
        Request.KEEP,
        Request.MELT,
        Request.RESET,
        Request.MELT,
    ]
    # Rounding would make 1.5 a reset and 0.9999 a melt: neither is a request.
    for bad in (3.0, -2.0, math.nan, 1.5, 0.9999, -0.5, 1.0 + 1e-12, math.inf):
        with pytest.raises(ValueError, match="stiffness_request"):
            decode_request(bad)
