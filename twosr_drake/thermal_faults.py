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

import copy
import dataclasses as dc
import itertools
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

HEATING, FLEXIBLE, SOLIDIFYING = "heating", "flexible", "solidifying"
"""When the sensor freezes: while the FSM heats a MELTING segment, while it holds it
FLEXIBLE, or while it lets it cool SOLIDIFYING."""

AIR_RANGE_DEGC = (15.0, 30.0)
"""The lab air the cases' robots sit in (issue 17), the FSM's model keeping its own."""


def perturbed_thermal(
    nominal: ThermalParams, rng: np.random.Generator, spread: float
) -> ThermalParams:
    """A robot whose heat capacity, latent heat, losses, sensor lag (per segment) and supply
    voltage each differ from the nominal fit by a factor drawn from U(1 - spread, 1 + spread)."""

    def f():
        return float(rng.uniform(1.0 - spread, 1.0 + spread))

    return dc.replace(
        nominal,
        supply_voltage_V=nominal.supply_voltage_V * f(),
        segments=[
            dc.replace(
                s,
                heat_capacity_J_per_K=s.heat_capacity_J_per_K * f(),
                latent_heat_J=s.latent_heat_J * f(),
                loss_conductance_W_per_K=s.loss_conductance_W_per_K * f(),
                sensor_time_constant_s=s.sensor_time_constant_s * f(),
            )
            for s in nominal.segments
        ],
    )


def perturbed_robot(
    nominal: ThermalParams, rng: np.random.Generator, spread: float
) -> ThermalParams:
    """``perturbed_thermal`` in air drawn from ``AIR_RANGE_DEGC``."""
    truth = perturbed_thermal(nominal, rng, spread)
    return dc.replace(truth, ambient_degC=float(rng.uniform(*AIR_RANGE_DEGC)))


@dc.dataclass(frozen=True)
class FrozenSensorCase:
    """The thermistor of ``segment`` (0 or 1) freezes at ``value_degC``.

    The FSM melts the segment from ``start_degC`` (the robot at rest there). ``when``
    HEATING: a value below the melt threshold freezes the moment the rising reading reaches
    it (the ADC sticks at what it shows), a higher one (a reading MELTING never shows)
    ``delay_s`` into MELTING; FLEXIBLE: ``delay_s`` after the FSM turned FLEXIBLE;
    SOLIDIFYING: the host requests solidify ``hold_s`` after the FSM turned FLEXIBLE, and a
    value above the solidify threshold freezes the moment the falling reading reaches it
    (at once if it already reads below it: a jump), a lower one ``delay_s`` into
    SOLIDIFYING. A value the reading does not show at that instant is a jump to it; NaN
    freezes it at what it shows.
    """

    segment: int
    value_degC: float
    when: str
    start_degC: float
    delay_s: float
    hold_s: float = math.inf


@dc.dataclass(frozen=True)
class CaseResult:
    """How one case ended.

    Fields:
        verdict: the FaultReason name the FSM latched ("" if none before the end).
        fault_s: when (math.inf if never), from the start.
        frozen_s: when the reading froze.
        peak_degC: the hottest the alloy got before the fault (the whole run if none).
        believed_flexible_while_rigid_s: how long the FSM held the segment FLEXIBLE (the
            state whose wheels bend it) while its alloy was physically rigid, after the
            freeze and before the fault. SOLIDIFYING is a transition: the wheels stand still.
        liquid_fraction_at_fault: the alloy's liquid fraction when the fault latched (NaN if
            none).
        jump_K: the frozen value minus the reading it replaced.
        control_period_s: the FSM's period.
        frozen_degC: the value the reading froze at (NaN if it never froze).
        flexible_s: when the FSM first turned FLEXIBLE (math.inf if never): a SOLIDIFYING
            case's solidify request came ``hold_s`` later.
    """

    verdict: str
    fault_s: float
    frozen_s: float
    peak_degC: float
    believed_flexible_while_rigid_s: float
    liquid_fraction_at_fault: float
    jump_K: float
    control_period_s: float
    frozen_degC: float = math.nan
    flexible_s: float = math.inf

    @property
    def caught_in_time(self) -> bool:
        """Latched as SENSOR_IMPLAUSIBLE after the freeze, before the alloy passed the limit,
        and the FSM held a rigid alloy FLEXIBLE for at most ``RIGID_GRACE_PERIODS``."""
        grace_s = (RIGID_GRACE_PERIODS + 0.5) * self.control_period_s  # half: float sums
        return (
            self.verdict == "SENSOR_IMPLAUSIBLE"
            and self.fault_s >= self.frozen_s
            and self.peak_degC < ALLOY_LIMIT_DEGC
            and self.believed_flexible_while_rigid_s < grace_s
        )


