"""Thermal model of the variable-stiffness bridge: heaters, Field's metal and NTC thermistors.

Model choice: a latent-heat (enthalpy) model, calibrated. Each segment is two nodes:

- the heated node (alloy, silicone, shell and coil lumped together), whose state is its
  enthalpy e [J] measured from solid alloy at the melting point T_m::

      de/dt = P d - G (T_a(e) - T_amb),        P = V^2 / R   (4 x 1.7 ohm in series)

      T_a(e) = T_m + e / C          for e < 0         (solid)
             = T_m                  for 0 <= e <= L   (melting: the plateau)
             = T_m + (e - L) / C    for e > L         (liquid)

  and liquid fraction phi = clip(e / L, 0, 1);
- the NTC thermistor of the terminal module, a lagging node dT_s/dt = (T_a - T_s) / tau_s.

Why latent heat and not a calibrated first-order model: the plant needs the phase as a
physical quantity (how much alloy is liquid), not as a label on a temperature, and the melt
plateau is what the alloy does: the heater must pay the latent heat at T_m before the alloy
warms further. The authors' first-order fit of their in-robot measurements (toward 75 degC with tau 31 s
after a 6.5 s dead time) also misses a target: it gives about 23 s from 53 degC where the robot
takes 13-18 s, because that curve is slowest just below the threshold. The targets want a
heater whose full-power equilibrium is far above the thresholds (about 170 and 225 degC here,
which is why the firmware needs a thermostat and why overheating to 80 degC happens), losses
that are small beside it (cooling from 63 to 53 degC takes three to four times longer than heating
through the same span), and a plateau that lasts about 6 s while heating at 5 W net but
14-24 s while the 1.4-1.9 W of losses take it back. C, L and G are effective values fitted to
the in-robot durations (docs/thermal_calibration.md), not material data.

The phase the plant uses is hysteretic in phi: a segment turns flexible when phi rises to
``flexible_liquid_fraction`` and rigid again when it falls to ``rigid_liquid_fraction``.

Between the kinks of T_a(e) the model is linear with constant input, so every piece has a
closed form. ``transition_duration_s`` chains those pieces exactly (no numerical integration),
which is what the Drake system's simulated durations are checked against.

Segments are numbered 1 and 2 as in the paper in the public helpers; arrays use index 0, 1.
"""

from __future__ import annotations

import dataclasses as dc
import math
from collections.abc import Callable

from scipy.optimize import brentq

from twosr_drake.params import Params, SegmentThermalParams, ThermalParams

SOLID, MUSHY, LIQUID = "solid", "melting", "liquid"


def _is_expression(x) -> bool:
    """Whether x is a Drake symbolic Expression (floats and AutoDiffXd compare by value)."""
    return type(x).__name__ == "Expression"


def _clip(x, low: float, high: float):
    """min(max(x, low), high) for a float, an AutoDiffXd or an Expression."""
    if _is_expression(x):
        from pydrake.symbolic import max as sym_max
        from pydrake.symbolic import min as sym_min

        return sym_min(sym_max(x, low), high)
    return min(max(x, low), high)


def heater_power_W(thermal: ThermalParams, duty: float) -> float:
    """Heat the segment's coil delivers at a PWM duty (clipped to 0..1)."""
    duty = duty if hasattr(duty, "derivatives") or _is_expression(duty) else float(duty)
    return _clip(duty, 0.0, 1.0) * thermal.heater_power_W


def alloy_temperature_degC(
    seg: SegmentThermalParams, thermal: ThermalParams, enthalpy_J: float
) -> float:
    """Temperature of the heated node for an enthalpy (flat at the melting point while melting).

    Also for AutoDiffXd and Expression enthalpies (the bridge's scalar conversion).
    """
    t_m = thermal.melting_point_degC
    solid = t_m + enthalpy_J / seg.heat_capacity_J_per_K
    liquid = t_m + (enthalpy_J - seg.latent_heat_J) / seg.heat_capacity_J_per_K
    if _is_expression(enthalpy_J):
        from pydrake.symbolic import if_then_else

        return if_then_else(
            enthalpy_J < 0.0,
            solid,
            if_then_else(enthalpy_J > seg.latent_heat_J, liquid, t_m + 0.0 * enthalpy_J),
        )
    if enthalpy_J < 0.0:
        return solid
    if enthalpy_J > seg.latent_heat_J:
        return liquid
    return t_m + 0.0 * enthalpy_J  # keeps an AutoDiffXd an AutoDiffXd (with zero gradient)


