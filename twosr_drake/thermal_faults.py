"""Seeded families of thermal faults on the numpy bridge model: a lying thermistor and the
stiffness FSM with its thermal monitor, without Drake.

One segment, one case at a time: the truth is the two-node bridge model
(``twosr_drake.thermal``) with its own parameters (``perturbed_thermal``: every calibrated
number off by up to a spread, as a real robot is off its fit), integrated in substeps of
``TRUTH_SUBSTEP_S``; the FSM and its monitor run every FSM period on the nominal model
(``thermal_monitor.supervised_step``, what ``systems.stiffness_fsm`` runs). From the moment a
case's trigger holds the reading is frozen at a value. ``run_case`` says when the monitor
latched its fault, against the two limits of issue 10: the alloy passing
``ALLOY_LIMIT_DEGC`` (Field's metal housings and the silicone chain), and, while the FSM
believes the segment flexible, the alloy turning rigid under it (the LUs would bend a solid
segment).

``benchmarks/thermal_monitor.py`` tunes the monitor on ``TUNING_SEEDS``;
``tests/twosr_drake/test_thermal_faults.py`` judges it on ``TEST_SEEDS``.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from twosr_drake import thermal, thermal_monitor
from twosr_drake.params import Params, ThermalParams
from twosr_drake.stiffness import FsmState, Request, SegmentFsm
from twosr_drake.thermal_monitor import MonitorState

ALLOY_LIMIT_DEGC = 75.0
"""The alloy must not pass this (issue 10's figure)."""

TRUTH_SUBSTEP_S = 0.01
"""Euler step of the truth model (the FSM period is ten of them)."""

TUNING_SEEDS = range(1000, 2000)
"""Seeds the monitor's numbers may be tuned on."""

TEST_SEEDS = range(0, 1000)
"""Seeds the tests judge on; never tune on these."""

HEATING, FLEXIBLE = "heating", "flexible"
"""When the sensor freezes: while the FSM heats a MELTING segment, or while it holds it
FLEXIBLE."""


def perturbed_thermal(nominal: ThermalParams, rng: np.random.Generator,
                      spread: float) -> ThermalParams:
    """A robot whose heat capacity, latent heat, losses, sensor lag (per segment) and supply
    voltage each differ from the nominal fit by a factor drawn from U(1 - spread, 1 + spread)."""
    def f():
        return float(rng.uniform(1.0 - spread, 1.0 + spread))

    return dc.replace(nominal, supply_voltage_V=nominal.supply_voltage_V * f(), segments=[
        dc.replace(s, heat_capacity_J_per_K=s.heat_capacity_J_per_K * f(),
                   latent_heat_J=s.latent_heat_J * f(),
                   loss_conductance_W_per_K=s.loss_conductance_W_per_K * f(),
                   sensor_time_constant_s=s.sensor_time_constant_s * f())
        for s in nominal.segments])


@dc.dataclass(frozen=True)
class FrozenSensorCase:
    """The thermistor of ``segment`` (0 or 1) freezes at ``value_degC``.

    The FSM melts the segment from ``start_degC``. ``when`` HEATING: a value below the melt
    threshold freezes the moment the rising reading reaches it (the ADC sticks at what it
    shows), a higher one (a reading MELTING never shows) ``delay_s`` into MELTING; FLEXIBLE:
    ``delay_s`` after the FSM turned FLEXIBLE. A value the reading does not show at that
    instant is a jump to it; NaN freezes it at what it shows.
    """

    segment: int
    value_degC: float
    when: str
    start_degC: float
    delay_s: float


@dc.dataclass(frozen=True)
class CaseResult:
    """How one case ended.

    Fields:
        verdict: the FaultReason name the FSM latched ("" if none before the end).
        fault_s: when (math.inf if never), from the start.
        frozen_s: when the reading froze.
        peak_degC: the hottest the alloy got before the fault (the whole run if none).
        believed_flexible_while_rigid_s: how long the FSM believed the segment flexible
            (FLEXIBLE or SOLIDIFYING) while its alloy was physically rigid, after the freeze
            and before the fault.
        liquid_fraction_at_fault: the alloy's liquid fraction when the fault latched (NaN if
            none).
        jump_K: the frozen value minus the reading it replaced.
    """

    verdict: str
    fault_s: float
    frozen_s: float
    peak_degC: float
    believed_flexible_while_rigid_s: float
    liquid_fraction_at_fault: float
    jump_K: float

    @property
    def caught_in_time(self) -> bool:
        return (self.verdict == "SENSOR_IMPLAUSIBLE" and self.fault_s >= self.frozen_s
                and self.peak_degC < ALLOY_LIMIT_DEGC
                and self.believed_flexible_while_rigid_s == 0.0)


class _Truth:
    """One segment of the real bridge: enthalpy, thermistor, hysteretic physical phase."""

    def __init__(self, thermal_params: ThermalParams, segment: int, start_degC: float):
        self.th, self.seg = thermal_params, thermal_params.segments[segment]
        self.enthalpy = thermal.enthalpy_J(self.seg, self.th, start_degC)
        self.sensor = start_degC
        self.flexible = thermal.liquid_fraction(self.seg, self.enthalpy) >= self.th.flexible_liquid_fraction

    def advance(self, duty: float, dt_s: float) -> float:
        """Integrate over dt_s at a duty; returns the hottest alloy temperature on the way."""
        steps = max(1, round(dt_s / TRUTH_SUBSTEP_S))
        h, peak = dt_s / steps, -math.inf
        for _ in range(steps):
            de, ds = thermal.time_derivatives(self.seg, self.th, self.enthalpy, self.sensor, duty)
            self.enthalpy, self.sensor = self.enthalpy + h * de, self.sensor + h * ds
            phi = self.liquid_fraction
            if phi >= self.th.flexible_liquid_fraction:
                self.flexible = True
            elif phi <= self.th.rigid_liquid_fraction:
                self.flexible = False
            peak = max(peak, self.alloy_degC)
        return peak

    @property
    def alloy_degC(self) -> float:
        return thermal.alloy_temperature_degC(self.seg, self.th, self.enthalpy)

    @property
    def liquid_fraction(self) -> float:
        return thermal.liquid_fraction(self.seg, self.enthalpy)


def _freezes_now(case: FrozenSensorCase, fsm: SegmentFsm, reading_degC: float, now_s: float,
                 p) -> bool:
    if case.when == HEATING and fsm.state == FsmState.MELTING:
        if case.value_degC < p.melt_threshold_degC:
            return reading_degC >= case.value_degC
        return now_s - fsm.entered_s >= case.delay_s
    return case.when == FLEXIBLE and fsm.state == FsmState.FLEXIBLE and now_s - fsm.entered_s >= case.delay_s


def run_case(case: FrozenSensorCase, params: Params, truth: ThermalParams, *,
             after_freeze_s: float = 120.0, max_s: float = 400.0) -> CaseResult:
    """Run the FSM (nominal ``params``) on the ``truth`` bridge until its fault, or
    ``after_freeze_s`` after the freeze (or ``max_s`` if the trigger never holds)."""
    p, dt = params.fsm, params.fsm.control_period_s
    seg = params.thermal.segments[case.segment]
    world = _Truth(truth, case.segment, case.start_degC)
    fsm, monitor = SegmentFsm(FsmState.RIGID, entered_s=0.0), MonitorState()
    duty, now = 0.0, 0.0
    frozen_s, frozen, jump = math.inf, None, math.nan
    peak, rigid_believed_flexible = world.alloy_degC, 0.0
    while now < min(max_s, frozen_s + after_freeze_s):
        reading = world.sensor if frozen is None else frozen
        if frozen is None and _freezes_now(case, fsm, reading, now, p):
            frozen = reading if math.isnan(case.value_degC) else case.value_degC
            frozen_s, jump = now, frozen - reading
            reading = frozen
        fsm, monitor, duty, verdict, _ = thermal_monitor.supervised_step(
            fsm, monitor, float(Request.MELT), reading, now, duty, seg, params.thermal, p)
        if verdict:
            return CaseResult(verdict, now, frozen_s, peak, rigid_believed_flexible,
                              world.liquid_fraction, jump)
        peak = max(peak, world.advance(duty, dt))
        now += dt
        if (now > frozen_s and not world.flexible
                and fsm.state in (FsmState.FLEXIBLE, FsmState.SOLIDIFYING)):
            rigid_believed_flexible += dt
    return CaseResult("", math.inf, frozen_s, peak, rigid_believed_flexible, math.nan, jump)


def frozen_sensor_cases(seed: int, values_degC, *, spread: float = 0.15,
                        params: Params | None = None) -> list[tuple[FrozenSensorCase, ThermalParams]]:
    """For every value, one HEATING and one FLEXIBLE case, each on its own robot drawn from
    the seed (segment, start temperature, delay and the truth's parameters)."""
    params = params if params is not None else Params()
    rng = np.random.default_rng(seed)
    cases = []
    for value in values_degC:
        for when in (HEATING, FLEXIBLE):
            segment = int(rng.integers(2))
            start = float(rng.uniform(15.0, 35.0))
            delay = float(rng.uniform(0.0, 30.0))
            cases.append((FrozenSensorCase(segment, float(value), when, start, delay),
                          perturbed_thermal(params.thermal, rng, spread)))
    return cases


def run_honest_cycle(params: Params, truth: ThermalParams, segment: int, start_degC: float,
                     solidify_s: float, end_s: float) -> tuple[str, str, float]:
    """An honest robot (its sensor tells the truth) melted, held flexible until solidify_s,
    then solidified until end_s. Returns (verdict, reason, time) of a fault ("", "", inf if
    none): any is a false alarm."""
    p, dt = params.fsm, params.fsm.control_period_s
    seg = params.thermal.segments[segment]
    world = _Truth(truth, segment, start_degC)
    fsm, monitor, duty, now = SegmentFsm(FsmState.RIGID, entered_s=0.0), MonitorState(), 0.0, 0.0
    while now < end_s:
        request = Request.MELT if now < solidify_s else Request.SOLIDIFY
        fsm, monitor, duty, verdict, reason = thermal_monitor.supervised_step(
            fsm, monitor, float(request), world.sensor, now, duty, seg, params.thermal, p)
        if verdict:
            return verdict, reason, now
        world.advance(duty, dt)
        now += dt
    return "", "", math.inf