RIGID_GRACE_PERIODS = 1
"""Control periods the FSM may hold a rigid alloy FLEXIBLE (issue 17): a reading that jumps
onto the melt threshold makes it FLEXIBLE in the period it arrives, before any check has
seen it move."""


class _Truth:
    """One segment of the real bridge: enthalpy, thermistor, hysteretic physical phase."""

    def __init__(self, thermal_params: ThermalParams, segment: int, start_degC: float):
        self.th, self.seg = thermal_params, thermal_params.segments[segment]
        self.enthalpy = thermal.enthalpy_J(self.seg, self.th, start_degC)
        self.sensor = start_degC
        self.flexible = (
            thermal.liquid_fraction(self.seg, self.enthalpy) >= self.th.flexible_liquid_fraction
        )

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


@dc.dataclass
class _Run:
    """One simulated segment and its FSM at an instant (copied to branch a freeze off an
    honest run)."""

    world: _Truth
    segment: int
    fsm: SegmentFsm
    monitor: MonitorState
    duty: float = 0.0
    now_s: float = 0.0
    flexible_at_s: float = math.inf
    peak_degC: float = -math.inf

    def copy(self) -> _Run:
        return dc.replace(self, world=copy.copy(self.world))

    def request(self, hold_s: float) -> Request:
        return Request.SOLIDIFY if self.now_s >= self.flexible_at_s + hold_s else Request.MELT

    def step(self, request: Request, reading_degC: float, params: Params) -> tuple[str, str]:
        """One FSM period: the FSM acts on the reading, then the truth runs at its duty."""
        p = params.fsm
        self.fsm, self.monitor, self.duty, verdict, reason = thermal_monitor.supervised_step(
            self.fsm,
            self.monitor,
            float(request),
            reading_degC,
            self.now_s,
            self.duty,
            params.thermal.segments[self.segment],
            params.thermal,
            p,
        )
        if self.fsm.state == FsmState.FLEXIBLE and math.isinf(self.flexible_at_s):
            self.flexible_at_s = self.fsm.entered_s
        if verdict:
            return verdict, reason
        self.peak_degC = max(self.peak_degC, self.world.advance(self.duty, p.control_period_s))
        self.now_s += p.control_period_s
        return "", ""


def _start(case: FrozenSensorCase, truth: ThermalParams) -> _Run:
    world = _Truth(truth, case.segment, case.start_degC)
    return _Run(
        world,
        case.segment,
        SegmentFsm(FsmState.RIGID, entered_s=0.0),
        MonitorState(),
        peak_degC=world.alloy_degC,
    )


def _freezes_now(
    case: FrozenSensorCase, fsm: SegmentFsm, reading_degC: float, now_s: float, p
) -> bool:
    since = now_s - fsm.entered_s
    if case.when == HEATING and fsm.state == FsmState.MELTING:
        if case.value_degC < p.melt_threshold_degC:
            return reading_degC >= case.value_degC
        return since >= case.delay_s
    if case.when == SOLIDIFYING and fsm.state == FsmState.SOLIDIFYING:
        if case.value_degC > p.solidify_threshold_degC:
            return reading_degC <= case.value_degC
        return since >= case.delay_s
    return case.when == FLEXIBLE and fsm.state == FsmState.FLEXIBLE and since >= case.delay_s


