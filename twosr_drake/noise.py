"""The noisy twin: how the real 2SR robot differs from the ideal model, per run and seeded.

A scenario's ``noise:`` section (``NoiseParams``) is off by default: every field at its "ideal"
value and the simulation is the deterministic kinematic model. ``noise: {preset: measured}``
fills every field the section leaves out with the figures below; any field set explicitly
wins over the preset.

| field | measured preset | source |
|---|---|---|
| rigid_gains | 0.42, 0.54, 0.59 on v_x, v_y, omega | authors' logs: measured / commanded rigid velocities |
| rigid_gain_std | 0.05 | assumed: the spread between the logged runs is not published |
| soft_gain_range | uniform in [0.13, 0.38] per soft input | authors' logs: measured / predicted curvature rates 0.13-0.38 |
| control_period_s | 0.21 s | authors' logs: median control step 0.21 s, a 4.5-5 Hz loop |
| latency_s | 0.1 s | assumed: measuring, solving and sending happen within one 0.21 s step |
| mocap_position_std_m | 0.0005 m | assumed: OptiTrack marker accuracy is sub-millimetre; q comes from a spline fit |
| mocap_heading_std_rad | 0.005 rad | assumed, same reason |
| mocap_curvature_std_per_m | 0.5 1/m | assumed: mean curvature of a spline half through 3-4 markers |
| mocap_dropout_probability | 0.02 per sample | assumed: occluded frames hold the last estimate (hardware_interface's MOCAP timeout covers longer gaps) |
| thermal_spread | 0.1 relative std, clipped to fsm.model_error_fraction (0.15) | assumed: the per-segment fit in docs/thermal_calibration.md is one robot's |
| caster_drag_spread | 0.3 relative std | assumed: ObjectParams' caster drag is itself an estimate (5 % rolling resistance) |

What is drawn once per run (gains, thermal and caster parameters) comes from
``true_params``: a Drake ``RandomGenerator`` seeded with the scenario's ``random_seed`` draws
Drake random variables (``symbolic.Variable.Type.RANDOM_UNIFORM/GAUSSIAN``). What changes
during the run (motion-capture noise and dropouts) comes from Drake ``RandomSource`` systems,
seeded by ``Diagram.SetRandomContext`` with a second generator from the same seed
(``context_generator``). The same seed therefore gives the same run, bit for bit.

A robot calibrated with ``twosr calibrate`` (``params.calibration``) has its own measured
gains and motion-capture scatter in place of the preset's (``calibrated_noise``).

Only the simulated robot gets the drawn parameters; the controllers keep the nominal model, as
on the real robot, which is what makes the twin a test of robustness. The gains and thermal
numbers go into the run's context (the plant's and the bridge's Drake numeric parameters,
``diagrams.simulation.randomize_context``), so one diagram can run many draws; the caster drag
is built into the station's contact model.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import math
from typing import Any

from twosr_drake.bounds import (
    FRACTION,
    MAX_CURVATURE_INPUT_PER_M,
    MAX_PERIOD_S,
    MAX_ROBOT_DIMENSION_M,
    PERIOD,
    Bound,
    ListBound,
    check_bounds,
    non_negative,
    one_of,
    param,
    parameters,
    positive,
    vectors,
)
from twosr_drake.errors import ConfigError
from twosr_drake.params import Params

PRESETS = ("none", "measured")


def _setting(measured: Any, ideal: Any, unit: str, bound: Bound | ListBound, doc: str) -> Any:
    """A field of the ``noise:`` section declared once: its value in the "measured" preset
    and in the ideal model (the "none" preset), its unit, its bound and what it is. The
    section's own default is None: the preset's value (``NoiseParams.resolved``)."""
    return dc.field(
        default=None,
        metadata={"measured": measured, "ideal": ideal, "unit": unit, "bound": bound, "doc": doc},
    )


# Relative spreads beyond half the mean draw negative values often enough to matter.
_SPREAD = Bound(0.0, 0.5)


@parameters
@dc.dataclass
class NoiseParams:
    """The scenario's ``noise:`` section; a field left None takes the preset's value."""

    preset: str = param(
        "none",
        "-",
        one_of(*PRESETS),
        '"none" (ideal, the default) or "measured" (the table in this module\'s doc): the '
        "values of the fields left None",
    )
    rigid_gains: list[float] | None = _setting(
        [0.42, 0.54, 0.59],
        [1.0, 1.0, 1.0],
        "1",
        vectors(positive(2.0), 3),
        "mean achieved/commanded gain on [v_x, v_y, omega] (wheel slip).",
    )
    rigid_gain_std: float | None = _setting(
        0.05, 0.0, "1", _SPREAD, "standard deviation of each rigid gain around its mean, per run."
    )
    soft_gain_range: list[float] | None = _setting(
        [0.13, 0.38],
        [1.0, 1.0],
        "1",
        vectors(positive(2.0), 2),
        "[low, high] of the per-run uniform gain on each soft input [v1, v2].",
    )
    control_period_s: float | None = _setting(
        0.21,
        None,
        "s",
        PERIOD,
        "the control loop's period (MPC and supervisor); None keeps "
        "``params.control.control_period_s``.",
    )
    latency_s: float | None = _setting(
        0.1,
        0.0,
        "s",
        non_negative(MAX_PERIOD_S),
        "age of the measurement the controllers act on, below the period.",
    )
    mocap_position_std_m: float | None = _setting(
        0.0005,
        0.0,
        "m",
        non_negative(MAX_ROBOT_DIMENSION_M),
        "motion-capture noise on x and y.",
    )
    mocap_heading_std_rad: float | None = _setting(
        0.005, 0.0, "rad", non_negative(math.pi), "motion-capture noise on theta."
    )
    mocap_curvature_std_per_m: float | None = _setting(
        0.5,
        0.0,
        "1/m",
        non_negative(MAX_CURVATURE_INPUT_PER_M),
        "motion-capture noise on kappa1 and kappa2.",
    )
    mocap_dropout_probability: float | None = _setting(
        0.02,
        0.0,
        "1",
        FRACTION,
        "chance that a sample is lost (the last estimate is held).",
    )
    thermal_spread: float | None = _setting(
        0.1,
        0.0,
        "1",
        _SPREAD,
        "relative standard deviation of each segment's heat capacity, latent heat and loss "
        "conductance, drawn per run, each draw clipped to ``fsm.model_error_fraction`` of the "
        "model (the robots the thermal monitor accepts).",
    )
    caster_drag_spread: float | None = _setting(
        0.3,
        0.0,
        "1",
        _SPREAD,
        "relative standard deviation of the object's caster drag "
        "(``params.object.caster_drag_n_s_per_m``), drawn per run.",
    )

    def resolved(self) -> ResolvedNoise:
        """Every field set: the explicit ones, the preset's for the rest."""
        if self.preset not in PRESETS:
            raise ConfigError("noise.preset", f"must be one of {PRESETS}, got {self.preset!r}")
        base = _PRESET_VALUES[self.preset]
        values = {
            name: copy.deepcopy(getattr(self, name))
            if getattr(self, name) is not None
            else copy.deepcopy(default)
            for name, default in base.items()
        }
        return ResolvedNoise(preset=self.preset, **values)

    @property
    def enabled(self) -> bool:
        """Whether anything differs from the ideal model."""
        r = self.resolved()
        ideal = _PRESET_VALUES["none"]
        return any(getattr(r, name) != default for name, default in ideal.items())

    @property
    def mocap_enabled(self) -> bool:
        r = self.resolved()
        return (
            r.latency_s > 0
            or r.mocap_dropout_probability > 0
            or r.mocap_position_std_m > 0
            or r.mocap_heading_std_rad > 0
            or r.mocap_curvature_std_per_m > 0
        )

    def validate(self, where: str = "noise", nominal_period_s: float = 0.1) -> None:
        """Raise ConfigError naming the field when a value is not usable."""
        check_bounds(self, where)
        r = self.resolved()
        if len(r.rigid_gains) != 3 or not all(0 < g <= 2 for g in r.rigid_gains):
            raise ConfigError(f"{where}.rigid_gains", "needs 3 gains in (0, 2]")
        if len(r.soft_gain_range) != 2 or not 0 < r.soft_gain_range[0] <= r.soft_gain_range[1] <= 2:
            raise ConfigError(
                f"{where}.soft_gain_range", "needs [low, high] with 0 < low <= high <= 2"
            )
        for name in (
            "rigid_gain_std",
            "latency_s",
            "mocap_position_std_m",
            "mocap_heading_std_rad",
            "mocap_curvature_std_per_m",
            "thermal_spread",
            "caster_drag_spread",
        ):
            value = getattr(r, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"{where}.{name}", f"must be a finite number >= 0, got {value!r}")
        for name in ("thermal_spread", "caster_drag_spread", "rigid_gain_std"):
            if getattr(r, name) > 0.5:
                # Beyond half the mean, a normal draw is negative often enough to matter.
                raise ConfigError(f"{where}.{name}", "must be <= 0.5 (a relative spread)")
        if not 0 <= r.mocap_dropout_probability < 1:
            raise ConfigError(f"{where}.mocap_dropout_probability", "must be in [0, 1)")
        period = r.control_period_s if r.control_period_s is not None else nominal_period_s
        if r.control_period_s is not None and not (math.isfinite(period) and period > 0):
            raise ConfigError(f"{where}.control_period_s", f"must be > 0, got {period!r}")
        if not r.latency_s < period:
            raise ConfigError(
                f"{where}.latency_s", f"must be shorter than the control period ({period} s)"
            )


