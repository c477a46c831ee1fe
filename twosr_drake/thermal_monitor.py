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
temperature an unheated alloy cannot hold: SENSOR_IMPLAUSIBLE.

The monitor accepts every robot within the model's error: each thermal parameter off by up
to ``model_error_fraction`` either way and the air by ``ambient_error_K`` (``RobotBounds``);
every bound below is taken over all of them, from the model's parameters, the sensor's
resolution ``sensor_resolution_K`` and ``telemetry_jitter_s``, not from picked margins.

A reading that jumps is the sensor: a thermistor lags the alloy, so it never moves faster
than the alloy can (full power into the smallest capacity, or cooling from the maximum
temperature), over the time since it last changed plus the telemetry's jitter.

A reading that stands still says more than its level. A reading that stays within
``still_band_K`` for ``still_window_s`` has the alloy under it at that reading, and away
from the melting plateau the alloy can only stay there if the heat applied balances its
losses, P d = G (T - T_amb): over the accepted robots an interval of duties, which holds
zero near ambient (a rest needs no heat), widened by what a still reading lets the alloy
move (``still_alloy_rate_K_per_s``). A mean duty outside it is a frozen sensor. The plateau
(the alloy at T_m, the latent heat taking up any imbalance) is possible only within the
lagging reading's reach of T_m and for no longer than any accepted robot's plateau lasts.

Where the passive check cannot tell (a sensor frozen at or near the thermostat's hold, or
sticking at its own reading during the hold: the duty looks like an honest hold's), an
active one does: a still reading of a FLEXIBLE segment is probed. The heater goes off and
the reading must leave the still band within ``probe_duration_s``, the time the slowest
accepted robot's reading takes to fall a band and a resolution step (allowing for a
reading at a turning point about to rise); a frozen one does not move: SENSOR_IMPLAUSIBLE.
An honest hold dips by under a kelvin and the thermostat takes it back.

The observer starts at the first valid reading, in equilibrium (alloy = sensor), since a
robot switched on has been sitting still.

``supervised_step`` is one FSM period of one segment with its monitor: what
``systems.stiffness_fsm`` runs for each segment, and ``twosr_drake.thermal_faults`` without Drake.
"""

from __future__ import annotations

import dataclasses as dc
import math

from scipy.optimize import brentq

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
        unchanged_s: how long the reading has equalled last_degC (a held telemetry sample).
        probe_s: how long the running probe has lasted (NaN while none runs).
        probe_start_degC: the reading when the probe started.
        probe_limit_s: how long the probe may take to show its response.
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
    unchanged_s: float = 0.0
    probe_s: float = math.nan
    probe_start_degC: float = math.nan
    probe_limit_s: float = 0.0

    @property
    def started(self) -> bool:
        return not math.isnan(self.enthalpy_J)

    @property
    def probing(self) -> bool:
        return not math.isnan(self.probe_s)


def start(seg: SegmentThermalParams, th: ThermalParams, reading_degC: float) -> MonitorState:
    """The monitor at rest at a reading (alloy and sensor in equilibrium)."""
    return MonitorState(
        enthalpy_J=thermal.enthalpy_J(seg, th, reading_degC),
        sensor_degC=reading_degC,
        off_min_degC=reading_degC,
        last_degC=reading_degC,
        still_min_degC=reading_degC,
        still_max_degC=reading_degC,
    )


def predict(
    seg: SegmentThermalParams,
    th: ThermalParams,
    enthalpy_J: float,
    sensor_degC: float,
    duty: float,
    dt_s: float,
    substep_s: float,
) -> tuple[float, float]:
    """The model's (enthalpy, sensor) after dt_s at constant duty (explicit Euler substeps)."""
    steps = max(1, math.ceil(dt_s / substep_s - 1e-9))
    h = dt_s / steps
    for _ in range(steps):
        de, ds = thermal.time_derivatives(seg, th, enthalpy_J, sensor_degC, duty)
        enthalpy_J, sensor_degC = enthalpy_J + h * de, sensor_degC + h * ds
    return enthalpy_J, sensor_degC


