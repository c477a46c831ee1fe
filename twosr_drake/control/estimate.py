"""The controllers' curvature estimate: one estimate of each segment's curvature, which the
M&M supervisor judges a shape on and the mode-switched MPC acts on (systems/curvature_estimator.py
holds it in the run's context).

Why one estimate for both. With a noisy curvature measurement (the noisy twin's
``mocap_curvature_std_per_m`` 0.5 1/m, ControlParams.curvature_measurement_std_per_m) the soft
MPC is nearly dead-beat on its input: held for the twin's 0.21 s period its command moves the
shape by about twice the curvature error it sees (0.27-0.79 of the error after the twin's soft
gains), so acting on each raw sample it moves the true shape by the noise (measured on TUNING
``tight_field(1001, "hairpin")``: 17.89 -> 17.49 1/m in 0.4 s while the supervisor's estimate
settled; rest error 0.90 1/m). A low-pass filter between the two does not cure it: its lag,
inside that fast loop, overshoots the target by several 1/m (a scalar model of the loop: with
the supervisor's first-order gain at a 0.3 1/m tolerance the rest error grew from 0.30 to
8.5 1/m mean).

So the estimate knows when the shape can have moved. Per segment it is a Kalman filter of a
curvature that stays where it is unless the MPC moves it: the commands since the previous
sample move the curvature by at most what the kinematics say of each input (the robot achieves
a share of each, unknown to the controller), and that bound is the step's process standard
deviation (``commanded_move_per_m``). While the shape moves fast the gain is near 1 and the estimate
follows the samples (no lag); while the wheels are held the process noise is zero and the
estimate is the mean of the samples since it stopped, its variance std^2 / n. The M&M
supervisor holds the wheels while the estimate is near the target but not yet sure of it
(control.supervisor), so it judges a shape at rest, on as many samples as the tolerance needs.

A sample further from the estimate than MOVE_SIGMAS standard deviations of the innovation is
taken as a move the commands do not explain (a segment softer than the FSM believes, bent by
the wheels): the estimate restarts at the sample.

Without measurement noise (std 0) the estimate is the sample itself, bit for bit, and its
variance 0.
"""

from __future__ import annotations

import numpy as np

from twosr_drake.kinematics import jacobian
from twosr_drake.params import RobotParams

MOVE_SIGMAS = 4.0
"""Innovation (in its standard deviations) beyond which a sample restarts the estimate: pure
noise goes that far once in about 16 000 samples (an hour of the twin's loop)."""


def commanded_move_per_m(q, command, mode, period_s: float, robot: RobotParams) -> np.ndarray:
    """(2,) the most each segment's curvature can move under ``command`` (u, 5) held for one
    control period in stiffness ``mode`` at configuration q: each input's own curvature change
    (paper eq. 9) summed in magnitude. The robot achieves an unknown share of each input (the
    noisy twin draws one per LU), so inputs whose changes cancel in the model need not cancel
    on the robot: in mode 11 equal LU speeds move the body, not the modelled shape, and a
    twin with unequal LU gains bent 0.2 1/m in one period so (TUNING tight_field(1001,
    "hairpin"))."""
    jac = np.abs(jacobian(q, mode, robot))
    return (jac @ np.abs(np.asarray(command, float)))[3:5] * period_s


def estimate_update(
    estimate, variance, measured, move_per_m, std_per_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """One sample's update of the curvature estimate (module docstring).

    Args:
        estimate: (2,) the previous estimate (1/m).
        variance: (2,) its variance ((1/m)^2).
        measured: (2,) this sample's curvatures.
        move_per_m: (2,) how far the shape can have moved since the previous sample (the
            process standard deviation, ``commanded_move_per_m`` of the commands in between).
        std_per_m: the measurement's standard deviation.

    Returns:
        The new estimate and its variance; with ``std_per_m`` 0 the sample and 0.
    """
    measured = np.asarray(measured, float)
    if std_per_m <= 0.0:
        return measured.copy(), np.zeros(2)
    predicted = np.asarray(variance, float) + np.asarray(move_per_m, float) ** 2
    innovation_variance = predicted + std_per_m**2
    gain = predicted / innovation_variance
    estimate = np.asarray(estimate, float)
    moved = (measured - estimate) ** 2 > MOVE_SIGMAS**2 * innovation_variance
    gain = np.where(moved, 1.0, gain)
    variance = np.where(moved, std_per_m**2, (1.0 - gain) * predicted)
    return estimate + gain * (measured - estimate), variance
