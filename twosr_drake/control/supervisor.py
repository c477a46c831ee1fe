"""The Motion & Morphology supervisor of paper section 3.2.

Rigid by default. A segment is softened only when its curvature error exceeds dkappa_min; the
wheels are held while any stiffness transition is pending; the soft MPC shapes; a segment is
solidified once its shape is within tolerance; then the rigid MPC drives to the pose. Per
waypoint: heat -> shape -> cool (stationary) -> move.

Stiffness requests per segment: -1 solidify, 0 keep, +1 melt (the FSM's encoding). The
supervisor keeps a desired stiffness and sends the sign of (desired - believed), so a request
stays on until the FSM reports the new stiffness and is 0 once it does.

Which segments to soften when both need shaping is ``ControlParams.shape_strategy``:
- "sequential": the one with the larger error, shaped and solidified, then the other.
- "pipelined": as sequential, but the second segment melts while the first solidifies.
- "simultaneous": both at once in mode 11. Mode 11 has one shape input (v2 - v1), so from a
  shape (k1, k2) it reaches only the curve G(k1) - G(k2) = const (``mode11_curvature_pair``);
  when it stalls, the segments within dkappa_min solidify and the rest continue one by one.
- "auto": mode 11 when that curve passes within shape_tolerance_per_m of the target, else
  "pipelined" (a segment mode 11 leaves within dkappa_min but past the shape tolerance would
  stay off by up to dkappa_min: no later step reshapes it, the measured rest shape error was
  1.4 1/m against the 1.0 tolerance).
A stalled mode 11 keeps the segments within shape_tolerance_per_m and continues with the rest.

A shaping phase is judged on a curvature estimate, not on one sample: with a noisy curvature
measurement (ControlParams.curvature_measurement_std_per_m, the noisy twin's 0.5 1/m) a single
sample of a segment still bending fast toward its target falls inside the tolerance early, and
the segment solidifies where it is (measured on TUNING tight_field(1004, "bay"): solidified
1.68 1/m short of its target on a sample 1.1 1/m above the truth). The configuration the
supervisor gets carries the controllers' one curvature estimate, with its standard deviation
(twosr_drake.control.estimate, systems/curvature_estimator.py; the MPC acts on the same one). A
segment counts as shaped when the estimate is within ``shape_estimate_band`` of its target
(half the tolerance with the twin's noise) and ESTIMATE_SIGMAS of its standard deviation
within the whole tolerance; an estimate within the band but not yet that sure holds the wheels
(the phase stays SHAPE, the stall clock stopped) until more samples of the still shape decide
it. With no measurement noise the band is the whole tolerance and the deviation 0: every
sample is judged alone, as before.
benchmarks/soften_strategy.py measures the time to target of each.
"""

from __future__ import annotations

import dataclasses as dc
import enum
import math

import numpy as np
from scipy.optimize import brentq

from twosr_drake.geometry import wrap_angle
from twosr_drake.kinematics import cardioid_phi
from twosr_drake.params import ControlParams, RobotParams

ESTIMATE_SIGMAS = 2.0
"""Standard deviations of the curvature estimate kept inside the shape tolerance (one-sided
97.7 % that the true curvature is within the tolerance when the estimate is within the band)."""


def shape_estimate_gain(std_per_m: float, tolerance_per_m: float) -> float:
    """Gain of a first-order curvature filter precise enough to judge a shape on
    (``shape_estimate_band`` is its stationary spread's room in the tolerance).

    The filter x <- x + a (z - x) on samples of standard deviation s has the stationary
    standard deviation s sqrt(a / (2 - a)); a is chosen so that ESTIMATE_SIGMAS of it are half
    of ``tolerance_per_m``, and is 1 (each sample alone) when the samples are that precise.
    """
    if std_per_m <= 0.0:
        return 1.0
    ratio = (tolerance_per_m / (2.0 * ESTIMATE_SIGMAS * std_per_m)) ** 2
    return min(1.0, 2.0 * ratio / (1.0 + ratio))


def shape_estimate_band(std_per_m: float, tolerance_per_m: float) -> float:
    """The estimate's curvature error below which a segment can count as shaped: the tolerance
    less ESTIMATE_SIGMAS stationary standard deviations of ``shape_estimate_gain``'s filter
    (half the tolerance when the noise needs a filter, the whole tolerance without noise)."""
    gain = shape_estimate_gain(std_per_m, tolerance_per_m)
    return tolerance_per_m - ESTIMATE_SIGMAS * std_per_m * math.sqrt(gain / (2.0 - gain))