def liquid_fraction(seg: SegmentThermalParams, enthalpy_J: float) -> float:
    """Fraction of the segment's alloy that is liquid, 0..1."""
    return _clip(enthalpy_J / seg.latent_heat_J, 0.0, 1.0)


def enthalpy_J(
    seg: SegmentThermalParams,
    thermal: ThermalParams,
    temperature_degC: float,
    *,
    liquid_fraction_at_melting_point: float = 0.0,
) -> float:
    """Enthalpy of the heated node at a temperature: solid below T_m, liquid above.

    Args:
        seg: the segment.
        thermal: the bridge parameters.
        temperature_degC: node temperature.
        liquid_fraction_at_melting_point: the phase when the temperature is exactly T_m,
            where the temperature alone does not fix it.
    """
    excess = temperature_degC - thermal.melting_point_degC
    if excess < 0.0:
        return excess * seg.heat_capacity_J_per_K
    if excess > 0.0:
        return seg.latent_heat_J + excess * seg.heat_capacity_J_per_K
    return liquid_fraction_at_melting_point * seg.latent_heat_J


def time_derivatives(
    seg: SegmentThermalParams,
    thermal: ThermalParams,
    enthalpy: float,
    sensor_degC: float,
    duty: float,
) -> tuple[float, float]:
    """(de/dt [W], dT_s/dt [K/s]) of one segment."""
    t_alloy = alloy_temperature_degC(seg, thermal, enthalpy)
    de = heater_power_W(thermal, duty) - seg.loss_conductance_W_per_K * (
        t_alloy - thermal.ambient_degC
    )
    return de, (t_alloy - sensor_degC) / seg.sensor_time_constant_s


def flexible_enthalpy_J(seg: SegmentThermalParams, thermal: ThermalParams) -> float:
    """Enthalpy at which a melting segment turns flexible."""
    return thermal.flexible_liquid_fraction * seg.latent_heat_J


def rigid_enthalpy_J(seg: SegmentThermalParams, thermal: ThermalParams) -> float:
    """Enthalpy at which a solidifying segment turns rigid."""
    return thermal.rigid_liquid_fraction * seg.latent_heat_J


@dc.dataclass(frozen=True)
class _Piece:
    """One stretch of constant-duty evolution within a single phase region, in closed form."""

    duration_s: float
    enthalpy: Callable[[float], float]
    sensor: Callable[[float], float]
    sensor_extremum_s: float | None
    next_region: str | None


def _region_of(seg: SegmentThermalParams, enthalpy: float) -> str:
    if enthalpy < 0.0:
        return SOLID
    if enthalpy > seg.latent_heat_J:
        return LIQUID
    return MUSHY


def _piece(
    seg: SegmentThermalParams,
    thermal: ThermalParams,
    region: str,
    e0: float,
    s0: float,
    duty: float,
) -> _Piece:
    """Closed-form evolution from (e0, s0) until the region is left (or forever)."""
    t_m = thermal.melting_point_degC
    power = heater_power_W(thermal, duty)
    g = seg.loss_conductance_W_per_K
    tau_s = seg.sensor_time_constant_s
    if region == MUSHY:
        net = power - g * (t_m - thermal.ambient_degC)
        if net > 0.0:
            duration, nxt = (seg.latent_heat_J - e0) / net, LIQUID
        elif net < 0.0:
            duration, nxt = e0 / -net, SOLID
        else:
            duration, nxt = math.inf, None
        return _Piece(
            duration,
            lambda t: e0 + net * t,
            lambda t: t_m + (s0 - t_m) * math.exp(-t / tau_s),
            None,
            nxt,
        )

    # Solid or liquid: T_a relaxes to t_inf with tau = C / G, and the sensor follows it
    # as a sum of two exponentials, c0 + c1 exp(-t/tau) + c2 exp(-t/tau_s).
    tau = seg.time_constant_s
    t_inf = thermal.ambient_degC + power / g
    a0 = alloy_temperature_degC(seg, thermal, e0) - t_inf
    c1 = a0 * tau / (tau - tau_s)
    c2 = s0 - t_inf - c1
    offset = 0.0 if region == SOLID else seg.latent_heat_J
    if (region == SOLID and t_inf > t_m) or (region == LIQUID and t_inf < t_m):
        # T_a(t) = t_inf + a0 exp(-t / tau) reaches t_m.
        duration, nxt = tau * math.log(a0 / (t_m - t_inf)), MUSHY
    else:
        duration, nxt = math.inf, None
    # The sensor has at most one extremum, where c1/tau e^(-t/tau) = -c2/tau_s e^(-t/tau_s).
    extremum = None
    if c1 != 0.0 and c2 != 0.0:
        ratio = -c2 * tau / (c1 * tau_s)
        if ratio > 1.0:
            extremum = math.log(ratio) / (1.0 / tau_s - 1.0 / tau)
    return _Piece(
        max(duration, 0.0),
        lambda t: offset + seg.heat_capacity_J_per_K * (t_inf + a0 * math.exp(-t / tau) - t_m),
        lambda t: t_inf + c1 * math.exp(-t / tau) + c2 * math.exp(-t / tau_s),
        extremum,
        nxt,
    )


