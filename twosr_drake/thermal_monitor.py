"""Thermal safety that does not trust the thermistor: a model-based observer per segment.

The stiffness FSM acts on one NTC reading per segment. A sensor that freezes (a cracked
solder joint, a stuck ADC) or a heater whose MOSFET fails short makes that reading lie, and
the FSM then cooks the alloy: frozen at 61 degC while heating it never reaches the melt
threshold and heats at full duty towards ~170 degC. Field's metal housings and the silicone
cable chain do not survive much above 75-80 degC.

``monitor_step`` runs, once per FSM period, the bridge's own two-node model
(twosr_drake.thermal: enthalpy of the heated node, first-order thermistor node) driven by the
heater duty the FSM applied over the last period, and compares its predicted reading with
the sensor's:

    e_hat' = P d - G (T_a(e_hat) - T_amb) + C l r,      s_hat' = (T_a(e_hat) - s_hat)/tau_s + l r,
    r = T_measured - s_hat                               (the innovation)

The weak correction ``observer_gain_per_s`` (l) keeps the prediction on a real robot whose
heater, losses and capacity differ from the fitted model by 10-15 %; it acts only while
|r| <= ``observer_gate_K``, so a sensor that stops following the heat put in (frozen,
stuck) cannot drag the observer along: the model goes on at its own rate and |r| passes
``observer_residual_bound_K``:

- r > bound, the FSM's duty has been zero and the reading rose since the heater went off
  by more than ``stuck_rise_K``: heat arrives that nobody commands, HEATER_STUCK;
- any other |r| > bound: SENSOR_IMPLAUSIBLE.

Independently of the model, no state heats at full duty for longer than its limit
(``melt_max_heating_s`` in MELTING, ``flexible_max_full_heating_s`` in FLEXIBLE, where the
thermostat only needs full duty for a second or two after a dip): HEATING_TOO_LONG; and a
FLEXIBLE segment whose thermostat has been off for ``flexible_max_unheated_s`` reads a
temperature an unheated alloy cannot hold: SENSOR_IMPLAUSIBLE (a sensor frozen just above
the setpoint drifts away from the model too slowly for the residual to show it).

A reading that stands still says more than its level. A thermistor follows the alloy with
a lag, dT_s/dt = (T_a - T_s)/tau_s, so a reading that stays within ``still_band_K`` for
``still_window_s`` has the alloy under it at that reading, and away from the melting
point (``plateau_margin_K``: there the latent heat absorbs any imbalance, except in a
segment the FSM holds FLEXIBLE, whose thermostat keeps it above T_m) the alloy can only
stay there if the heat applied balances its losses, P d = G (T - T_amb). When the mean duty
of the still stretch is off that holding duty by more than ``hold_duty_factor`` (the
model's calibration error) and more than what a still reading lets the alloy move, the
sensor is frozen: SENSOR_IMPLAUSIBLE. This is what catches a sensor frozen at
or just above the thermostat's setpoint while FLEXIBLE: its duty is zero, the alloy cools onto
the melting plateau, the prediction follows it to T_m and the residual stays below the bound
(1-5 K), while the alloy solidifies under a segment the FSM believes flexible. The
honest readings that stand still are the thermostat's hold (balanced by construction), the
melting plateau, near-ambient drift (within the band) and the turning points of the lagging
reading, where the alloy still moves: the duty band's slack allows for that motion.

The observer starts at the first valid reading, in equilibrium (alloy = sensor), since a
robot switched on has been sitting still.

``supervised_step`` is one FSM period of one segment with its monitor: what
``systems.stiffness_fsm`` runs for each segment, and ``twosr_drake.thermal_faults`` without Drake.
"""

from __future__ import annotations

import dataclasses as dc
import math

from twosr_drake import stiffness, thermal
from twosr_drake.params import SegmentThermalParams, StiffnessFSMParams, ThermalParams
from twosr_drake.stiffness import FaultReason, FsmState, SegmentFsm


@dc.dataclass(frozen=True)
class MonitorState:
    """The monitor's memory for one segment (all NaN / 0 before the first reading).

    Fields:
        enthalpy_J: observed enthalpy of the heated node.
        sensor_degC: observed (predicted) thermistor reading.
        full_heating_s: how long the applied duty has been at the melt duty without a break.
        off_min_degC: lowest reading since the applied duty last was above zero (NaN while
            heating).
        unheated_s: how long the applied duty has been zero without a break.
        last_degC: the previous reading.
        still_min_degC, still_max_degC: lowest and highest reading of the current still
            stretch (the readings since the last one that left the band).
        still_s: how long the stretch has lasted.
        still_duty_s: the applied duty integrated over the stretch.
    """

    enthalpy_J: float = math.nan
    sensor_degC: float = math.nan
    full_heating_s: float = 0.0
    off_min_degC: float = math.nan
    unheated_s: float = 0.0
    last_degC: float = math.nan
    still_min_degC: float = math.nan
    still_max_degC: float = math.nan
    still_s: float = 0.0
    still_duty_s: float = 0.0

    @property
    def started(self) -> bool:
        return not math.isnan(self.enthalpy_J)