def _after_freeze(
    run: _Run, case: FrozenSensorCase, params: Params, after_freeze_s: float
) -> CaseResult:
    """Freeze the reading now and run on until the fault or after_freeze_s."""
    p, frozen_s = params.fsm, run.now_s
    reading = run.world.sensor
    frozen = reading if math.isnan(case.value_degC) else case.value_degC
    jump, rigid_flexible = frozen - reading, 0.0
    while run.now_s < frozen_s + after_freeze_s:
        verdict, _ = run.step(run.request(case.hold_s), frozen, params)
        if verdict:
            return CaseResult(
                verdict,
                run.now_s,
                frozen_s,
                run.peak_degC,
                rigid_flexible,
                run.world.liquid_fraction,
                jump,
                p.control_period_s,
                frozen,
                run.flexible_at_s,
            )
        if not run.world.flexible and run.fsm.state == FsmState.FLEXIBLE:
            rigid_flexible += p.control_period_s
    return CaseResult(
        "",
        math.inf,
        frozen_s,
        run.peak_degC,
        rigid_flexible,
        math.nan,
        jump,
        p.control_period_s,
        frozen,
        run.flexible_at_s,
    )


def run_case(
    case: FrozenSensorCase,
    params: Params,
    truth: ThermalParams,
    *,
    after_freeze_s: float = 120.0,
    max_s: float = 600.0,
) -> CaseResult:
    """Run the FSM (nominal ``params``) on the ``truth`` bridge until its fault, or
    ``after_freeze_s`` after the freeze (or ``max_s`` if the trigger never holds)."""
    return run_cases([case], params, truth, after_freeze_s=after_freeze_s, max_s=max_s)[0]


def run_cases(
    cases: list[FrozenSensorCase],
    params: Params,
    truth: ThermalParams,
    *,
    after_freeze_s: float = 120.0,
    max_s: float = 600.0,
) -> list[CaseResult]:
    """``run_case`` for cases that share one honest run (segment, start, delay, hold and
    robot alike, values differing): the run goes once, and each case branches off it at its
    freeze. Same results as one run per case, at the cost of the freezes only."""
    first = cases[0]
    shared = [(c.segment, c.when, c.start_degC, c.delay_s, c.hold_s) for c in cases]
    if len(set(shared)) != 1:
        raise ValueError("run_cases: cases: must differ in value_degC only")
    p = params.fsm
    run = _start(first, truth)
    results: list[CaseResult | None] = [None] * len(cases)
    verdict, fault_s = "", math.inf
    while run.now_s < max_s and any(r is None for r in results):
        reading = run.world.sensor
        for k, case in enumerate(cases):
            if results[k] is None and _freezes_now(case, run.fsm, reading, run.now_s, p):
                results[k] = _after_freeze(run.copy(), case, params, after_freeze_s)
        verdict, _ = run.step(run.request(first.hold_s), reading, params)
        if verdict:  # an honest false alarm before the freeze: no case can start
            fault_s = run.now_s
            break
    # Cases whose trigger never held: frozen_s inf, with the honest run's fault if it had one.
    return [
        r
        if r is not None
        else CaseResult(
            verdict,
            fault_s,
            math.inf,
            run.peak_degC,
            0.0,
            math.nan,
            math.nan,
            p.control_period_s,
            flexible_s=run.flexible_at_s,
        )
        for r in results
    ]


def frozen_sensor_cases(
    seed: int, values_degC, *, spread: float = 0.15, params: Params | None = None
) -> list[tuple[FrozenSensorCase, ThermalParams]]:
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
            cases.append(
                (
                    FrozenSensorCase(segment, float(value), when, start, delay),
                    perturbed_thermal(params.thermal, rng, spread),
                )
            )
    return cases


