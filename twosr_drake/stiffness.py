"""The stiffness finite-state machine of one bridge segment, as plain functions.

The LU firmware runs one machine per segment (paper section 2). It
sees only the thermistor reading and the host's request, so its state is a *belief*: the
physical phase lives in the thermal model, never here.

Request encoding (one float per segment, exactly one of these integers; anything else, 1.5
or 0.9999 included, is INVALID_REQUEST, so that no value between two requests can act as a
reset):

    -1  solidify    0  keep (continue whatever is under way)    +1  melt    2  reset a FAULT

Reset is a separate value so that a latched fault cannot be cleared by an ordinary melt or
solidify command; outside FAULT it means keep.

Transitions, one per control period (``step``), checked in this order:

1. FAULT is latched: only a reset leaves it, and only if the reading is valid and not over
   the maximum again; it goes to SOLIDIFYING (or RIGID if the reading is already at or below
   the solidify threshold), since the alloy may still be molten.
2. Faults, from any other state: a reading that is not a number (SENSOR_NOT_A_NUMBER), outside
   the NTC calibration range (SENSOR_OUT_OF_RANGE) or above the maximum temperature
   (OVER_TEMPERATURE); MELTING or SOLIDIFYING for longer than its timeout (TIMEOUT).
3. The transition table:

    | state       | request   | next                                   | heater        |
    |-------------|-----------|----------------------------------------|---------------|
    | RIGID       | -1 or 0   | RIGID                                  | off           |
    | RIGID       | +1        | MELTING                                | melt duty     |
    | MELTING     | +1 or 0   | MELTING, FLEXIBLE once T >= 62 degC    | melt duty     |
    | MELTING     | -1        | SOLIDIFYING                            | off           |
    | FLEXIBLE    | +1 or 0   | FLEXIBLE                               | thermostat    |
    | FLEXIBLE    | -1        | SOLIDIFYING                            | off           |
    | SOLIDIFYING | -1 or 0   | SOLIDIFYING, RIGID once T <= 53 degC   | off           |
    | SOLIDIFYING | +1        | MELTING                                | melt duty     |

The heater duty is computed from the state *after* the step, so a fault switches the heater
off in the same control period that detects it. The thermostat is proportional: full duty
up to 1/gain below the hold setpoint, zero at and above it, so the only overshoot is the heat
already stored in the alloy when the reading reaches the setpoint (a few kelvin, far from the
maximum temperature).
"""

from __future__ import annotations

import dataclasses as dc
import enum
import math

from twosr_drake.params import StiffnessFSMParams


class FsmState(enum.IntEnum):
    """Believed stiffness state of one segment."""

    RIGID = 0
    MELTING = 1
    FLEXIBLE = 2
    SOLIDIFYING = 3
    FAULT = 4


class Request(enum.IntEnum):
    """Host command for one segment (the ``stiffness_request`` port's values)."""

    SOLIDIFY = -1
    KEEP = 0
    MELT = 1
    RESET = 2


class FaultReason(enum.IntEnum):
    """Why a segment is in FAULT (NONE outside FAULT); the ``fault`` port's values."""

    NONE = 0
    OVER_TEMPERATURE = 1
    SENSOR_NOT_A_NUMBER = 2
    SENSOR_OUT_OF_RANGE = 3
    TIMEOUT = 4
    INVALID_REQUEST = 5
    SENSOR_IMPLAUSIBLE = (
        6  # the reading disagrees with the thermal model (twosr_drake.thermal_monitor)
    )
    HEATER_STUCK = 7  # the reading rises with the heater off
    HEATING_TOO_LONG = 8  # full duty for longer than the state allows


# Request-driven rows of the table; every pair not listed keeps its state.
_ON_REQUEST = {
    (FsmState.RIGID, Request.MELT): FsmState.MELTING,
    (FsmState.MELTING, Request.SOLIDIFY): FsmState.SOLIDIFYING,
    (FsmState.FLEXIBLE, Request.SOLIDIFY): FsmState.SOLIDIFYING,
    (FsmState.SOLIDIFYING, Request.MELT): FsmState.MELTING,
}


@dc.dataclass(frozen=True)
class SegmentFsm:
    """The FSM's memory for one segment.

    Args:
        state: the believed state.
        reason: why it is in FAULT (NONE otherwise).
        entered_s: time at which it entered ``state`` (for the timeouts).
    """

    state: FsmState = FsmState.RIGID
    reason: FaultReason = FaultReason.NONE
    entered_s: float = 0.0