def start(seg: SegmentThermalParams, th: ThermalParams, reading_degC: float) -> MonitorState:
    """The monitor at rest at a reading (alloy and sensor in equilibrium)."""
    return MonitorState(thermal.enthalpy_J(seg, th, reading_degC), reading_degC, 0.0, reading_degC,
                        0.0, reading_degC, reading_degC, reading_degC, 0.0, 0.0)


def predict(seg: SegmentThermalParams, th: ThermalParams, enthalpy_J: float, sensor_degC: float,
            duty: float, dt_s: float, substep_s: float) -> tuple[float, float]:
    """The model's (enthalpy, sensor) after dt_s at constant duty (explicit Euler substeps)."""
    steps = max(1, math.ceil(dt_s / substep_s - 1e-9))
    h = dt_s / steps
    for _ in range(steps):
        de, ds = thermal.time_derivatives(seg, th, enthalpy_J, sensor_degC, duty)
        enthalpy_J, sensor_degC = enthalpy_J + h * de, sensor_degC + h * ds
    return enthalpy_J, sensor_degC


def monitor_step(m: MonitorState, *, state_heating_limit_s: float, state_unheated_limit_s: float,
                 held_liquid: bool = False, duty_applied: float,
                 reading_degC: float, dt_s: float, seg: SegmentThermalParams, th: ThermalParams,
                 p: StiffnessFSMParams) -> tuple[MonitorState, str, str]:
    """One FSM period of the monitor.

    Args:
        m: the memory before the step.
        state_heating_limit_s: longest full-duty heating the FSM's current state allows.
        state_unheated_limit_s: longest stretch without heat the state allows (FLEXIBLE:
            the thermostat only stays off while the reading is above its setpoint, which an
            unheated alloy cannot keep up for long).
        held_liquid: the FSM holds the segment melted (FLEXIBLE): its thermostat keeps the
            alloy above the melting point with power to spare, so a still reading there is no
            melting plateau.
        duty_applied: the heater duty held over the period that just ended.
        reading_degC: the sensor now (a valid, finite reading: invalid ones are the FSM's
            own SENSOR_* faults and skip the monitor).
        dt_s: the period.
        seg, th: the segment's and the bridge's thermal parameters (the model).
        p: the FSM parameters (bounds and gains).

    Returns:
        (new memory, verdict, reason): verdict "" while plausible, else the FaultReason name
        "SENSOR_IMPLAUSIBLE", "HEATER_STUCK" or "HEATING_TOO_LONG"; reason says why.
    """
    if not m.started:
        return start(seg, th, reading_degC), "", ""
    enthalpy, sensor = predict(seg, th, m.enthalpy_J, m.sensor_degC, duty_applied, dt_s,
                               p.observer_substep_s)
    residual = reading_degC - sensor
    # Gated correction: only a reading close to the prediction pulls the observer. A sensor
    # drifting away slowly would otherwise drag the observer along (a frozen reading while
    # the alloy cools at 0.3 K/s sits 3 K off forever at the default gain).
    gain = p.observer_gain_per_s * dt_s if abs(residual) <= p.observer_gate_K else 0.0
    enthalpy += gain * seg.heat_capacity_J_per_K * residual
    sensor += gain * residual
    full = m.full_heating_s + dt_s if duty_applied >= p.melt_duty else 0.0
    if duty_applied > 0.0:
        off_min = math.nan
    elif math.isnan(m.off_min_degC):
        off_min = reading_degC
    else:
        off_min = min(reading_degC, m.off_min_degC)
    unheated = m.unheated_s + dt_s if duty_applied == 0.0 else 0.0
    low, high = min(m.still_min_degC, reading_degC), max(m.still_max_degC, reading_degC)
    if high - low <= p.still_band_K:
        still_s, still_duty_s = m.still_s + dt_s, m.still_duty_s + duty_applied * dt_s
    else:
        low = high = reading_degC
        still_s = still_duty_s = 0.0
    new = MonitorState(enthalpy, sensor, full, off_min, unheated, reading_degC, low, high,
                       still_s, still_duty_s)
    if abs(residual) > p.observer_residual_bound_K:
        predicted = reading_degC - residual
        # A stuck heater keeps raising the thermistor, gradually through its lag; a reading
        # that stands still or jumps by the bound within one period is the sensor itself.
        rising = 0.0 < reading_degC - m.last_degC < p.observer_residual_bound_K
        if (residual > 0.0 and duty_applied == 0.0 and rising
                and reading_degC - off_min > p.stuck_rise_K):
            return new, "HEATER_STUCK", (
                f"reading rose {reading_degC - off_min:.1f} K to {reading_degC:.1f} degC with the "
                f"heater off; the model predicts {predicted:.1f} degC")
        return new, "SENSOR_IMPLAUSIBLE", (
            f"reading {reading_degC:.1f} degC, the thermal model predicts {predicted:.1f} degC "
            f"from the heat applied (bound {p.observer_residual_bound_K} K)")
    if full > state_heating_limit_s:
        return new, "HEATING_TOO_LONG", (
            f"heated at full duty for {full:.1f} s, the limit in this state is "
            f"{state_heating_limit_s:.1f} s")
    if still_s >= p.still_window_s:
        reason = still_reading_implausible(seg, th, p, 0.5 * (low + high), still_duty_s / still_s,
                                           still_s, plateau_possible=not held_liquid)
        if reason:
            return new, "SENSOR_IMPLAUSIBLE", reason
    if unheated > state_unheated_limit_s:
        return new, "SENSOR_IMPLAUSIBLE", (
            f"reading {reading_degC:.1f} degC held above the thermostat setpoint with the heater "
            f"off for {unheated:.1f} s (limit {state_unheated_limit_s:.1f} s): the alloy must cool")
    return new, "", ""


