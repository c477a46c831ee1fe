"""One robot's digital twin from its own hardware runs: the fit behind ``twosr calibrate``.

A ``twosr run`` folder holds what the host measured (``log.csv``: the thermistor readings, the
heater duty the host held, the motion-capture configuration, the wheel speeds it sent) and the
parameters it ran with (``scenario.yaml``). From one or more such folders of the same robot
this module fits:

- per segment, the thermal model of ``twosr_drake.thermal`` (heat capacity, latent heat, loss
  conductance, thermistor lag): the model is replayed under the logged duty and
  ``scipy.optimize.least_squares`` matches its thermistor to the logged readings (each new
  reading once: the host holds the last one between telemetry frames), with the alloy's
  enthalpy at each run's first sample a free parameter of that run (the robot is rarely in
  equilibrium when a run starts). The heater power stays at its nominal V^2 / R:
  the model is unchanged when power, capacity, latent heat and conductance scale together,
  so one of them must be fixed and the supply is the one that is known;
- the actuation gains of the kinematic model (``RobotParams.efficiency``: rigid on the body
  twist [v_x, v_y, omega], soft on each LU's input [v1, v2]): every logged interval predicts
  the motion q_dot = J(q, s) (g * u) of the body twist u = pinv(W(q, s)) w the sent wheel
  speeds w imply (the emulator's and the plant's model), cumulated over each driving
  stretch from its start; the motion is linear in g for a given age of the logged
  configuration, which a grid search finds;
- the motion-capture noise: the scatter of the configuration estimate while the robot stands
  still (no wheel turning).

Time axis: the robot's, not the host's. A log with the hardware interface's
``measurement_wall_s`` (every ``twosr run`` since issue 17) is fitted on the wall-clock time
of each measurement (``wall_clock_rows``): a starved host lets its simulated time fall behind
the wall clock and then races to catch up, so on the simulated axis a stall's motion and
heating land in fewer logged seconds (gains up to ~15 % high, the heat capacity 33 % low at
load 13-16, benchmarks/README.md "Calibration"). An older log falls back to its ``time``.

``calibrate`` returns a ``Calibration``: the fitted values, the residual of each run (model
against measured temperatures and poses) and ``overlay()``, the ``params:`` mapping a scenario
takes (``write_overlay`` writes it as a scenario overlay file for ``--overrides``).
"""

from __future__ import annotations

import copy
import csv
import dataclasses as dc
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from twosr_drake import thermal
from twosr_drake.errors import ConfigError
from twosr_drake.geometry import wrap_angle
from twosr_drake.kinematics import StiffnessMode, jacobian, wheel_map
from twosr_drake.params import Params, SegmentThermalParams, ThermalParams
from twosr_drake.stiffness import FsmState

LOG_NAME = "log.csv"
SCENARIO_NAME = "scenario.yaml"
MANIFEST_NAME = "run.yaml"

MIN_SAMPLES = 20
"""Fewest logged samples a run must have: two seconds at the 0.1 s control period, the least
that shows a temperature trend beside the 0.1 K telemetry steps."""

THERMAL_FIELDS = (
    "heat_capacity_J_per_K",
    "latent_heat_J",
    "loss_conductance_W_per_K",
    "sensor_time_constant_s",
)
"""The fitted fields of ``SegmentThermalParams``, in this order in every fit vector."""

FIT_RANGE_FACTOR = 4.0
"""A fitted thermal value stays within this factor of the nominal: a wider miss is a wrong
robot or a wrong run, not a calibration, and the bound keeps the replay finite."""

REPLAY_SUBSTEP_S = 0.02
"""Euler step of the thermal replay: the firmware loop's period (the emulator's
LOOP_PERIOD_S); the fastest thermal time constant is the thermistor's 4 s."""

MIN_EXCITATION_S = 0.3
"""A gain is fitted only when its input was commanded for this long (commanded seconds at
its peak, sum of |u_i| dt / max |u_i|): three control periods; shorter, the motion is
mostly the log's latency."""

STALL_WARNING_S = 0.3
"""A run logged on the host's simulated time (no ``WALL_COLUMN``: an older ``twosr run``)
whose readings stalled longer than this (three telemetry periods) is flagged: its log's time
axis is distorted and the fit of it unreliable (``RunData.distorted``; a 0.4 s stall put a
fitted thermistor lag 16 % off, benchmarks/README.md)."""

MIN_STILL_SAMPLES = 5
"""Shortest stretch of samples standing still that measures the motion-capture scatter."""