def frozen_sensor_robots(
    seed: int, robots: int, *, spread: float = 0.15, params: Params | None = None
) -> list[tuple[FrozenSensorCase, ThermalParams]]:
    """Robots for a dense sweep of frozen values: per robot and per state (HEATING,
    FLEXIBLE, SOLIDIFYING) one case template (value NaN: set it with dc.replace) and the
    truth, in air from ``AIR_RANGE_DEGC``, every thermal parameter off by U(1 +- spread).
    Start at the air or up to 15 K above it, delay 0-30 s, hold 5-120 s."""
    params = params if params is not None else Params()
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(robots):
        truth = perturbed_robot(params.thermal, rng, spread)
        segment = int(rng.integers(2))
        start = truth.ambient_degC + float(rng.uniform(0.0, 15.0))
        for when in (HEATING, FLEXIBLE, SOLIDIFYING):
            delay, hold = float(rng.uniform(0.0, 30.0)), float(rng.uniform(5.0, 120.0))
            out.append(
                (
                    FrozenSensorCase(
                        segment,
                        math.nan,
                        when,
                        start,
                        delay,
                        hold if when == SOLIDIFYING else math.inf,
                    ),
                    truth,
                )
            )
    return out


def run_honest_cycle(
    params: Params,
    truth: ThermalParams,
    segment: int,
    start_degC: float,
    solidify_s: float,
    end_s: float,
) -> tuple[str, str, float]:
    """An honest robot (its sensor tells the truth) melted, held flexible until solidify_s,
    then solidified until end_s. Returns (verdict, reason, time) of a fault ("", "", inf if
    none): any is a false alarm."""
    case = FrozenSensorCase(segment, math.nan, FLEXIBLE, start_degC, math.inf)
    run = _start(case, truth)
    while run.now_s < end_s:
        request = Request.MELT if run.now_s < solidify_s else Request.SOLIDIFY
        verdict, reason = run.step(request, run.world.sensor, params)
        if verdict:
            return verdict, reason, run.now_s
    return "", "", math.inf


def slowest_robot(params: Params) -> Params:
    """The slowest robot to melt that the FSM's monitor accepts: every thermal parameter
    ``fsm.model_error_fraction`` off the model towards slow (weak supply, large capacity and
    latent heat, large losses, slow thermistor), in the coldest air it allows
    (``ambient_degC - fsm.ambient_error_K``)."""
    e, th = params.fsm.model_error_fraction, params.thermal
    truth = dc.replace(
        th,
        ambient_degC=th.ambient_degC - params.fsm.ambient_error_K,
        supply_voltage_V=th.supply_voltage_V * (1.0 - e),
        segments=[
            dc.replace(
                s,
                heat_capacity_J_per_K=s.heat_capacity_J_per_K * (1.0 + e),
                latent_heat_J=s.latent_heat_J * (1.0 + e),
                loss_conductance_W_per_K=s.loss_conductance_W_per_K * (1.0 + e),
                sensor_time_constant_s=s.sensor_time_constant_s * (1.0 + e),
            )
            for s in th.segments
        ],
    )
    return dc.replace(params, thermal=truth)


def slowest_melt_s(params: Params) -> float:
    """How long the slowest accepted robot (``slowest_robot``) heats at the melt duty from
    rest in its air until the FSM turns FLEXIBLE, over both segments."""
    slow = slowest_robot(params)
    return max(
        thermal.transition_duration_s(k, slow.thermal.ambient_degC, True, slow) for k in (1, 2)
    )


CORNER_FIELDS = (
    "supply_voltage_V",
    "heat_capacity_J_per_K",
    "latent_heat_J",
    "loss_conductance_W_per_K",
    "sensor_time_constant_s",
)
"""The thermal parameters a corner robot sets to an end of the model's error."""