@dc.dataclass(frozen=True)
class RobotBounds:
    """The range of the robots the monitor must accept: the model with every thermal parameter
    off by up to ``model_error_fraction`` either way and the air off by ``ambient_error_K``.

    Fields:
        power_low_W, power_high_W: heater power at full duty (V^2 / R: the supply's error
            enters squared).
        capacity_low_J_per_K, capacity_high_J_per_K: heat capacity C of the heated node.
        conductance_low_W_per_K, conductance_high_W_per_K: losses G to the air.
        latent_heat_high_J: the most latent heat.
        sensor_lag_high_s: the slowest thermistor lag tau_s.
        ambient_low_degC, ambient_high_degC: the air.
    """

    power_low_W: float
    power_high_W: float
    capacity_low_J_per_K: float
    capacity_high_J_per_K: float
    conductance_low_W_per_K: float
    conductance_high_W_per_K: float
    latent_heat_high_J: float
    sensor_lag_high_s: float
    ambient_low_degC: float
    ambient_high_degC: float

    @classmethod
    def of(cls, seg: SegmentThermalParams, th: ThermalParams, p: StiffnessFSMParams) -> RobotBounds:
        low, high = 1.0 - p.model_error_fraction, 1.0 + p.model_error_fraction
        return cls(
            th.heater_power_W * low**2,
            th.heater_power_W * high**2,
            seg.heat_capacity_J_per_K * low,
            seg.heat_capacity_J_per_K * high,
            seg.loss_conductance_W_per_K * low,
            seg.loss_conductance_W_per_K * high,
            seg.latent_heat_J * high,
            seg.sensor_time_constant_s * high,
            th.ambient_degC - p.ambient_error_K,
            th.ambient_degC + p.ambient_error_K,
        )

    def holding_duty_range(
        self, alloy_low_degC: float, alloy_high_degC: float
    ) -> tuple[float, float]:
        """Lowest and highest duty that holds an alloy somewhere in [low, high] still on
        any of these robots (negative: it needs cooling, i.e. it warms unheated)."""

        def duty(excess_K: float, *, largest: bool) -> float:
            # G excess / P over the corners: the extreme is at the largest |G / P| on the
            # side of the excess's sign.
            big = excess_K >= 0.0 if largest else excess_K < 0.0
            g = self.conductance_high_W_per_K if big else self.conductance_low_W_per_K
            return g * excess_K / (self.power_low_W if big else self.power_high_W)

        return (
            duty(alloy_low_degC - self.ambient_high_degC, largest=False),
            duty(alloy_high_degC - self.ambient_low_degC, largest=True),
        )

    def longest_plateau_s(self, duty: float, melting_point_degC: float) -> float:
        """The longest the alloy can stay on its melting plateau at a duty: all of its
        latent heat at the smallest net heat flow any of these robots has there (math.inf
        if some robot balances its losses at the melting point with this duty)."""
        low = self.power_low_W * duty - self.conductance_high_W_per_K * (
            melting_point_degC - self.ambient_low_degC
        )
        high = self.power_high_W * duty - self.conductance_low_W_per_K * (
            melting_point_degC - self.ambient_high_degC
        )
        if low <= 0.0 <= high:
            return math.inf
        return self.latent_heat_high_J / min(abs(low), abs(high))

    def max_sensor_rate_K_per_s(self, max_temperature_degC: float) -> float:
        """The fastest a thermistor reading can move: it lags the alloy
        (dT_s/dt = (T_a - T_s)/tau_s), so it never moves faster than the alloy ever did,
        and the alloy moves at most at full power into the smallest capacity, or cooling
        from the FSM's maximum temperature into the coldest air."""
        heat_W = max(
            self.power_high_W,
            self.conductance_high_W_per_K * (max_temperature_degC - self.ambient_low_degC),
        )
        return heat_W / self.capacity_low_J_per_K