def decode_request(value: float) -> Request:
    """The Request a port value encodes; raises ValueError for anything else."""
    if not math.isfinite(value) or value not in {r.value for r in Request}:
        raise ValueError(f"stiffness_request must be exactly -1, 0, +1 or 2 (reset), got {value!r}")
    return Request(int(value))


def sensor_fault(temperature_degC: float, p: StiffnessFSMParams) -> FaultReason:
    """The fault a thermistor reading shows by itself, NONE if it is a usable reading."""
    if math.isnan(temperature_degC):
        return FaultReason.SENSOR_NOT_A_NUMBER
    if not p.sensor_min_degC <= temperature_degC <= p.sensor_max_degC:
        return FaultReason.SENSOR_OUT_OF_RANGE
    if temperature_degC > p.max_temperature_degC:
        return FaultReason.OVER_TEMPERATURE
    return FaultReason.NONE


def _enter(current: SegmentFsm, state: FsmState, now_s: float) -> SegmentFsm:
    """Move to a state, stamping the entry time only when the state changes."""
    if state == current.state:
        return current
    return SegmentFsm(state, FaultReason.NONE, now_s)


def step(
    current: SegmentFsm,
    request: Request,
    temperature_degC: float,
    now_s: float,
    p: StiffnessFSMParams,
) -> SegmentFsm:
    """One control period of the FSM (see the module docstring for the order of checks).

    Args:
        current: the FSM's memory before the step.
        request: the host's request.
        temperature_degC: the thermistor reading.
        now_s: the current time.
        p: the FSM parameters.
    """
    fault = sensor_fault(temperature_degC, p)
    if current.state == FsmState.FAULT:
        if request != Request.RESET or fault != FaultReason.NONE:
            return current
        cooled = temperature_degC <= p.solidify_threshold_degC
        return SegmentFsm(
            FsmState.RIGID if cooled else FsmState.SOLIDIFYING, FaultReason.NONE, now_s
        )
    if fault != FaultReason.NONE:
        return SegmentFsm(FsmState.FAULT, fault, now_s)
    timeouts = {FsmState.MELTING: p.melt_timeout_s, FsmState.SOLIDIFYING: p.solidify_timeout_s}
    if current.state in timeouts and now_s - current.entered_s > timeouts[current.state]:
        return SegmentFsm(FsmState.FAULT, FaultReason.TIMEOUT, now_s)
    if (current.state, request) in _ON_REQUEST:
        return _enter(current, _ON_REQUEST[(current.state, request)], now_s)
    if current.state == FsmState.MELTING and temperature_degC >= p.melt_threshold_degC:
        return _enter(current, FsmState.FLEXIBLE, now_s)
    if current.state == FsmState.SOLIDIFYING and temperature_degC <= p.solidify_threshold_degC:
        return _enter(current, FsmState.RIGID, now_s)
    return current


def step_from_port(
    current: SegmentFsm,
    request_value: float,
    temperature_degC: float,
    now_s: float,
    p: StiffnessFSMParams,
) -> SegmentFsm:
    """``step`` for a raw ``stiffness_request`` port value.

    A value that encodes no Request (NaN, 7) is a host fault: the segment latches FAULT with
    INVALID_REQUEST, heater off, rather than raising inside a running simulation or robot.
    """
    try:
        request = decode_request(request_value)
    except ValueError:
        if current.state == FsmState.FAULT:
            return current
        return SegmentFsm(FsmState.FAULT, FaultReason.INVALID_REQUEST, now_s)
    return step(current, request, temperature_degC, now_s, p)


def heater_duty(state: FsmState, temperature_degC: float, p: StiffnessFSMParams) -> float:
    """Heater duty the FSM holds for a state and reading (0 in every state but two)."""
    if state == FsmState.MELTING:
        return p.melt_duty
    if state == FsmState.FLEXIBLE:
        error = p.hold_setpoint_degC - temperature_degC
        return min(max(p.thermostat_gain_per_K * error, 0.0), p.melt_duty)
    return 0.0


def believed_stiffness(state: FsmState) -> float:
    """1 where the FSM believes the segment can bend, else 0.

    SOLIDIFYING counts as flexible until the reading proves the alloy solid, and so does
    FAULT: a segment whose temperature is unknown may be soft, so nothing should rely on it
    being rigid.
    """
    return 1.0 if state in (FsmState.FLEXIBLE, FsmState.SOLIDIFYING, FsmState.FAULT) else 0.0


def in_transition(state: FsmState) -> bool:
    """True while the wheels must be held still: a transition is under way, or a fault."""
    return state in (FsmState.MELTING, FsmState.SOLIDIFYING, FsmState.FAULT)