_PRESET_VALUES: dict[str, dict[str, Any]] = {
    preset: {f.name: f.metadata[key] for f in dc.fields(NoiseParams) if key in f.metadata}
    for preset, key in (("none", "ideal"), ("measured", "measured"))
}
"""preset -> field -> value, from the fields' declarations (the module's table)."""


@dc.dataclass
class ResolvedNoise:
    """``NoiseParams.resolved()``: NoiseParams' fields, every one set (the preset's where the
    scenario left it None); ``control_period_s`` None still means params.control's period.

    The same names with the types that cannot be None, so that readers get floats and lists:
    Python's typing cannot derive such a class from NoiseParams, so the names are written here
    again, and tests/twosr_drake/test_noise.py checks that they are NoiseParams' own.
    """

    preset: str
    rigid_gains: list[float]
    rigid_gain_std: float
    soft_gain_range: list[float]
    control_period_s: float | None
    latency_s: float
    mocap_position_std_m: float
    mocap_heading_std_rad: float
    mocap_curvature_std_per_m: float
    mocap_dropout_probability: float
    thermal_spread: float
    caster_drag_spread: float


def _generator(seed: int, stream: int):
    from pydrake.common import RandomGenerator

    # Two independent streams from one scenario seed: per-run parameters and the context.
    return RandomGenerator(2 * int(seed) + stream)