def still_alloy_rate_K_per_s(bounds: RobotBounds, p: StiffnessFSMParams, still_s: float) -> float:
    """How fast the alloy may move under a reading that stood within ``still_band_K`` for
    still_s: by the band over the stretch, or, at a turning point of the lagging reading
    (T_s'' = T_a' / tau_s), by T_a' = 8 tau_s band / still_s^2."""
    return max(
        p.still_band_K / still_s, 8.0 * bounds.sensor_lag_high_s * p.still_band_K / still_s**2
    )


def probe_duration_s(
    bounds: RobotBounds, p: StiffnessFSMParams, duty_step: float, alloy_rate_K_per_s: float
) -> float:
    """How long a probe (the heater off, from the still stretch's mean duty duty_step) takes
    until the reading of every accepted robot has moved out of the band
    ``still_band_K`` around its value at the start, by one resolution step (math.inf if
    switching off cannot beat the alloy's allowed drift).

    The slowest robot has the weakest heater and the largest capacity: its alloy cools at
    a = P_low duty_step / C_high - (the drift the still stretch allowed), and its slowest
    thermistor follows as T_s(t) - T_s(0) = g u(t) - a (t - tau_s u(t)), u = 1 - exp(-t/tau_s),
    where g >= 0 is the alloy's lead over the reading at the start (a reading at a
    turning point, about to rise). That curve peaks at a tau_s (x - ln(1 + x)), x = g /
    (a tau_s): a lead that would lift the reading out of the band upwards is a response
    too, so the worst lead is the one peaking exactly at the band, and the probe lasts
    until that reading has fallen a band and a resolution step below its start. The added
    losses over the probe (G times a fraction of a kelvin) are left out: they only help.
    """
    rate = bounds.power_low_W * duty_step / bounds.capacity_high_J_per_K - alloy_rate_K_per_s
    if rate <= 0.0:
        return math.inf
    lag, band = bounds.sensor_lag_high_s, p.still_band_K
    scale = rate * lag
    x = brentq(
        lambda y: y - math.log1p(y) - band / scale,
        0.0,
        band / scale + 2.0 * math.sqrt(band / scale),
        xtol=PROBE_TIME_TOLERANCE_S,
    )
    lead = x * scale

    def reading_change(t: float) -> float:
        u = -math.expm1(-t / lag)
        return lead * u - rate * (t - lag * u)

    needed = band + p.sensor_resolution_K
    # change <= lead - rate (t - lag): past twice that root the reading is surely out.
    return brentq(
        lambda t: reading_change(t) + needed,
        0.0,
        2.0 * ((lead + needed) / rate + lag),
        xtol=PROBE_TIME_TOLERANCE_S,
    )


PROBE_TIME_TOLERANCE_S = 1e-6
"""Root-finding tolerance of a probe's duration: far below the FSM period."""