CROSSING_SEARCH_HORIZON_S = 3600.0
"""A threshold not reached within an hour of constant duty counts as never reached."""

CROSSING_TIME_TOLERANCE_S = 1e-9
"""Root-finding tolerance of a crossing time: far below the FSM period and witness accuracy."""

START_TEMPERATURE_TOLERANCE_DEGC = 1e-6
"""Root-finding tolerance (and margin below the melt threshold) of a start temperature."""


def sensor_crossing_s(
    seg: SegmentThermalParams,
    thermal: ThermalParams,
    enthalpy0: float,
    sensor0_degC: float,
    duty: float,
    threshold_degC: float,
    *,
    rising: bool,
    horizon_s: float = CROSSING_SEARCH_HORIZON_S,
) -> float:
    """First time the thermistor reaches a threshold at constant duty (math.inf if never).

    Exact: chains the closed-form pieces of the solid, melting and liquid regions and finds
    the crossing in each by bracketing between the sensor's (at most one) extremum.

    Args:
        seg: the segment.
        thermal: the bridge parameters.
        enthalpy0: initial enthalpy of the heated node (see ``enthalpy_J``).
        sensor0_degC: initial thermistor temperature.
        duty: constant heater duty.
        threshold_degC: the sensor threshold.
        rising: look for T_s >= threshold (True) or T_s <= threshold (False).
        horizon_s: give up (return math.inf) after this long.
    """
    sign = 1.0 if rising else -1.0

    def reached(value: float) -> bool:
        return sign * (value - threshold_degC) >= 0.0

    if reached(sensor0_degC):
        return 0.0
    region, e0, s0, t0 = _region_of(seg, enthalpy0), enthalpy0, sensor0_degC, 0.0
    while t0 < horizon_s:
        piece = _piece(seg, thermal, region, e0, s0, duty)
        end = min(piece.duration_s, horizon_s - t0)
        knots = (
            [0.0]
            + (
                [piece.sensor_extremum_s]
                if piece.sensor_extremum_s is not None and piece.sensor_extremum_s < end
                else []
            )
            + [end]
        )
        for a, b in zip(knots, knots[1:]):
            if reached(piece.sensor(b)):
                return t0 + brentq(
                    lambda t, piece=piece: piece.sensor(t) - threshold_degC,
                    a,
                    b,
                    xtol=CROSSING_TIME_TOLERANCE_S,
                )
        if piece.next_region is None:
            return math.inf
        s0, t0 = piece.sensor(end), t0 + end
        # Start the next region exactly on its boundary: round-off in the closed form could
        # otherwise put the enthalpy back in the old region.
        e0 = {
            MUSHY: 0.0 if region == SOLID else seg.latent_heat_J,
            SOLID: 0.0,
            LIQUID: seg.latent_heat_J,
        }[piece.next_region]
        region = piece.next_region
    return math.inf


def _segment(params: Params, segment: int) -> SegmentThermalParams:
    if segment not in (1, 2):
        raise ValueError(f"segment must be 1 or 2 (paper numbering), got {segment!r}")
    return params.thermal.segments[segment - 1]