def context_generator(seed: int):
    """The generator for ``Diagram.SetRandomContext`` of a run with this seed."""
    return _generator(seed, 1)


class _Draws:
    """Drake random variables evaluated with one generator, in a fixed order."""

    def __init__(self, seed: int):
        from pydrake.symbolic import Expression, Variable

        self._generator = _generator(seed, 0)
        self._uniform = Expression(Variable("uniform", Variable.Type.RANDOM_UNIFORM))
        self._gaussian = Expression(Variable("gaussian", Variable.Type.RANDOM_GAUSSIAN))

    def uniform(self, low: float, high: float) -> float:
        return low + (high - low) * self._uniform.Evaluate(generator=self._generator)

    def normal(self, mean: float, std: float) -> float:
        return mean + std * self._gaussian.Evaluate(generator=self._generator)

    def relative(self, value: float, spread: float) -> float:
        """value times a normal factor 1 +- spread, kept positive (a 4-sigma floor)."""
        return value * max(self.normal(1.0, spread), 1.0 - 4.0 * spread, 0.05)


CALIBRATED_MOCAP_FIELDS = (
    "mocap_position_std_m",
    "mocap_heading_std_rad",
    "mocap_curvature_std_per_m",
)
"""Motion-capture figures ``twosr calibrate`` measures (``params.calibration``)."""


def calibrated_noise(noise: NoiseParams, params: Params) -> NoiseParams:
    """The noisy twin of a calibrated robot: ``noise`` with the robot's own measured figures
    (``params.calibration``, written by ``twosr calibrate``) wherever it leaves a field to
    its preset.

    The twin stays as the scenario sets it: off when ``noise`` is off (a calibrated robot
    without ``noise:`` is the deterministic model with its fitted gains and thermal numbers);
    a field the scenario sets explicitly wins over the calibration. The measured rigid gains
    are the means the per-run gains are drawn around; the soft gains are drawn in the range
    of the measured ones. The thermal numbers need nothing here: the calibration fitted them
    into ``params.thermal``, which the twin's thermal spread is drawn around already.
    """
    cal = params.calibration
    if not cal.runs or not noise.enabled:
        return noise
    out = copy.deepcopy(noise)
    if out.rigid_gains is None and any(g is not None for g in cal.rigid_gains):
        preset = noise.resolved().rigid_gains
        out.rigid_gains = [g if g is not None else p for g, p in zip(cal.rigid_gains, preset)]
    measured_soft = [g for g in cal.soft_gains if g is not None]
    if out.soft_gain_range is None and measured_soft:
        out.soft_gain_range = [min(measured_soft), max(measured_soft)]
    for name in CALIBRATED_MOCAP_FIELDS:
        if getattr(out, name) is None and getattr(cal, name) is not None:
            setattr(out, name, getattr(cal, name))
    return out