def monitor_step(
    m: MonitorState,
    *,
    state_heating_limit_s: float,
    state_unheated_limit_s: float,
    held_liquid: bool = False,
    duty_applied: float,
    reading_degC: float,
    dt_s: float,
    seg: SegmentThermalParams,
    th: ThermalParams,
    p: StiffnessFSMParams,
) -> tuple[MonitorState, str, str]:
    """One FSM period of the monitor.

    Args:
        m: the memory before the step.
        state_heating_limit_s: longest full-duty heating the FSM's current state allows.
        state_unheated_limit_s: longest stretch without heat the state allows (FLEXIBLE:
            the thermostat only stays off while the reading is above its setpoint, which an
            unheated alloy cannot keep up for long).
        held_liquid: the FSM holds the segment melted (FLEXIBLE): its thermostat keeps the
            alloy above the melting point with power to spare, so a still reading there is no
            melting plateau, and a short probe (a duty step) must move the reading.
        duty_applied: the heater duty held over the period that just ended.
        reading_degC: the sensor now (a valid, finite reading: invalid ones are the FSM's
            own SENSOR_* faults and skip the monitor).
        dt_s: the period.
        seg, th: the segment's and the bridge's thermal parameters (the model).
        p: the FSM parameters (bounds and gains).

    Returns:
        (new memory, verdict, reason): verdict "" while plausible, else the FaultReason name
        "SENSOR_IMPLAUSIBLE", "HEATER_STUCK" or "HEATING_TOO_LONG"; reason says why. While
        ``new.probing`` the FSM holds the heater off instead of its thermostat (a probe).
    """
    if not m.started:
        return start(seg, th, reading_degC), "", ""
    bounds = RobotBounds.of(seg, th, p)
    enthalpy, sensor = predict(
        seg, th, m.enthalpy_J, m.sensor_degC, duty_applied, dt_s, p.observer_substep_s
    )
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
    unchanged = m.unchanged_s + dt_s if reading_degC == m.last_degC else 0.0
    probe = dict(probe_s=math.nan, probe_start_degC=math.nan, probe_limit_s=0.0)
    probe_failed = False
    if m.probing and held_liquid:
        moved = abs(reading_degC - m.probe_start_degC) > p.still_band_K
        if not moved:
            probe = dict(
                probe_s=m.probe_s + dt_s,
                probe_start_degC=m.probe_start_degC,
                probe_limit_s=m.probe_limit_s,
            )
            probe_failed = probe["probe_s"] >= m.probe_limit_s
    new = MonitorState(
        enthalpy,
        sensor,
        full,
        off_min,
        unheated,
        reading_degC,
        low,
        high,
        still_s,
        still_duty_s,
        unchanged,
        **probe,
    )
    # First: a reading that jumps is the sensor itself, whatever the heater does. A held
    # sample (telemetry late) lets the next one carry the motion of several periods, and a
    # report may have been taken up to telemetry_jitter_s off the period.
    span_s = m.unchanged_s + dt_s + p.telemetry_jitter_s
    max_step_K = (
        bounds.max_sensor_rate_K_per_s(p.max_temperature_degC) * span_s + p.sensor_resolution_K
    )
    if abs(reading_degC - m.last_degC) > max_step_K:
        return (
            new,
            "SENSOR_IMPLAUSIBLE",
            (
                f"reading jumped from {m.last_degC:.2f} to {reading_degC:.2f} degC in one step "
                f"(held {m.unchanged_s:.1f} s before); a thermistor lagging the alloy moves at most "
                f"{max_step_K:.2f} K in {span_s:.2f} s"
            ),
        )
    if abs(residual) > p.observer_residual_bound_K:
        predicted = reading_degC - residual
        # A stuck heater keeps raising the thermistor, gradually through its lag; a reading
        # that stands still or jumps by the bound within one period is the sensor itself.
        rising = 0.0 < reading_degC - m.last_degC < p.observer_residual_bound_K
        if (
            residual > 0.0
            and duty_applied == 0.0
            and rising
            and reading_degC - off_min > p.stuck_rise_K
        ):
            return (
                new,
                "HEATER_STUCK",
                (
                    f"reading rose {reading_degC - off_min:.1f} K to {reading_degC:.1f} degC with the "
                    f"heater off; the model predicts {predicted:.1f} degC"
                ),
            )
        return (
            new,
            "SENSOR_IMPLAUSIBLE",
            (
                f"reading {reading_degC:.1f} degC, the thermal model predicts {predicted:.1f} degC "
                f"from the heat applied (bound {p.observer_residual_bound_K} K)"
            ),
        )
    if full > state_heating_limit_s:
        return (
            new,
            "HEATING_TOO_LONG",
            (
                f"heated at full duty for {full:.1f} s, the limit in this state is "
                f"{state_heating_limit_s:.1f} s"
            ),
        )
    if probe_failed:
        return (
            new,
            "SENSOR_IMPLAUSIBLE",
            (
                f"reading stayed at {reading_degC:.2f} degC through a {new.probe_s:.1f} s probe with the "
                f"heater off; every robot within the model's error moves its thermistor by more than "
                f"{p.still_band_K} K in {m.probe_limit_s:.1f} s: the sensor is frozen"
            ),
        )
    if still_s >= p.still_window_s and not new.probing:
        mean_duty = still_duty_s / still_s
        reason = still_reading_implausible(
            seg, th, p, low, high, mean_duty, still_s, plateau_possible=not held_liquid
        )
        if reason:
            return new, "SENSOR_IMPLAUSIBLE", reason
        if held_liquid:
            new = _start_probe(new, bounds, p, reading_degC, mean_duty, still_s)
    if unheated > state_unheated_limit_s:
        return (
            new,
            "SENSOR_IMPLAUSIBLE",
            (
                f"reading {reading_degC:.1f} degC held above the thermostat setpoint with the heater "
                f"off for {unheated:.1f} s (limit {state_unheated_limit_s:.1f} s): the alloy must cool"
            ),
        )
    return new, "", ""