class Phase(enum.IntEnum):
    """What the supervisor is doing; the value is its output on the ``phase`` port."""

    MOVE = 0  # rigid, the rigid MPC drives to the pose
    TRANSITION = 1  # a stiffness change is pending: wheels held
    SHAPE = 2  # soft, the soft MPC shapes
    REACHED = 3  # rigid, pose and shape within tolerance


@dc.dataclass
class SupervisorState:
    """What the supervisor remembers between updates.

    Args:
        desired: the stiffness it wants per segment, 0 rigid, 1 flexible.
        anchor_pose: [x, y, theta] held by the soft MPC while shaping (the pose where the
            shaping began; the rigid MPC corrects the pose afterwards).
        best_error: the lowest summed curvature error of the flexible segments in this phase.
        best_time_s: when best_error was last improved by shape_progress_per_m.
    """

    desired: np.ndarray = dc.field(default_factory=lambda: np.zeros(2))
    anchor_pose: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    best_error: float = math.inf
    best_time_s: float = 0.0

    def to_vector(self) -> np.ndarray:
        return np.r_[self.desired, self.anchor_pose, self.best_error, self.best_time_s]

    @classmethod
    def from_vector(cls, v) -> SupervisorState:
        v = np.asarray(v, float)
        return cls(v[0:2].copy(), v[2:5].copy(), float(v[5]), float(v[6]))


@dc.dataclass
class SupervisorCommand:
    """One update's outputs.

    Args:
        stiffness_request: per segment -1 solidify, 0 keep, +1 melt.
        reference: reference configuration for the MPC.
        mode: stiffness [s1, s2] the MPC must use (the believed stiffness).
        hold: the wheels must stay still (a transition is pending or about to start, or a
            shape near its target is being measured at rest).
        target_reached: pose within the position and angle tolerances and every curvature
            within dkappa_min, with the robot rigid.
        phase: what the supervisor is doing.
    """

    stiffness_request: np.ndarray
    reference: np.ndarray
    mode: np.ndarray
    hold: bool
    target_reached: bool
    phase: Phase


def _mode11_potential(kappa, robot: RobotParams):
    """G(kappa) = integral of dkappa / K_3(kappa), closed form.

    In mode 11 both curvature rates are K_3(kappa_j) (v2 - v1) (paper eq. 9), so
    d G(kappa_j)/dt = v2 - v1 for both segments and G(kappa1) - G(kappa2) never changes.
    With phi(kappa) = phi_min + dphi (1/2 - kappa L / pi), 1/K_3 = (2 r L dphi / pi)(1 - cos phi).
    """
    c = robot.cardioids[2]
    length = robot.segment_length_m
    phi = cardioid_phi(np.asarray(kappa, float), 3, robot)
    scale = 2.0 * c.r_m * length * c.delta_phi_rad / np.pi
    return scale * (np.asarray(kappa, float) + np.pi * np.sin(phi) / (c.delta_phi_rad * length))


def mode11_curvature_pair(kappa_now, kappa1_goal: float, robot: RobotParams) -> float:
    """kappa2 that mode 11 produces when it brings kappa1 from kappa_now[0] to kappa1_goal."""
    limit = robot.curvature_limit_per_m
    invariant = float(
        _mode11_potential(kappa_now[0], robot) - _mode11_potential(kappa_now[1], robot)
    )
    target = float(_mode11_potential(kappa1_goal, robot)) - invariant
    # G is increasing (dG/dkappa = 1/K_3 > 0), so the root is unique; past either end of the
    # range the chain stop clamps kappa2.
    if target <= _mode11_potential(-limit, robot):
        return -limit
    if target >= _mode11_potential(limit, robot):
        return limit
    return float(
        brentq(lambda kappa: float(_mode11_potential(kappa, robot)) - target, -limit, limit)
    )