BUDGET_GAIN_SIGMAS = 2.0
"""Standard deviations below its mean at which a run's time budget takes each rigid gain
(``budget_params``): the rigid gains are normal, floored only at ``MIN_RIGID_GAIN`` (a guard
against a non-positive gain, not the distribution's extent, which would time the budget on a
robot 8-12 times slower than the preset's means), so the budget is timed on a gain slower than about
97.7 % of the draws per axis."""

MIN_RIGID_GAIN = 0.05
"""Floor of a drawn rigid gain (``true_params``): a robot that still moves."""


def true_params(params: Params, noise: NoiseParams, seed: int) -> Params:
    """The robot's physical parameters for one run: ``params`` with this run's draws.

    The draws always happen in the same order, whatever is enabled, so a seed gives the same
    gains whether or not the thermal spread is on. A calibrated robot's draws are centred on
    its measured figures (``calibrated_noise``).
    """
    r = calibrated_noise(noise, params).resolved()
    draws = _Draws(seed)
    truth = copy.deepcopy(params)
    rigid = [draws.normal(g, r.rigid_gain_std * g) for g in r.rigid_gains]
    soft = [draws.uniform(*r.soft_gain_range) for _ in range(2)]
    truth.robot.efficiency.rigid = [max(g, MIN_RIGID_GAIN) for g in rigid]
    truth.robot.efficiency.soft = soft
    # The thermal draws stay within the robots the FSM's thermal monitor accepts without a
    # calibration (fsm.model_error_fraction of the model: issue 17's +-15 %): a robot further
    # off is one to calibrate first (``twosr calibrate``), and a monitor widened to the
    # spread's 4-sigma tails (+-40 %) could no longer tell a frozen sensor from a hold.
    error = params.fsm.model_error_fraction
    for segment in truth.thermal.segments:
        for name in ("heat_capacity_J_per_K", "latent_heat_J", "loss_conductance_W_per_K"):
            nominal = getattr(segment, name)
            value = draws.relative(nominal, r.thermal_spread)
            setattr(
                segment, name, min(max(value, nominal * (1.0 - error)), nominal * (1.0 + error))
            )
    caster = draws.relative(1.0, r.caster_drag_spread)
    obj = getattr(truth, "object", None)
    if obj is not None and hasattr(obj, "caster_drag_n_s_per_m"):
        obj.caster_drag_n_s_per_m *= caster
    return truth


def budget_params(params: Params, noise: NoiseParams) -> Params:
    """The robot a run's time budget is timed on: what the run knows of its robot before it
    starts, the same for every seed.

    ``params`` itself when the twin is off (``robot.efficiency`` as stated or calibrated).
    On the twin, the slow end of what ``true_params`` draws around the preset's (or the
    calibration's, ``calibrated_noise``) figures: each rigid gain ``BUDGET_GAIN_SIGMAS``
    standard deviations below its mean (floored like a draw), each soft gain the low end of
    its uniform range; the thermal model nominal (its draws are clipped to the
    ``fsm.model_error_fraction`` the thermal monitor accepts, either way).
    """
    if not noise.enabled:
        return params
    r = calibrated_noise(noise, params).resolved()
    out = copy.deepcopy(params)
    out.robot.efficiency.rigid = [
        max(g - BUDGET_GAIN_SIGMAS * r.rigid_gain_std * g, MIN_RIGID_GAIN) for g in r.rigid_gains
    ]
    out.robot.efficiency.soft = [r.soft_gain_range[0]] * 2
    return out


def controller_params(params: Params, noise: NoiseParams) -> Params:
    """The controllers' parameters: nominal, at the noisy loop's control period, with the
    controllers told the curvature measurement's noise (their curvature estimate weighs the
    samples by it, ControlParams.curvature_measurement_std_per_m).

    A slower loop also lengthens the trajectory source's settle time, which must cover two
    control periods (``Params.validate``).
    """
    r = noise.resolved()
    period = r.control_period_s
    slower = period is not None and period != params.control.control_period_s
    # Without simulated noise the params' own value holds (a real mocap's, set in YAML).
    noisy = r.mocap_curvature_std_per_m > 0.0
    if not (slower or noisy):
        return params
    out = copy.deepcopy(params)
    if noisy:
        out.control.curvature_measurement_std_per_m = r.mocap_curvature_std_per_m
    if period is not None and slower:
        out.control.control_period_s = period
        out.planning.source.settle_s = max(
            out.planning.source.settle_s, 2.0 * period + out.planning.source.update_period_s
        )
    return out