@dc.dataclass
class RunData:
    """What one ``twosr run`` folder holds, as arrays over its logged samples.

    Attributes:
        folder: the run folder.
        params: the parameters the run used (its scenario.yaml).
        time_s: (n,) sample times.
        sensor_degC: (n, 2) thermistor readings.
        heater_duty: (n, 2) the duty the host held.
        fsm_state: (n, 2) the FSM's state (``FsmState`` values).
        configuration: (n, 5) the motion-capture estimate of q.
        wheel_velocities: (n, 4) the wheel speeds last sent (rad/s).
        believed_stiffness: (n, 2) the FSM's belief (1 flexible).
        wall_clock: whether time_s is the wall clock of the measurements (``WALL_COLUMN``),
            not the host's simulated time.
    """

    folder: Path
    params: Params
    time_s: np.ndarray
    sensor_degC: np.ndarray
    heater_duty: np.ndarray
    fsm_state: np.ndarray
    configuration: np.ndarray
    wheel_velocities: np.ndarray
    believed_stiffness: np.ndarray
    wall_clock: bool = False

    @property
    def name(self) -> str:
        return self.folder.name

    def longest_reading_gap_s(self) -> float:
        """The longest logged time without a new thermistor reading, on the segment whose
        reading changes most often: telemetry arrives every 0.1 s, so a longer gap is a
        stalled link or a starved host (its simulated time races to catch up with the
        robot's, and a stall's heating and motion land in fewer logged seconds)."""
        fresh = max((fresh_readings(self, j) for j in (0, 1)), key=len)
        return float(np.max(np.diff(self.time_s[fresh]), initial=0.0))

    @property
    def distorted(self) -> bool:
        """Whether the log's time axis is unreliable: the host's simulated time with a
        reading gap past STALL_WARNING_S. On the wall clock a stall is a gap the replay
        spans at the duty that was held, which is what the robot saw."""
        return not self.wall_clock and self.longest_reading_gap_s() > STALL_WARNING_S


_COLUMNS = {
    "sensor_degC": ("sensor_temperature", 2),
    "heater_duty": ("heater_duty", 2),
    "fsm_state": ("fsm_state", 2),
    "configuration": ("configuration", 5),
    "wheel_velocities": ("wheel_velocities", 4),
    "believed_stiffness": ("believed_stiffness", 2),
}