class Supervisor:
    """The M&M decision logic, a pure function of its memory and the measurements.

    Args:
        robot: robot parameters (curvature limit).
        control: tolerances, dkappa_min and the shape strategy.
    """

    def __init__(self, robot: RobotParams, control: ControlParams):
        self.robot = robot
        self.control = control

    def initial_state(self) -> SupervisorState:
        return SupervisorState()

    def goal_curvatures(self, goal) -> np.ndarray:
        """The goal's curvatures inside the chain's limits (beyond them no mode can go)."""
        limit = self.robot.curvature_limit_per_m
        return np.clip(np.asarray(goal, float)[3:5], -limit, limit)

    def segments_to_soften(self, q, goal) -> np.ndarray:
        """Desired stiffness when the robot is rigid and some segment needs shaping."""
        c = self.control
        error = np.abs(self.goal_curvatures(goal) - np.asarray(q, float)[3:5])
        needs = error > c.dkappa_min_per_m
        if needs.all():
            both = c.shape_strategy == "simultaneous" or (
                c.shape_strategy == "auto"
                and abs(
                    mode11_curvature_pair(q[3:5], self.goal_curvatures(goal)[0], self.robot)
                    - self.goal_curvatures(goal)[1]
                )
                <= c.shape_tolerance_per_m
            )
            if not both:
                needs = np.arange(2) == int(np.argmax(error))
        return needs.astype(float)

    def step(
        self,
        memory: SupervisorState,
        time_s: float,
        q,
        goal,
        believed,
        in_transition: bool,
        curvature_std=(0.0, 0.0),
    ) -> tuple[SupervisorState, SupervisorCommand]:
        """One update: the new memory and the outputs.

        ``q`` carries the curvature estimate and ``curvature_std`` its standard deviation per
        segment (module docstring; 0, the measurement taken as exact)."""
        c = self.control
        q = np.asarray(q, float)
        curvature_std = np.asarray(curvature_std, float)
        goal = np.asarray(goal, float)
        believed = (np.asarray(believed, float) > 0.5).astype(float)
        kappa_goal = self.goal_curvatures(goal)
        error = np.abs(kappa_goal - q[3:5])
        memory = dc.replace(memory, desired=memory.desired.copy())
        settled = not in_transition and np.array_equal(memory.desired, believed)
        measuring = False

        if settled and believed.any():
            soft = believed > 0.5
            band = shape_estimate_band(c.curvature_measurement_std_per_m, c.shape_tolerance_per_m)
            in_band = bool((error[soft] <= band).all())
            sure = bool(
                (
                    error[soft] + ESTIMATE_SIGMAS * curvature_std[soft] <= c.shape_tolerance_per_m
                ).all()
            )
            # Measuring a still shape is not a stall: its clock stops while the wheels are held
            # (one control period per update) and runs on when shaping resumes. It does not
            # restart: a shape the soft MPC keeps moving about its target on the noise (its
            # pose corrections move it too) stalls after shape_stall_s of shaping, measuring
            # between (TUNING tight_hairpin_1003 noisy, mode 01: 190 s about 17.43 1/m).
            measuring = in_band and not sure
            total = float(error[soft].sum())
            if total < memory.best_error - c.shape_progress_per_m:
                memory.best_error, memory.best_time_s = total, time_s
            elif measuring:
                memory.best_time_s += c.control_period_s
            stalled = time_s - memory.best_time_s > c.shape_stall_s
            if (in_band and sure) or stalled:
                memory.desired = self._after_shaping(error, soft, stalled)
                settled = False
        elif settled and (error > c.dkappa_min_per_m).any():
            memory.desired = self.segments_to_soften(q, goal)
            settled = False

        request = np.sign(memory.desired - believed)
        if not settled:
            # A shaping phase starts when the transition ends: its stall clock starts then.
            memory.best_error, memory.best_time_s = math.inf, time_s
            memory.anchor_pose = q[:3].copy()
            reference = np.r_[memory.anchor_pose, kappa_goal]
            return memory, SupervisorCommand(
                request, reference, believed, True, False, Phase.TRANSITION
            )
        if believed.any():
            reference = np.r_[memory.anchor_pose, kappa_goal]
            return memory, SupervisorCommand(
                request, reference, believed, measuring, False, Phase.SHAPE
            )
        reached = bool(
            np.hypot(*(goal[:2] - q[:2])) <= c.position_tolerance_m
            and abs(wrap_angle(goal[2] - q[2])) <= c.angle_tolerance_rad
            and (error <= c.dkappa_min_per_m).all()
        )
        reference = np.r_[goal[:3], kappa_goal]
        return memory, SupervisorCommand(
            request, reference, believed, False, reached, Phase.REACHED if reached else Phase.MOVE
        )

    def _after_shaping(self, error, soft, stalled: bool) -> np.ndarray:
        """Desired stiffness once a shaping phase is over."""
        c = self.control
        desired = soft.astype(float)
        if not stalled:
            desired[:] = 0.0
        else:
            # Mode 11 cannot reach every shape: keep what is acceptable, continue with the rest.
            acceptable = soft & (error <= c.shape_tolerance_per_m)
            if not acceptable.any() and soft.sum() > 1:
                acceptable = soft & (np.arange(2) != int(np.argmax(np.where(soft, error, -1.0))))
            elif not acceptable.any():
                acceptable = soft
            desired[acceptable] = 0.0
        if c.shape_strategy in ("pipelined", "auto") and not desired.any():
            # Melt the next segment while this one solidifies: both transitions hold the wheels.
            still = (error > c.dkappa_min_per_m) & ~soft
            if still.any():
                desired = still.astype(float)
        return desired