def _start_probe(
    m: MonitorState,
    bounds: RobotBounds,
    p: StiffnessFSMParams,
    reading_degC: float,
    mean_duty: float,
    still_s: float,
) -> MonitorState:
    """Start a probe on a still reading of a segment held liquid (unchanged if none can
    show a response yet).

    A still reading with a plausible duty is an honest hold or a sensor frozen near it, and
    the two differ only in what a change of heat does: the probe switches the heater off and
    the reading must leave the still band around its start within ``probe_duration_s``.
    Off, not up: a frozen sensor gets no extra heat towards the alloy limit, the alloy of an
    honest hold cools by under a kelvin (onto the melting plateau at worst, far from rigid),
    and the legacy firmware, which runs its own thermostat whenever it is told to heat,
    obeys "off".
    """
    limit = probe_duration_s(bounds, p, mean_duty, still_alloy_rate_K_per_s(bounds, p, still_s))
    # The drift a still stretch allows shrinks as it grows, and the probe with it: probing
    # once the probe is no longer than the stretch it tests keeps an honest hold's dip
    # short (a stretch of 3 s would need up to 9 s off; one of 5 s, 4-5 s).
    if limit > still_s:
        return m
    return dc.replace(m, probe_s=0.0, probe_start_degC=reading_degC, probe_limit_s=limit)


def _on_plateau(
    bounds: RobotBounds,
    p: StiffnessFSMParams,
    melting_point_degC: float,
    reading_degC: float,
    mean_duty: float,
    still_s: float,
) -> bool:
    """Whether a reading that stood still for still_s can be the alloy's melting plateau.

    On the plateau the alloy sits at T_m and the lagging reading closes in on it: from x
    away it moves x (1 - exp(-s / tau_s)) in s, so a reading that moved at most the band
    is within band / (1 - exp(-s / tau_s)) of T_m (and one resolution step). And the
    plateau ends once the net heat flow has paid (or taken back) all the latent heat.
    """
    reach_K = (
        p.still_band_K / -math.expm1(-still_s / bounds.sensor_lag_high_s) + p.sensor_resolution_K
    )
    return abs(
        reading_degC - melting_point_degC
    ) <= reach_K and still_s <= bounds.longest_plateau_s(mean_duty, melting_point_degC)