def read_run(folder: str | Path) -> RunData:
    """Read a ``twosr run`` folder; ConfigError "FILE: FIELD: REASON" when it is not one, has no
    thermal data or too few samples."""
    from twosr_drake.scenario import load_scenario

    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError("RUN_DIR", "not a folder", str(folder))
    for name in (MANIFEST_NAME, SCENARIO_NAME, LOG_NAME):
        if not (folder / name).is_file():
            raise ConfigError(
                name,
                "missing: not a `twosr run` folder (run.yaml, scenario.yaml and log.csv)",
                str(folder),
            )
    params = load_scenario(folder / SCENARIO_NAME).params
    log_path = folder / LOG_NAME
    try:
        with open(log_path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ConfigError("<file>", f"cannot read: {e}", str(log_path)) from None
    if not rows or not rows[0] or rows[0][0] != "time":
        raise ConfigError(
            "time", "no header starting with 'time': not a twosr run log", str(log_path)
        )
    header = rows[0]
    try:
        values = np.array([[float(x) for x in row] for row in rows[1:] if row], dtype=float)
    except ValueError as e:
        raise ConfigError("<rows>", f"not a number: {e}", str(log_path)) from None
    if values.size and values.shape[1] != len(header):
        raise ConfigError("<rows>", "rows and header differ in length", str(log_path))
    values = values.reshape(-1, len(header))
    if len(values) < MIN_SAMPLES:
        raise ConfigError(
            "time", f"{len(values)} samples; at least {MIN_SAMPLES} are needed", str(log_path)
        )
    index = {name: i for i, name in enumerate(header)}
    arrays = {}
    for attr, (signal, width) in _COLUMNS.items():
        columns = [f"{signal}[{k}]" for k in range(width)]
        missing = [c for c in columns if c not in index]
        if missing:
            reason = (
                "no thermal data (column missing)"
                if attr in ("sensor_degC", "heater_duty")
                else "column missing"
            )
            raise ConfigError(signal, f"{reason}: {', '.join(missing)}", str(log_path))
        arrays[attr] = values[:, [index[c] for c in columns]]
    if not np.all(np.isfinite(arrays["sensor_degC"])):
        raise ConfigError(
            "sensor_temperature", "no thermal data (readings not finite)", str(log_path)
        )
    time_s = values[:, 0]
    if WALL_COLUMN in index:
        kept, held = wall_clock_rows(values[:, index[WALL_COLUMN]])
        time_s = values[kept, index[WALL_COLUMN]]
        arrays = {
            attr: a[held if attr in HELD_OVER_INTERVAL else kept] for attr, a in arrays.items()
        }
        if len(time_s) < MIN_SAMPLES:
            raise ConfigError(
                WALL_COLUMN,
                f"{len(time_s)} measurements; at least {MIN_SAMPLES} are needed",
                str(log_path),
            )
    if not np.all(np.diff(time_s) > 0):
        raise ConfigError("time", "sample times must increase", str(log_path))
    return RunData(
        folder=folder, params=params, time_s=time_s, **arrays, wall_clock=WALL_COLUMN in index
    )


WALL_COLUMN = "measurement_wall_s[0]"
"""The log column with the wall-clock time of each row's measurement (the hardware
interface's ``measurement_wall_s``)."""

HELD_OVER_INTERVAL = ("heater_duty", "wheel_velocities")
"""RunData arrays whose value at a sample is what was held over the interval ending there
(``duty_in_effect``), the rest being what was measured or believed at the sample."""


def wall_clock_rows(measured_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The log rows of a run on the wall clock: (rows, held) such that the run's samples are
    the rows ``rows``, timed by their measurement, with the duty and wheel speeds of the
    rows ``held``.

    The log samples the host every 0.05 s of simulated time, the measurements come every
    0.1 s, so each measurement shows in several rows; the first row showing it is its sample
    (the measurement and what the FSM believed of it). The commands held until that
    measurement show in the row before it: the last one still showing the previous
    measurement (a row is logged before the updates of its instant), which keeps
    ``duty_in_effect``'s meaning on the new axis. Rows before the first measurement (NaN)
    are dropped.
    """
    finite = np.isfinite(measured_s)
    new = finite & np.r_[True, measured_s[1:] != measured_s[:-1]]
    new[0] = False  # no row before it shows what was held until it
    rows = np.flatnonzero(new)
    return rows, rows - 1


# --- thermal ------------------------------------------------------------------------------


def duty_in_effect(run: RunData) -> np.ndarray:
    """(n - 1, 2) heater duty held over each logged interval [t_k, t_k+1).

    A log sample is published before the updates of its instant, so the sample at t_k+1 shows
    the duty the FSM set at or before t_k: the duty that heated the interval ending there.
    """
    return run.heater_duty[1:]


def replay(
    seg: SegmentThermalParams,
    th: ThermalParams,
    time_s: np.ndarray,
    duty: np.ndarray,
    sensor0_degC: float,
    enthalpy0_J: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The model's thermistor reading and alloy enthalpy at every sample time, under the held
    duty (explicit Euler with ``thermal.time_derivatives`` at REPLAY_SUBSTEP_S at most).

    Args:
        seg, th: the segment's and the bridge's parameters.
        time_s: (n,) sample times.
        duty: (n - 1,) duty held over each interval.
        sensor0_degC: the reading at the first sample.
        enthalpy0_J: the alloy's enthalpy at the first sample (``thermal.enthalpy_J``).

    Returns:
        (sensor_degC, enthalpy_J), each (n,).
    """
    sensor, enthalpy = np.empty(len(time_s)), np.empty(len(time_s))
    e, s = float(enthalpy0_J), float(sensor0_degC)
    sensor[0], enthalpy[0] = s, e
    for k in range(len(time_s) - 1):
        span = time_s[k + 1] - time_s[k]
        steps = max(1, math.ceil(span / REPLAY_SUBSTEP_S - 1e-9))
        dt = span / steps
        d = float(duty[k])
        for _ in range(steps):
            de, ds = thermal.time_derivatives(seg, th, e, s, d)
            e += dt * de
            s += dt * ds
        sensor[k + 1], enthalpy[k + 1] = s, e
    return sensor, enthalpy


def _segment_with(nominal: SegmentThermalParams, values: Sequence[float]) -> SegmentThermalParams:
    return dc.replace(nominal, **dict(zip(THERMAL_FIELDS, (float(v) for v in values))))


@dc.dataclass
class SegmentFit:
    """The thermal fit of one segment.

    Attributes:
        segment: 1 or 2.
        fitted: False when no run heated it (then ``params`` is the nominal).
        params: the fitted (or nominal) segment parameters.
        nominal: the parameters the runs were made with.
        rms_K: per run, the RMS of model minus measured reading with the fitted parameters.
        nominal_rms_K: the same with the nominal parameters (the fitted start state).
        relative_std: per field of THERMAL_FIELDS, the fit's standard error relative to the
            value (from the Jacobian at the optimum and the residual's scatter).
        start_J: per run, the alloy's enthalpy at the first sample the fit found.
        nominal_start_J: the same for the nominal parameters.
    """

    segment: int
    fitted: bool
    params: SegmentThermalParams
    nominal: SegmentThermalParams
    rms_K: list[float]
    nominal_rms_K: list[float]
    relative_std: list[float]
    start_J: list[float]
    nominal_start_J: list[float]


def _start_enthalpy_J(seg: SegmentThermalParams, th: ThermalParams, reading_degC: float) -> float:
    # First guess of a run's start: the alloy at its reading, solid up to the melting point.
    return thermal.enthalpy_J(seg, th, reading_degC)


def fit_segment_thermal(
    runs: Sequence[RunData], segment: int, nominal: SegmentThermalParams
) -> SegmentFit:
    """Fit one segment's ``THERMAL_FIELDS`` to the readings of every run (see module doc)."""
    j = segment - 1
    duties = [duty_in_effect(run)[:, j] for run in runs]
    nominal_start = [_nominal_start(run, j, nominal) for run in runs]
    nominal_rms = [
        _rms(_thermal_residual(run, j, nominal, e0)) for run, e0 in zip(runs, nominal_start)
    ]
    if not any(np.any(d > 0.0) for d in duties):
        return SegmentFit(
            segment,
            False,
            nominal,
            nominal,
            nominal_rms,
            nominal_rms,
            [math.nan] * len(THERMAL_FIELDS),
            nominal_start,
            nominal_start,
        )
    base = np.array([getattr(nominal, f) for f in THERMAL_FIELDS])
    n_fields = len(THERMAL_FIELDS)
    # Unknowns: log(value / nominal) of every field, then each run's start enthalpy over C.
    starts = np.array(
        [
            _start_enthalpy_J(nominal, run.params.thermal, run.sensor_degC[0, j])
            / nominal.heat_capacity_J_per_K
            for run in runs
        ]
    )

    def split(x):
        return base * np.exp(x[:n_fields]), x[n_fields:]

    def residual(x):
        values, start_K = split(x)
        seg = _segment_with(nominal, values)
        if not seg.sensor_time_constant_s < seg.time_constant_s:
            # Outside the model's domain (thermal.ThermalParams.validate): steer back.
            return np.full(sum(len(fresh_readings(r, j)) for r in runs), 1e3)
        return np.concatenate(
            [
                _thermal_residual(run, j, seg, s * seg.heat_capacity_J_per_K)
                for run, s in zip(runs, start_K)
            ]
        )

    bound = math.log(FIT_RANGE_FACTOR)
    low = np.r_[np.full(n_fields, -bound), starts - 100.0]
    high = np.r_[np.full(n_fields, bound), starts + 100.0]
    x0 = np.r_[np.zeros(n_fields), starts]
    result = least_squares(residual, x0, bounds=(low, high), x_scale="jac")
    values, start_K = split(result.x)
    seg = _segment_with(nominal, values)
    relative_std = _relative_std(result)[:n_fields]
    start_J = [float(s * seg.heat_capacity_J_per_K) for s in start_K]
    rms = [_rms(_thermal_residual(run, j, seg, e0)) for run, e0 in zip(runs, start_J)]
    return SegmentFit(
        segment, True, seg, nominal, rms, nominal_rms, list(relative_std), start_J, nominal_start
    )


def _rms(residual: np.ndarray) -> float:
    return float(np.sqrt(np.mean(residual**2)))


def _nominal_start(run: RunData, j: int, nominal: SegmentThermalParams) -> float:
    """The start enthalpy that fits the nominal model best over the run (one unknown): the
    defaults judged on the same data, from their own best start."""
    guess = _start_enthalpy_J(nominal, run.params.thermal, run.sensor_degC[0, j])
    scale = nominal.heat_capacity_J_per_K
    result = least_squares(
        lambda x: _thermal_residual(run, j, nominal, x[0] * scale), [guess / scale]
    )
    return float(result.x[0] * scale)


def fresh_readings(run: RunData, j: int) -> np.ndarray:
    """Indices of the samples that carry a new reading of segment j's thermistor.

    The host holds the last reading until the next telemetry frame arrives, so a reading
    logged again is no new measurement: counting it would weigh a stalled link (or the
    0.1 s telemetry logged every 0.05 s) as agreement with a flat curve.
    """
    reading = run.sensor_degC[:, j]
    return np.flatnonzero(np.r_[True, reading[1:] != reading[:-1]])


def _thermal_residual(
    run: RunData, j: int, seg: SegmentThermalParams, enthalpy0_J: float
) -> np.ndarray:
    """Model minus measured reading at every fresh reading of the run."""
    model, _ = replay(
        seg,
        run.params.thermal,
        run.time_s,
        duty_in_effect(run)[:, j],
        run.sensor_degC[0, j],
        enthalpy0_J,
    )
    fresh = fresh_readings(run, j)
    return model[fresh] - run.sensor_degC[fresh, j]


def _relative_std(result) -> np.ndarray:
    """Standard errors of the unknowns of a least-squares fit (log-values: relative errors)."""
    jac = result.jac
    dof = max(1, jac.shape[0] - jac.shape[1])
    sigma2 = 2.0 * result.cost / dof
    try:
        cov = np.linalg.pinv(jac.T @ jac) * sigma2
    except np.linalg.LinAlgError:
        return np.full(jac.shape[1], math.nan)
    return np.sqrt(np.clip(np.diag(cov), 0.0, None))


# --- actuation gains ----------------------------------------------------------------------


@dc.dataclass
class GainFit:
    """The actuation gains of the kinematic model.

    Attributes:
        rigid: gains on [v_x, v_y, omega] (nominal where ``rigid_fitted`` is False).
        soft: gains on [v1, v2] (nominal where ``soft_fitted`` is False).
        rigid_fitted, soft_fitted: which inputs the runs exercised enough (MIN_EXCITATION_S).
        latency_s: how much older the logged configuration is than its row's time (fitted).
        pose_rms: per run, RMS of measured minus predicted configuration over the moving
            stretches with the fitted gains: [position m, heading rad, curvature 1/m].
        nominal_pose_rms: the same with the nominal gains.
        relative_std: standard error of each of the 5 gains relative to its value (NaN where
            not fitted).
    """

    rigid: list[float]
    soft: list[float]
    rigid_fitted: list[bool]
    soft_fitted: list[bool]
    latency_s: float
    pose_rms: list[list[float]]
    nominal_pose_rms: list[list[float]]
    relative_std: list[float]


@dc.dataclass
class _Stretch:
    """One stretch of driving: the motion each input alone would have made, cumulated."""

    knots_s: np.ndarray  # (m + 1,) interval boundaries
    cumulative: np.ndarray  # (m + 1, 5 components, 5 inputs): sum of J_i u_i dt
    rows: np.ndarray  # log rows judged: the stretch and the rows after it
    start: np.ndarray  # (5,) the configuration the stretch starts from
    measured: np.ndarray  # (len(rows), 5) logged configuration, heading unwrapped


def _stretches(run: RunData, robot) -> list[_Stretch]:
    """Every stretch of intervals with a wheel turning, and the rows that show its motion.

    The wheel speeds held over [t_k, t_k+1) are logged at t_k+1 (as the duty,
    ``duty_in_effect``); the mode is the FSM's belief at t_k. The rows judged run on for
    TRAIL_S after the last moving interval: the logged configuration lags the motion.
    """
    wheels = run.wheel_velocities[1:]
    moving = np.any(wheels != 0.0, axis=1)
    out, k, n = [], 0, len(run.time_s)
    while k < n - 1:
        if not moving[k]:
            k += 1
            continue
        a = k
        while k < n - 1 and moving[k]:
            k += 1
        b = k  # intervals a..b-1 move
        steps = []
        for i in range(a, b):
            q = run.configuration[i]
            mode = StiffnessMode.from_stiffness(run.believed_stiffness[i])
            jac = jacobian(q, mode, robot)
            u = np.linalg.pinv(wheel_map(q, mode, robot, jac=jac)) @ wheels[i]
            steps.append(jac * (u * (run.time_s[i + 1] - run.time_s[i]))[None, :])
        cumulative = np.concatenate([np.zeros((1, 5, 5)), np.cumsum(steps, axis=0)])
        last = int(np.searchsorted(run.time_s, run.time_s[b] + TRAIL_S, side="right"))
        rows = np.arange(a, min(last, n))
        measured = run.configuration[rows].copy()
        measured[:, 2] = measured[0, 2] + np.unwrap(measured[:, 2] - measured[0, 2])
        out.append(
            _Stretch(run.time_s[a : b + 1], cumulative, rows, run.configuration[a].copy(), measured)
        )
    return out


def _stretch_columns(run: RunData, stretch: _Stretch, latency_s: float) -> np.ndarray:
    """(rows, 5 components, 5 inputs): each input's cumulated motion at each judged row's
    time minus the latency (held at the ends of the stretch)."""
    t = run.time_s[stretch.rows] - latency_s
    flat = stretch.cumulative.reshape(len(stretch.knots_s), -1)
    return np.stack(
        [np.interp(t, stretch.knots_s, flat[:, c]) for c in range(flat.shape[1])], axis=1
    ).reshape(len(t), 5, 5)


TRAIL_S = 0.5
"""Rows judged after a stretch's last moving interval: the configuration is logged up to a
couple of control periods after the motion it shows."""

MAX_LATENCY_S = 0.3
"""Longest age of a logged configuration the gain fit considers: the host measures once per
0.1 s control period and logs before it updates; three periods cover a slow mocap pipeline."""

LATENCY_STEP_S = 0.005
"""Grid step of the latency search (a twentieth of the control period)."""


def _pose_rms(errors: list[np.ndarray]) -> list[float]:
    if not errors:
        return [math.nan] * len(_POSE_GROUPS)
    error = np.concatenate(errors)
    return [float(np.sqrt(np.mean(error[:, list(g)] ** 2))) for g in _POSE_GROUPS]


_POSE_GROUPS = ((0, 1), (2,), (3, 4))
"""Components of q pooled in the pose residual: position, heading, curvatures."""


def fit_actuation_gains(
    runs: Sequence[RunData], nominal: Params, noise_std: Sequence[float]
) -> GainFit:
    """Fit ``RobotParams.efficiency`` to the motion of every run (see module doc).

    The configuration predicted at a row is the stretch's start plus every input's cumulated
    motion times its gain: linear in the gains for a given latency of the log, which is found
    by a grid search (each grid point one linear least-squares solve).

    Args:
        runs: the runs.
        nominal: the parameters the runs were made with (geometry and nominal gains).
        noise_std: motion-capture standard deviation of each component of q (weights).
    """
    robot = nominal.robot
    eff = robot.efficiency
    g0 = np.r_[eff.rigid, eff.soft].astype(float)
    stretches = [(run, s) for run in runs for s in _stretches(run, robot)]
    weight = 1.0 / np.maximum(np.asarray(noise_std, dtype=float), 1e-9)
    fitted = np.zeros(5, dtype=bool)
    if stretches:
        # Seconds each input was commanded at its largest size: |u_i| dt over its peak.
        steps = np.concatenate(
            [np.abs(np.diff(s.cumulative, axis=0)).sum(axis=1) for _, s in stretches]
        )
        durations = np.concatenate([np.diff(s.knots_s) for _, s in stretches])
        peak_rate = (steps / durations[:, None]).max(axis=0)
        excitation = steps.sum(axis=0) / np.where(peak_rate > 0, peak_rate, np.inf)
        fitted = excitation >= MIN_EXCITATION_S
    free = np.flatnonzero(fitted)

    def system(latency_s):
        blocks, targets = [], []
        for run, s in stretches:
            cols = _stretch_columns(run, s, latency_s) * weight[None, :, None]
            blocks.append(cols.reshape(-1, 5))
            targets.append(((s.measured - s.start) * weight).ravel())
        return np.concatenate(blocks), np.concatenate(targets)

    gains, latency, relative_std = g0.copy(), 0.0, np.full(5, math.nan)
    if len(free):
        best: tuple[float, float, np.ndarray, np.ndarray, np.ndarray] | None = None
        for lat in np.arange(0.0, MAX_LATENCY_S + 1e-12, LATENCY_STEP_S):
            a, b = system(lat)
            fixed = np.setdiff1d(np.arange(5), free)
            rhs = b - a[:, fixed] @ g0[fixed]
            x, *_ = np.linalg.lstsq(a[:, free], rhs, rcond=None)
            cost = float(np.sum((a[:, free] @ x - rhs) ** 2))
            if best is None or cost < best[0]:
                best = (cost, lat, x, a[:, free], rhs)
        assert best is not None, "the latency grid starts at 0 s, so it has a point"
        cost, latency, x, a_free, rhs = best
        # Achieved never exceeds commanded (ActuatorEfficiency's bounds).
        result = least_squares(
            lambda g: a_free @ g - rhs,
            np.clip(x, 1e-6, 1.0),
            bounds=(np.zeros(len(free)), np.ones(len(free))),
        )
        gains[free] = result.x
        relative_std[free] = _relative_std(result) / np.maximum(np.abs(result.x), 1e-9)

    def errors(g):
        per_run = {id(run): [] for run in runs}
        for run, s in stretches:
            cols = _stretch_columns(run, s, latency)
            per_run[id(run)].append(s.start + np.einsum("kij,j->ki", cols, g) - s.measured)
        return [_pose_rms(per_run[id(run)]) for run in runs]

    return GainFit(
        rigid=gains[:3].tolist(),
        soft=gains[3:].tolist(),
        rigid_fitted=fitted[:3].tolist(),
        soft_fitted=fitted[3:].tolist(),
        latency_s=float(latency),
        pose_rms=errors(gains),
        nominal_pose_rms=errors(g0),
        relative_std=relative_std.tolist(),
    )


# --- motion-capture noise -----------------------------------------------------------------


@dc.dataclass
class MocapNoiseFit:
    """Scatter of the configuration estimate while the robot stood still.

    Attributes:
        std: standard deviation of [x, y, theta, kappa1, kappa2] around each still stretch's
            mean (NaN without a still stretch).
        samples: how many samples it pooled.
    """

    std: list[float]
    samples: int

    @property
    def position_std_m(self) -> float:
        return float(math.sqrt((self.std[0] ** 2 + self.std[1] ** 2) / 2.0))

    @property
    def heading_std_rad(self) -> float:
        return float(self.std[2])

    @property
    def curvature_std_per_m(self) -> float:
        return float(math.sqrt((self.std[3] ** 2 + self.std[4] ** 2) / 2.0))


def still_stretches(run: RunData) -> list[np.ndarray]:
    """Sample indices of each stretch with no wheel turning (from the sample after the wheels
    stopped: the robot may still move over the interval the stop was sent in)."""
    wheels_still = np.all(run.wheel_velocities == 0.0, axis=1)
    stretches, current = [], []
    for k in range(1, len(run.time_s)):
        if wheels_still[k] and wheels_still[k - 1]:
            current.append(k)
        else:
            if len(current) >= MIN_STILL_SAMPLES:
                stretches.append(np.array(current))
            current = []
    if len(current) >= MIN_STILL_SAMPLES:
        stretches.append(np.array(current))
    return stretches


def fit_mocap_noise(runs: Sequence[RunData]) -> MocapNoiseFit:
    """The motion-capture scatter pooled over every still stretch of every run.

    Each stretch's deviations from its own mean, with the variance's degrees of freedom
    (samples minus one per stretch); the host holds a mocap estimate over a control period,
    so repeated samples repeat a deviation and leave the variance unbiased.
    """
    squares, dof = np.zeros(5), 0
    for run in runs:
        for stretch in still_stretches(run):
            q = run.configuration[stretch].copy()
            q[:, 2] = run.configuration[stretch[0], 2] + wrap_angle(
                q[:, 2] - run.configuration[stretch[0], 2]
            )
            deviation = q - q.mean(axis=0)
            squares += (deviation**2).sum(axis=0)
            dof += len(stretch) - 1
    if dof <= 0:
        return MocapNoiseFit([math.nan] * 5, 0)
    return MocapNoiseFit(np.sqrt(squares / dof).tolist(), dof)


# --- transitions --------------------------------------------------------------------------


@dc.dataclass(frozen=True)
class Transition:
    """One stiffness transition the FSM made in a run.

    Attributes:
        segment: 1 or 2.
        to_flexible: melt (True) or solidify (False).
        start_s: when the FSM entered MELTING (SOLIDIFYING).
        start_degC: the reading then.
        duration_s: from then to FLEXIBLE (RIGID).
    """

    segment: int
    to_flexible: bool
    start_s: float
    start_degC: float
    duration_s: float


def measured_transitions(run: RunData) -> list[Transition]:
    """Every complete melt and solidify of the run, from the logged FSM state."""
    out = []
    for j in (0, 1):
        state = run.fsm_state[:, j].astype(int)
        for k in range(1, len(state)):
            if state[k] == state[k - 1] or state[k] not in (FsmState.MELTING, FsmState.SOLIDIFYING):
                continue
            goal = FsmState.FLEXIBLE if state[k] == FsmState.MELTING else FsmState.RIGID
            for m in range(k + 1, len(state)):
                if state[m] != state[k]:
                    if state[m] == goal:
                        out.append(
                            Transition(
                                j + 1,
                                goal == FsmState.FLEXIBLE,
                                float(run.time_s[k]),
                                float(run.sensor_degC[k, j]),
                                float(run.time_s[m] - run.time_s[k]),
                            )
                        )
                    break
    return out


def predicted_transitions_s(run: RunData, params: Params) -> list[tuple[Transition, float]]:
    """Every transition of a run beside the duration a model predicts for it.

    The model is replayed under the run's logged duty from the run's start (the alloy at its
    first reading, solid below the melting point: the run's own transitions are not used to
    find its start) to the instant the FSM started the transition; from the model's state
    there, ``thermal.sensor_crossing_s`` gives the time the thermistor takes to reach the
    threshold at the FSM's melt duty (or with the heater off).

    Args:
        run: the run (its thresholds and ambient from its scenario).
        params: the model to judge (its ``thermal.segments``).
    """
    fsm, th = run.params.fsm, run.params.thermal
    out = []
    for transition in measured_transitions(run):
        j = transition.segment - 1
        seg = params.thermal.segments[j]
        start = int(np.searchsorted(run.time_s, transition.start_s))
        time_s = run.time_s[: start + 1]
        sensor, enthalpy = replay(
            seg,
            th,
            time_s,
            duty_in_effect(run)[:start, j],
            run.sensor_degC[0, j],
            _start_enthalpy_J(seg, th, run.sensor_degC[0, j]),
        )
        if transition.to_flexible:
            duration = thermal.sensor_crossing_s(
                seg,
                th,
                enthalpy[-1],
                sensor[-1],
                fsm.melt_duty,
                fsm.melt_threshold_degC,
                rising=True,
            )
        else:
            duration = thermal.sensor_crossing_s(
                seg, th, enthalpy[-1], sensor[-1], 0.0, fsm.solidify_threshold_degC, rising=False
            )
        out.append((transition, duration))
    return out


# --- the whole calibration ----------------------------------------------------------------


@dc.dataclass
class Calibration:
    """The result of ``calibrate``.

    Attributes:
        runs: the runs fitted.
        nominal: the parameters they were made with (the first run's).
        segments: the thermal fit of segment 1 and segment 2.
        gains: the actuation gains.
        mocap: the motion-capture scatter.
    """

    runs: list[RunData]
    nominal: Params
    segments: list[SegmentFit]
    gains: GainFit
    mocap: MocapNoiseFit

    def params(self) -> Params:
        """The nominal parameters with the calibration applied (what the overlay gives)."""
        out = copy.deepcopy(self.nominal)
        out.thermal.segments = [copy.deepcopy(s.params) for s in self.segments]
        out.robot.efficiency.rigid = list(self.gains.rigid)
        out.robot.efficiency.soft = list(self.gains.soft)
        cal = out.calibration
        cal.runs = [str(r.folder) for r in self.runs]
        cal.rigid_gains = [
            g if f else None for g, f in zip(self.gains.rigid, self.gains.rigid_fitted)
        ]
        cal.soft_gains = [g if f else None for g, f in zip(self.gains.soft, self.gains.soft_fitted)]
        if self.mocap.samples:
            cal.mocap_position_std_m = self.mocap.position_std_m
            cal.mocap_heading_std_rad = self.mocap.heading_std_rad
            cal.mocap_curvature_std_per_m = self.mocap.curvature_std_per_m
        return out

    def overlay(self) -> dict:
        """The ``params:`` mapping of the calibrated fields (plain YAML values)."""
        from twosr_drake.yaml_io import to_plain

        p = self.params()
        return {
            "thermal": {"segments": to_plain(p.thermal.segments)},
            "robot": {"efficiency": to_plain(p.robot.efficiency)},
            "calibration": to_plain(p.calibration),
        }

    def residual_lines(self) -> list[str]:
        """One line per run and quantity: the fit residual, fitted against nominal."""
        lines = []
        for i, run in enumerate(self.runs):
            if run.distorted:
                gap = run.longest_reading_gap_s()
                lines.append(
                    f"{run.name}: WARNING: no new reading for {gap:.2f} s: the host fell "
                    "behind real time (or the link stalled); this run's fit is unreliable"
                )
            for fit in self.segments:
                tag = "" if fit.fitted else " (not heated in any run: nominal kept)"
                lines.append(
                    f"{run.name}: segment {fit.segment} temperature RMS "
                    f"{fit.rms_K[i]:.3f} K (nominal {fit.nominal_rms_K[i]:.3f} K){tag}"
                )
            pos, head, curv = self.gains.pose_rms[i]
            npos, nhead, ncurv = self.gains.nominal_pose_rms[i]
            if math.isnan(pos):
                lines.append(f"{run.name}: pose: the wheels never turned")
            else:
                lines.append(
                    f"{run.name}: pose step RMS {1e3 * pos:.2f} mm, {head:.4f} rad, "
                    f"{curv:.3f} 1/m (nominal gains {1e3 * npos:.2f} mm, {nhead:.4f} rad, "
                    f"{ncurv:.3f} 1/m)"
                )
        return lines

    def summary_lines(self) -> list[str]:
        """The fitted values, one line per group."""
        lines = []
        for fit in self.segments:
            if not fit.fitted:
                lines.append(f"segment {fit.segment}: not heated in any run: nominal kept")
                continue
            parts = [
                f"{name} {getattr(fit.params, name):.4g} (nominal {getattr(fit.nominal, name):.4g}, "
                f"+-{100 * err:.1f} %)"
                for name, err in zip(THERMAL_FIELDS, fit.relative_std)
            ]
            lines.append(f"segment {fit.segment}: " + ", ".join(parts))
        names = ["v_x", "v_y", "omega", "v1", "v2"]
        gains = self.gains.rigid + self.gains.soft
        flags = self.gains.rigid_fitted + self.gains.soft_fitted
        lines.append(
            "actuation gains: "
            + ", ".join(
                f"{n} {g:.3f}"
                + (f" (+-{100 * e:.1f} %)" if f else " (not exercised: nominal kept)")
                for n, g, f, e in zip(names, gains, flags, self.gains.relative_std)
            )
        )
        if self.mocap.samples:
            lines.append(
                f"motion capture: {1e3 * self.mocap.position_std_m:.3f} mm, "
                f"{self.mocap.heading_std_rad:.4f} rad, {self.mocap.curvature_std_per_m:.3f} 1/m "
                f"(std over {self.mocap.samples} still samples)"
            )
        else:
            lines.append("motion capture: the robot never stood still: not measured")
        return lines


def calibrate(folders: Sequence[str | Path]) -> Calibration:
    """Fit one robot's parameters to its ``twosr run`` folders (see the module doc)."""
    runs = [read_run(f) for f in folders]
    nominal = runs[0].params
    mocap = fit_mocap_noise(runs)
    segments = [fit_segment_thermal(runs, s, nominal.thermal.segments[s - 1]) for s in (1, 2)]
    noise_std = [s if math.isfinite(s) and s > 0 else 1.0 for s in mocap.std]
    gains = fit_actuation_gains(runs, nominal, noise_std)
    return Calibration(runs=runs, nominal=nominal, segments=segments, gains=gains, mocap=mocap)


def write_overlay(calibration: Calibration, path: str | Path) -> Path:
    """Write the scenario overlay ``params: {...}`` (for ``--overrides FILE`` or pasting into a
    scenario's ``params:``)."""
    import yaml

    path = Path(path)
    names = ", ".join(r.name for r in calibration.runs)
    header = (
        f"# twosr calibrate: this robot's parameters fitted to {len(calibration.runs)} "
        f"run(s): {names}\n# Use: twosr simulate SCENARIO --overrides {path.name}, or "
        "paste the params: block into a scenario.\n"
    )
    path.write_text(header + yaml.safe_dump({"params": calibration.overlay()}, sort_keys=False))
    return path


def plot_residuals(calibration: Calibration, path: str | Path) -> Path:
    """One row per run: measured and modelled readings (fitted and nominal) of each segment,
    and the measured against the fitted one-interval motion."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    runs = calibration.runs
    fig, axes = plt.subplots(len(runs), 2, figsize=(12, 3.2 * len(runs)), squeeze=False)
    robot = calibration.nominal.robot
    gains = np.r_[calibration.gains.rigid, calibration.gains.soft]
    for i, run in enumerate(runs):
        ax = axes[i, 0]
        for fit in calibration.segments:
            j = fit.segment - 1
            fresh = fresh_readings(run, j)
            ax.plot(
                run.time_s[fresh],
                run.sensor_degC[fresh, j],
                ".",
                ms=2,
                label=f"segment {fit.segment} measured",
            )
            if not fit.fitted:
                continue
            for seg, start, style, label in (
                (fit.params, fit.start_J[i], "-", f"fitted (RMS {fit.rms_K[i]:.2f} K)"),
                (
                    fit.nominal,
                    fit.nominal_start_J[i],
                    "--",
                    f"nominal (RMS {fit.nominal_rms_K[i]:.2f} K)",
                ),
            ):
                model, _ = replay(
                    seg,
                    run.params.thermal,
                    run.time_s,
                    duty_in_effect(run)[:, j],
                    run.sensor_degC[0, j],
                    start,
                )
                ax.plot(run.time_s, model, style, lw=1, label=f"segment {fit.segment} {label}")
        ax.set_title(f"{run.name}: thermistor")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("°C")
        ax.legend(fontsize=7)
        ax = axes[i, 1]
        for n, stretch in enumerate(_stretches(run, robot)):
            cols = _stretch_columns(run, stretch, calibration.gains.latency_s)
            predicted = np.einsum("kij,j->ki", cols, gains)
            t = run.time_s[stretch.rows]
            moved = stretch.measured[:, :2] - stretch.start[:2]
            ax.plot(
                t,
                1e3 * np.hypot(*moved.T),
                ".",
                ms=3,
                color="C0",
                label="measured" if n == 0 else None,
            )
            ax.plot(
                t,
                1e3 * np.hypot(*predicted[:, :2].T),
                "-",
                lw=1,
                color="C1",
                label="fitted gains" if n == 0 else None,
            )
        ax.set_ylabel("distance from the stretch's start (mm)")
        ax.set_title(f"{run.name}: driving stretches")
        ax.set_xlabel("time (s)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