def transition_duration_s(
    segment: int, start_degC: float, to_flexible: bool, params: Params | None = None
) -> float:
    """Time the stiffness FSM takes for one transition, from the request to its state flip.

    The segment starts in equilibrium at ``start_degC`` (alloy and sensor alike, solid below
    the melting point, liquid above). Melting heats at the FSM's melt duty until the sensor
    reads the melt threshold; solidifying switches the heater off until the sensor reads the
    solidify threshold. Continuous time: the FSM, sampling every control period, flips up to
    two periods later (one to accept the request, one to see the threshold).

    Args:
        segment: 1 or 2.
        start_degC: initial temperature of the segment.
        to_flexible: True for rigid -> flexible, False for flexible -> rigid.
        params: the project parameters (defaults if None).

    Returns:
        The duration in s; 0 if the sensor already reads past the threshold, math.inf if the
        heater (or the ambient air) can never bring it there.
    """
    params = params if params is not None else Params()
    seg, thermal, fsm = _segment(params, segment), params.thermal, params.fsm
    e0 = enthalpy_J(seg, thermal, start_degC)
    if to_flexible:
        return sensor_crossing_s(
            seg, thermal, e0, start_degC, fsm.melt_duty, fsm.melt_threshold_degC, rising=True
        )
    return sensor_crossing_s(
        seg, thermal, e0, start_degC, 0.0, fsm.solidify_threshold_degC, rising=False
    )


@dc.dataclass(frozen=True)
class CalibrationTarget:
    """A transition duration the authors measured in the robot.

    Args:
        label: what was observed.
        segment: 1 or 2.
        start_degC: start temperature of the transition.
        to_flexible: direction of the transition.
        target_min_s: shortest observed duration.
        target_max_s: longest observed duration (equal to the minimum for a single average).
    """

    label: str
    segment: int
    start_degC: float
    to_flexible: bool
    target_min_s: float
    target_max_s: float


def _calibration_targets() -> list[CalibrationTarget]:
    # In-robot durations (firmware temperature, 62/53 thresholds), as the authors measured them.
    # "From 30-37 degC" is checked at both ends and the middle.
    rows = []
    for segment in (1, 2):
        rows += [
            CalibrationTarget(
                "rigid->flexible from room temperature", segment, 20.0, True, 45.0, 63.0
            ),
            CalibrationTarget("rigid->flexible from 30-37 degC", segment, 30.0, True, 33.0, 40.0),
            CalibrationTarget("rigid->flexible from 30-37 degC", segment, 33.5, True, 33.0, 40.0),
            CalibrationTarget("rigid->flexible from 30-37 degC", segment, 37.0, True, 33.0, 40.0),
            CalibrationTarget("rigid->flexible from ~53 degC", segment, 53.0, True, 13.0, 18.0),
        ]
    rows += [
        CalibrationTarget("flexible->rigid from ~63 degC", 1, 63.0, False, 45.0, 58.0),
        CalibrationTarget("flexible->rigid from ~63 degC", 2, 63.0, False, 69.0, 79.0),
    ]
    return rows


CALIBRATION_TARGETS: list[CalibrationTarget] = _calibration_targets()

# Paper section 2, bench averages of the modular bridge (start conditions not stated).
PAPER_BENCH_RIGID_TO_FLEXIBLE_S = 35.9
PAPER_BENCH_FLEXIBLE_TO_RIGID_S = 47.1


@dc.dataclass(frozen=True)
class CalibrationRow:
    """A calibration target next to what the model gives.

    Args:
        target: the observation.
        model_s: ``transition_duration_s`` for it.
    """

    target: CalibrationTarget
    model_s: float

    @property
    def inside(self) -> bool:
        return self.target.target_min_s <= self.model_s <= self.target.target_max_s


def calibration_table(params: Params | None = None) -> list[CalibrationRow]:
    """The model's transition durations beside every calibration target."""
    params = params if params is not None else Params()
    return [
        CalibrationRow(t, transition_duration_s(t.segment, t.start_degC, t.to_flexible, params))
        for t in CALIBRATION_TARGETS
    ]


def start_temperature_for_duration_degC(
    segment: int, duration_s: float, params: Params | None = None
) -> float:
    """Start temperature from which melting takes ``duration_s`` (to read a bench average)."""
    params = params if params is not None else Params()
    low, high = params.thermal.ambient_degC, params.fsm.melt_threshold_degC
    f = lambda t0: transition_duration_s(segment, t0, True, params) - duration_s  # noqa: E731
    high -= START_TEMPERATURE_TOLERANCE_DEGC
    if f(low) < 0.0 or f(high) > 0.0:
        return math.nan
    return brentq(f, low, high, xtol=START_TEMPERATURE_TOLERANCE_DEGC)