def still_reading_implausible(
    seg: SegmentThermalParams,
    th: ThermalParams,
    p: StiffnessFSMParams,
    low_degC: float,
    high_degC: float,
    mean_duty: float,
    still_s: float,
    *,
    plateau_possible: bool = True,
) -> str:
    """Why a reading that stood within [low, high] for still_s at a mean applied duty is
    impossible ("" if it is not): see the module docstring.

    The alloy under a still reading holds its temperature only at the holding duty
    d_hold = G (T - T_amb) / P; over every robot ``RobotBounds`` accepts (G, P and the air
    off the model, T anywhere in the band widened by a resolution step) that is an interval,
    which contains zero near ambient. Widened by the duty that moves the alloy as far as a
    still reading allows (``still_alloy_rate_K_per_s``) into the largest capacity with the
    weakest heater.
    """
    middle = 0.5 * (low_degC + high_degC)
    bounds = RobotBounds.of(seg, th, p)
    if plateau_possible and _on_plateau(
        bounds, p, th.melting_point_degC, middle, mean_duty, still_s
    ):
        return ""
    lowest, highest = bounds.holding_duty_range(
        low_degC - p.sensor_resolution_K, high_degC + p.sensor_resolution_K
    )
    slack = (
        bounds.capacity_high_J_per_K
        * still_alloy_rate_K_per_s(bounds, p, still_s)
        / bounds.power_low_W
    )
    if lowest - slack <= mean_duty <= highest + slack:
        return ""
    return (
        f"reading stood still at {middle:.2f} degC for {still_s:.1f} s with mean duty "
        f"{mean_duty:.2f}; the alloy holds there only with duty {lowest - slack:.2f} to "
        f"{highest + slack:.2f}: the sensor is frozen"
    )


def supervised_step(
    segment: SegmentFsm,
    monitor: MonitorState,
    request_value: float,
    reading_degC: float,
    now_s: float,
    duty_applied: float,
    seg: SegmentThermalParams,
    th: ThermalParams,
    p: StiffnessFSMParams,
    *,
    dt_s: float | None = None,
) -> tuple[SegmentFsm, MonitorState, float, str, str]:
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
        dt_s: how long duty_applied was held, if not the control period (the wall time
            between the readings of a host that fell behind real time).

    Returns:
        (segment, monitor, duty, verdict, reason): the memories after the step, the duty to
        hold until the next one, and the monitor's verdict and reason when it latched FAULT
        in this step ("" otherwise).
    """
    new = stiffness.step_from_port(segment, request_value, reading_degC, now_s, p)
    verdict = reason = ""
    if stiffness.sensor_fault(reading_degC, p) == FaultReason.NONE:
        if segment.state == FsmState.FAULT and new.state != FsmState.FAULT:
            monitor = MonitorState()  # a reset: the monitor starts again
        monitor, verdict, reason = monitor_step(
            monitor,
            state_heating_limit_s=_heating_limit_s(segment.state, p),
            state_unheated_limit_s=_unheated_limit_s(segment.state, p),
            held_liquid=segment.state == FsmState.FLEXIBLE,
            duty_applied=duty_applied,
            reading_degC=reading_degC,
            dt_s=p.control_period_s if dt_s is None else dt_s,
            seg=seg,
            th=th,
            p=p,
        )
        if verdict and segment.state != FsmState.FAULT and new.state != FsmState.FAULT:
            new = SegmentFsm(FsmState.FAULT, FaultReason[verdict], now_s)
        else:
            verdict = reason = ""
        if new.state != segment.state:
            # The heating limits are per state: MELTING's full duty does not count in FLEXIBLE.
            monitor = dc.replace(monitor, full_heating_s=0.0)
    if monitor.probing and new.state != FsmState.FLEXIBLE:
        # A probe belongs to the hold: a solidify request or a fault ends it at once.
        monitor = dc.replace(
            monitor, probe_s=math.nan, probe_start_degC=math.nan, probe_limit_s=0.0
        )
    # The duty follows the state after the step: a fault turns the heater off at once.
    duty = 0.0 if monitor.probing else stiffness.heater_duty(new.state, reading_degC, p)
    return new, monitor, duty, verdict, reason


def _heating_limit_s(state: FsmState, p: StiffnessFSMParams) -> float:
    return {
        FsmState.MELTING: p.melt_max_heating_s,
        FsmState.FLEXIBLE: p.flexible_max_full_heating_s,
    }.get(state, 0.0)


def _unheated_limit_s(state: FsmState, p: StiffnessFSMParams) -> float:
    return p.flexible_max_unheated_s if state == FsmState.FLEXIBLE else math.inf
