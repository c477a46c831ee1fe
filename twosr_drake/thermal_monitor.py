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

The observer starts at the first valid reading, in equilibrium (alloy = sensor), since a
robot switched on has been sitting still.
"""

from __future__ import annotations

import dataclasses as dc
import math

from twosr_drake import thermal
from twosr_drake.params import SegmentThermalParams, StiffnessFSMParams, ThermalParams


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
    """

    enthalpy_J: float = math.nan
    sensor_degC: float = math.nan
    full_heating_s: float = 0.0
    off_min_degC: float = math.nan
    unheated_s: float = 0.0
    last_degC: float = math.nan

    @property
    def started(self) -> bool:
        return not math.isnan(self.enthalpy_J)


def start(seg: SegmentThermalParams, th: ThermalParams, reading_degC: float) -> MonitorState:
    """The monitor at rest at a reading (alloy and sensor in equilibrium)."""
    return MonitorState(thermal.enthalpy_J(seg, th, reading_degC), reading_degC, 0.0, reading_degC,
                        0.0, reading_degC)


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
                 duty_applied: float,
                 reading_degC: float, dt_s: float, seg: SegmentThermalParams, th: ThermalParams,
                 p: StiffnessFSMParams) -> tuple[MonitorState, str, str]:
    """One FSM period of the monitor.

    Args:
        m: the memory before the step.
        state_heating_limit_s: longest full-duty heating the FSM's current state allows.
        state_unheated_limit_s: longest stretch without heat the state allows (FLEXIBLE:
            the thermostat only stays off while the reading is above its setpoint, which an
            unheated alloy cannot keep up for long).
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
    new = MonitorState(enthalpy, sensor, full, off_min, unheated, reading_degC)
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
    if unheated > state_unheated_limit_s:
        return new, "SENSOR_IMPLAUSIBLE", (
            f"reading {reading_degC:.1f} degC held above the thermostat setpoint with the heater "
            f"off for {unheated:.1f} s (limit {state_unheated_limit_s:.1f} s): the alloy must cool")
    return new, "", ""