def still_reading_implausible(seg: SegmentThermalParams, th: ThermalParams, p: StiffnessFSMParams,
                              reading_degC: float, mean_duty: float, still_s: float, *,
                              plateau_possible: bool = True) -> str:
    """Why a reading that stood still for still_s at a mean applied duty is impossible ("" if
    it is not): see the module docstring.

    The alloy under a still reading holds its temperature only at the holding duty
    d_hold = G (T - T_amb) / P, known within ``hold_duty_factor`` either way (the model's
    calibration error). Widened by the duty that moves the alloy as far as a still reading
    allows: by the band over the stretch, or, at a turning point of the lagging reading
    (T_s'' = T_a' / tau_s), by T_a' = 8 tau_s band / still_s^2.
    """
    if plateau_possible and abs(reading_degC - th.melting_point_degC) <= p.plateau_margin_K:
        return ""
    power_W = th.heater_power_W
    holding = seg.loss_conductance_W_per_K * (reading_degC - th.ambient_degC) / power_W
    alloy_rate_K_per_s = max(p.still_band_K / still_s,
                             8.0 * seg.sensor_time_constant_s * p.still_band_K / still_s ** 2)
    slack = seg.heat_capacity_J_per_K * alloy_rate_K_per_s / power_W
    low, high = sorted((holding / p.hold_duty_factor, holding * p.hold_duty_factor))
    if low - slack <= mean_duty <= high + slack:
        return ""
    return (f"reading stood still at {reading_degC:.2f} degC for {still_s:.1f} s with mean duty "
            f"{mean_duty:.2f}; the alloy holds there only with duty {low - slack:.2f}-"
            f"{high + slack:.2f}: the sensor is frozen")


def supervised_step(segment: SegmentFsm, monitor: MonitorState, request_value: float,
                    reading_degC: float, now_s: float, duty_applied: float,
                    seg: SegmentThermalParams, th: ThermalParams,
                    p: StiffnessFSMParams) -> tuple[SegmentFsm, MonitorState, float, str, str]:
    """One FSM period of one segment: the FSM step, its monitor's verdict, the new duty.

    Args:
        segment: the FSM's memory before the step.
        monitor: the monitor's memory before the step.
        request_value: the raw stiffness_request value.
        reading_degC: the thermistor reading now.
        now_s: the time.
        duty_applied: the heater duty held over the period that just ended.
        seg, th: the model of this segment and of the bridge.
        p: the FSM parameters.

    Returns:
        (segment, monitor, duty, verdict, reason): the memories after the step, the duty to
        hold until the next one, and the monitor's verdict and reason when it latched FAULT
        in this step ("" otherwise).
    """
    new = stiffness.step_from_port(segment, request_value, reading_degC, now_s, p)
    verdict = reason = ""
    if stiffness.sensor_fault(reading_degC, p) == FaultReason.NONE:
        if segment.state == FsmState.FAULT and new.state != FsmState.FAULT:
            monitor = MonitorState()      # a reset: the monitor starts again
        monitor, verdict, reason = monitor_step(
            monitor, state_heating_limit_s=_heating_limit_s(segment.state, p),
            state_unheated_limit_s=_unheated_limit_s(segment.state, p),
            held_liquid=segment.state == FsmState.FLEXIBLE, duty_applied=duty_applied, reading_degC=reading_degC,
            dt_s=p.control_period_s, seg=seg, th=th, p=p)
        if verdict and segment.state != FsmState.FAULT and new.state != FsmState.FAULT:
            new = SegmentFsm(FsmState.FAULT, FaultReason[verdict], now_s)
        else:
            verdict = reason = ""
        if new.state != segment.state:
            # The heating limits are per state: MELTING's full duty does not count in FLEXIBLE.
            monitor = dc.replace(monitor, full_heating_s=0.0)
    # The duty follows the state after the step: a fault turns the heater off at once.
    return new, monitor, stiffness.heater_duty(new.state, reading_degC, p), verdict, reason


def _heating_limit_s(state: FsmState, p: StiffnessFSMParams) -> float:
    return {FsmState.MELTING: p.melt_max_heating_s,
            FsmState.FLEXIBLE: p.flexible_max_full_heating_s}.get(state, 0.0)


def _unheated_limit_s(state: FsmState, p: StiffnessFSMParams) -> float:
    return p.flexible_max_unheated_s if state == FsmState.FLEXIBLE else math.inf