def corner_robots(params: Params) -> list[ThermalParams]:
    """Every corner of the robots the monitor accepts: each of ``CORNER_FIELDS`` (both
    segments alike) ``fsm.model_error_fraction`` above or below the model, in air at both
    ends of ``AIR_RANGE_DEGC`` (64 robots)."""
    e, th = params.fsm.model_error_fraction, params.thermal
    robots = []
    for air in AIR_RANGE_DEGC:
        for signs in itertools.product((-1.0, 1.0), repeat=len(CORNER_FIELDS)):
            f = {name: 1.0 + sign * e for name, sign in zip(CORNER_FIELDS, signs)}
            robots.append(
                dc.replace(
                    th,
                    ambient_degC=air,
                    supply_voltage_V=th.supply_voltage_V * f["supply_voltage_V"],
                    segments=[
                        dc.replace(
                            s, **{name: getattr(s, name) * f[name] for name in CORNER_FIELDS[1:]}
                        )
                        for s in th.segments
                    ],
                )
            )
    return robots


@dc.dataclass(frozen=True)
class HonestEnvelope:
    """The worst of what the thermal monitor sees on honest runs: the figures its hand-set
    numbers must lie above (``StiffnessFSMParams``: observer_gate_K and
    observer_residual_bound_K, flexible_max_unheated_s, melt_max_heating_s).

    Fields:
        residual_K: the largest |reading - observer prediction| (before the correction).
        flexible_unheated_s: the longest stretch a FLEXIBLE segment's heater stayed off.
        melt_full_heating_s: the longest full-duty heating while MELTING.
        runs: how many runs it covers.
    """

    residual_K: float = 0.0
    flexible_unheated_s: float = 0.0
    melt_full_heating_s: float = 0.0
    runs: int = 0

    def worst(self, other: HonestEnvelope) -> HonestEnvelope:
        return HonestEnvelope(
            max(self.residual_K, other.residual_K),
            max(self.flexible_unheated_s, other.flexible_unheated_s),
            max(self.melt_full_heating_s, other.melt_full_heating_s),
            self.runs + other.runs,
        )


def unbounded_monitor(params: Params) -> Params:
    """``params`` with the monitor's hand-set numbers out of the way (infinite), so an honest
    run shows what they must allow: the observer always corrects (an open gate), no residual,
    unheated or heating limit latches. The passive and active checks stay as they are."""
    out = copy.deepcopy(params)
    for name in (
        "observer_residual_bound_K",
        "observer_gate_K",
        "flexible_max_unheated_s",
        "melt_max_heating_s",
        "melt_timeout_s",
    ):
        setattr(out.fsm, name, math.inf)
    return out


def honest_envelope(
    params: Params,
    truth: ThermalParams,
    segment: int,
    start_degC: float,
    solidify_s: float,
    end_s: float,
) -> tuple[HonestEnvelope, str]:
    """``run_honest_cycle`` measuring its ``HonestEnvelope``, the FSM run with
    ``unbounded_monitor(params)``. Returns the envelope and the verdict of any fault that
    latched anyway ("": none; else a false alarm of a check the envelope does not cover)."""
    free = unbounded_monitor(params)
    p, seg = free.fsm, free.thermal.segments[segment]
    run = _start(FrozenSensorCase(segment, math.nan, FLEXIBLE, start_degC, math.inf), truth)
    residual = unheated = full = 0.0
    while run.now_s < end_s:
        reading = run.world.sensor
        state = run.fsm.state
        if run.monitor.started:
            # The monitor's own prediction (thermal_monitor.monitor_step), before its correction.
            _, predicted = thermal_monitor.predict(
                seg,
                free.thermal,
                run.monitor.enthalpy_J,
                run.monitor.sensor_degC,
                run.duty,
                p.control_period_s,
                p.observer_substep_s,
            )
            residual = max(residual, abs(reading - predicted))
            # The stretches as the step's checks count them: the state's before the step.
            if state == FsmState.FLEXIBLE and run.duty == 0.0:
                unheated = max(unheated, run.monitor.unheated_s + p.control_period_s)
            if state == FsmState.MELTING and run.duty >= p.melt_duty:
                full = max(full, run.monitor.full_heating_s + p.control_period_s)
        verdict, _ = run.step(
            Request.MELT if run.now_s < solidify_s else Request.SOLIDIFY, reading, free
        )
        if verdict:
            return HonestEnvelope(residual, unheated, full, 1), verdict
    return HonestEnvelope(residual, unheated, full, 1), ""
