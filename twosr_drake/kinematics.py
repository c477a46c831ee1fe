"""Hybrid kinematics of the 2SR robot (paper section 3.1, eq. 1-9): q_dot = J(q, s) u.

q = [x, y, theta, kappa1, kappa2], u = [v_x, v_y, omega, v1, v2]: rigid body-frame velocities
and the soft velocities of the head (v1) and tail (v2) LU along their cardioids. s = (s1, s2),
1 where a segment is flexible.

Curvature rates follow the cardioid rate law of eq. 3-4 (K_n) with the mask of eq. 9. The pose
rows of the soft modes are NOT the public code's (its x, y rows miss the 1/rho factor of eq. 7
and its tail column turns the wrong way): they are derived from the exact arc geometry by
holding the stationary LU's segment end (position and heading) fixed while the curvature
changes at the rate law, which is what paper section 3.1.2 describes for each cardioid:

- head end E1 fixed (heading alpha = theta - kappa1 L): {B} = E1 + L R(alpha) [S, C](kappa1 L),
  so d{B}/dkappa1 = L^2 R(alpha) [S', C'](kappa1 L) and theta_dot = +L kappa1_dot;
- tail end E2 fixed (beta = theta + kappa2 L): {B} = E2 - L R(beta) [S, -C](kappa2 L),
  so d{B}/dkappa2 = -L^2 R(beta) [S', -C'](kappa2 L) and theta_dot = -L kappa2_dot.

(The paper's text "Delta theta_b = (-1)^i Delta kappa_i l" has the sign wrong for i = 1; the LU
orientations theta -+ kappa_i L are right and are what is used.)

Wheel speeds come from the velocity of each wheel's contact point under q_dot (exact geometry),
projected on its drive direction: no fixed 20 % ratio for the second wheel.

Scalar types: ``jacobian``, ``wheel_map``, ``wheel_velocities`` and ``applied_command`` work on
float arrays and on dtype=object arrays of Drake's ``AutoDiffXd`` or ``symbolic.Expression``
(so the plant converts with ``ToAutoDiffXd()`` / ``ToSymbolic()``, and ``Linearize`` and the
nonlinear MPC use the same J). Float input takes the exact arc functions of
``twosr_drake.geometry``; the other types take their Taylor polynomials (``_ARC_TERMS`` terms,
error below 1e-12 for |phi| <= pi/2, the chain's bending limit), which are smooth and need no
branch at phi = 0; the chain-stop test of ``applied_command`` becomes ``if_then_else``.
"""

from __future__ import annotations

import enum
import math

import numpy as np
from numpy.typing import ArrayLike

from twosr_drake.geometry import (
    SIGMA,
    arc_c,
    arc_c_prime,
    arc_s,
    arc_s_prime,
    arc_terms,
    rot,
)
from twosr_drake.params import RobotParams

_ARC_TERMS = 9
"""Terms of the arc-function polynomials for non-float scalars (error < 1e-12 at |phi| <= pi/2)."""


def _as_array(q) -> np.ndarray:
    """q as a float array, or as the object array of AutoDiffXd / Expression it is."""
    q = np.asarray(q)
    if q.dtype != object:
        return q.astype(float)
    from pydrake.symbolic import Expression, Variable

    # Variables (e.g. MathematicalProgram decision variables) become Expressions.
    return np.array(
        [Expression(v) if isinstance(v, Variable) else v for v in q.flat], dtype=object
    ).reshape(q.shape)


def _is_symbolic(values: np.ndarray) -> bool:
    if values.dtype != object:
        return False
    from pydrake.symbolic import Expression

    return any(isinstance(v, Expression) for v in values.flat)


def _zeros(shape, like: np.ndarray) -> np.ndarray:
    return np.zeros(shape) if like.dtype != object else np.full(shape, 0.0, dtype=object)


def _horner(coefficients, x):
    """sum_n coefficients[n] x^n by Horner's rule (few operations on an Expression)."""
    total = coefficients[-1]
    for c in reversed(coefficients[:-1]):
        total = total * x + c
    return total


_F = math.factorial
_S_COEFFS = [(-1) ** n / _F(2 * n + 1) for n in range(_ARC_TERMS)]
_C_COEFFS = [(-1) ** n / _F(2 * n + 2) for n in range(_ARC_TERMS)]
_S_PRIME_COEFFS = [(-1) ** n * 2 * n / _F(2 * n + 1) for n in range(1, _ARC_TERMS)]
_C_PRIME_COEFFS = [(-1) ** n * (2 * n + 1) / _F(2 * n + 2) for n in range(_ARC_TERMS)]


def _arc_functions(phi, exact: bool):
    """S, C, S', C' of ``twosr_drake.geometry`` at phi; their Taylor polynomials in phi^2
    (S = sum (-1)^n phi^2n / (2n+1)!, C = phi sum (-1)^n phi^2n / (2n+2)!, and their
    derivatives) when not ``exact``."""
    if exact:
        if isinstance(phi, float):  # np.float64 too: a scalar, no array overhead
            return arc_terms(phi)
        return arc_s(phi), arc_c(phi), arc_s_prime(phi), arc_c_prime(phi)
    p2 = phi * phi
    return (
        _horner(_S_COEFFS, p2),
        phi * _horner(_C_COEFFS, p2),
        phi * _horner(_S_PRIME_COEFFS, p2),
        _horner(_C_PRIME_COEFFS, p2),
    )


class StiffnessMode(enum.IntEnum):
    """The four stiffness modes s = (s1, s2); the value is s1 + 2 s2."""

    RIGID = 0  # "00"
    HEAD_SOFT = 1  # "10": segment 1 flexible
    TAIL_SOFT = 2  # "01": segment 2 flexible
    BOTH_SOFT = 3  # "11"

    @property
    def label(self) -> str:
        return f"{int(self) & 1}{int(self) >> 1}"

    @property
    def stiffness(self) -> tuple[int, int]:
        return int(self) & 1, int(self) >> 1

    @classmethod
    def from_stiffness(cls, s) -> StiffnessMode:
        """Mode of a stiffness vector [s1, s2]; an entry > 0.5 counts as flexible."""
        if isinstance(s, StiffnessMode):
            return s
        if isinstance(s, str):
            if s not in ("00", "10", "01", "11"):
                raise ValueError(f"stiffness mode must be one of 00, 10, 01, 11, got {s!r}")
            return cls(int(s[0]) + 2 * int(s[1]))
        if isinstance(s, (int, np.integer)):
            return cls(int(s))
        s1, s2 = (float(v) > 0.5 for v in s)
        return cls(int(s1) + 2 * int(s2))


def cardioid_phi(kappa, n: int, params: RobotParams):
    """Rolling angle phi_n(kappa) on cardioid n (1, 2 or 3), paper eq. 3."""
    c = params.cardioids[n - 1]
    return c.phi_min_rad + c.delta_phi_rad * (0.5 - kappa * params.segment_length_m / np.pi)


def cardioid_rho(kappa, n: int, params: RobotParams):
    """Cardioid radius rho_n = 2 r_n (1 - cos phi_n(kappa)), paper eq. 2."""
    return 2.0 * params.cardioids[n - 1].r_m * (1.0 - np.cos(cardioid_phi(kappa, n, params)))


def curvature_rate_gain(kappa, n: int, params: RobotParams):
    """K_n(kappa) = pi / (L Delta phi_n rho_n(kappa)) (1/m^2): curvature rate per LU speed, eq. 4."""
    c = params.cardioids[n - 1]
    return np.pi / (params.segment_length_m * c.delta_phi_rad * cardioid_rho(kappa, n, params))


def _head_fixed_column(q, kappa1_rate: float, params: RobotParams) -> np.ndarray:
    """q_dot per unit speed when the head LU stands still and kappa1 changes at kappa1_rate."""
    length = params.segment_length_m
    phi = q[3] * length
    alpha = q[2] - phi
    _, _, s_prime, c_prime = _arc_functions(phi, q.dtype != object)
    col = _zeros(5, q)
    col[:2] = length**2 * rot(alpha) @ np.array([s_prime, c_prime]) * kappa1_rate
    col[2] = length * kappa1_rate
    col[3] = kappa1_rate
    return col


def _tail_fixed_column(q, kappa2_rate: float, params: RobotParams) -> np.ndarray:
    """q_dot per unit speed when the tail LU stands still and kappa2 changes at kappa2_rate."""
    length = params.segment_length_m
    phi = q[4] * length
    beta = q[2] + phi
    _, _, s_prime, c_prime = _arc_functions(phi, q.dtype != object)
    col = _zeros(5, q)
    col[:2] = -(length**2) * rot(beta) @ np.array([s_prime, -c_prime]) * kappa2_rate
    col[2] = -length * kappa2_rate
    col[4] = kappa2_rate
    return col


def jacobian(q: ArrayLike, s, params: RobotParams | None = None) -> np.ndarray:
    """The 5x5 hybrid Jacobian J(q, s) of paper eq. 9, q_dot = J u.

    Args:
        q: configuration [x, y, theta, kappa1, kappa2].
        s: stiffness [s1, s2], a StiffnessMode, or a label "00"/"10"/"01"/"11".
        params: robot parameters.
    """
    params = params if params is not None else RobotParams()
    q = _as_array(q)
    mode = StiffnessMode.from_stiffness(s)
    k1, k2 = q[3], q[4]
    jac = _zeros((5, 5), q)
    if mode == StiffnessMode.RIGID:
        # eq. 1: body-frame twist rotated into the world; curvatures frozen.
        jac[:2, :2] = rot(q[2])
        jac[2, 2] = 1.0
    elif mode == StiffnessMode.HEAD_SOFT:
        # v1: cardioid 1, the head LU bends segment 1 around a still body frame.
        jac[3, 3] = -curvature_rate_gain(k1, 1, params)
        # v2: cardioid 2, the tail LU drags the body around the still head LU.
        jac[:, 4] = _head_fixed_column(q, curvature_rate_gain(k1, 2, params), params)
    elif mode == StiffnessMode.TAIL_SOFT:
        jac[4, 4] = curvature_rate_gain(k2, 1, params)
        jac[:, 3] = _tail_fixed_column(q, -curvature_rate_gain(k2, 2, params), params)
    else:
        # cardioid 3: v1 moves the head LU around the still tail, v2 the tail around the head;
        # both curvatures change, each at K_3 of its own curvature.
        jac[:, 3] = _tail_fixed_column(q, -curvature_rate_gain(k2, 3, params), params)
        jac[3, 3] = -curvature_rate_gain(k1, 3, params)
        jac[:, 4] = _head_fixed_column(q, curvature_rate_gain(k1, 3, params), params)
        jac[4, 4] = curvature_rate_gain(k2, 3, params)
    return jac


def wheel_drive_jacobian(q: ArrayLike, params: RobotParams | None = None) -> np.ndarray:
    """d(wheel contact points)/dq projected on each wheel's drive direction, shape (4, 5), for
    [head w1, head w2, tail w1, tail w2]: row i times q_dot is wheel i's rolling speed (m/s).

    Wheel i sits on the LU at the end of segment j: its point is the segment end plus the
    connector, corner and wheel offsets turned by the end heading theta + sigma_j kappa_j L, so
    d(point)/dq = d(end)/dq + (d offset/d heading) (d heading/dq) with d heading/dq = e_theta +
    sigma_j L e_kappa_j; its drive direction is t(end heading + drive_angle_offsets_rad[i]).
    Written on scalars (float, AutoDiffXd or Expression): the array form spent ~0.3 ms per
    call on numpy overhead, and the log samples the plant's wheel_velocities every control period.
    """
    params = params if params is not None else RobotParams()
    q = _as_array(q)
    exact = q.dtype != object
    cos, sin = (math.cos, math.sin) if exact else (np.cos, np.sin)
    length, c_len, half_a = params.segment_length_m, params.connector_length_m, params.lu_side_m / 2
    wheels_local = [params.head_wheels_m, params.tail_wheels_m]
    ct, st = cos(q[2]), sin(q[2])
    along = _zeros((4, 5), q)
    for j in (1, 2):
        sigma = SIGMA[j - 1]
        s_arc, c_arc, s_prime, c_prime = _arc_functions(sigma * q[2 + j] * length, exact)
        # d(segment end)/dtheta = R(theta + pi/2) sigma L [S, C]; /dkappa_j = R(theta) L^2 [S', C']
        end_theta = (
            sigma * length * (-st * s_arc - ct * c_arc),
            sigma * length * (ct * s_arc - st * c_arc),
        )
        end_kappa = (
            length**2 * (ct * s_prime - st * c_prime),
            length**2 * (st * s_prime + ct * c_prime),
        )
        heading = _end_heading(q, j, params)
        ch, sh = cos(heading), sin(heading)
        # d/dheading of the connector and corner offsets, sigma c n + a/2 (sigma n + t) (geometry)
        offset = (
            sigma * c_len * -sh + half_a * (sigma * -sh + ch),
            sigma * c_len * ch + half_a * (sigma * ch + sh),
        )
        for k in range(2):
            i = 2 * (j - 1) + k
            wx, wy = wheels_local[j - 1][k]
            # d/dheading of the wheel's offset in the LU frame: R(heading + pi/2) w
            vx, vy = offset[0] - sh * wx - ch * wy, offset[1] + ch * wx - sh * wy
            drive = heading + params.drive_angle_offsets_rad[i]
            dx, dy = cos(drive), sin(drive)
            turning = dx * vx + dy * vy
            along[i, 0], along[i, 1] = dx, dy
            along[i, 2] = dx * end_theta[0] + dy * end_theta[1] + turning
            along[i, 2 + j] = dx * end_kappa[0] + dy * end_kappa[1] + sigma * length * turning
    return along


def _end_heading(q, segment: int, params: RobotParams):
    """theta_jE = theta + sigma_j kappa_j L, the heading of segment j's end (and its LU)."""
    return q[2] + SIGMA[segment - 1] * q[2 + segment] * params.segment_length_m


def wheel_map(
    q: ArrayLike, s, params: RobotParams | None = None, *, jac: np.ndarray | None = None
) -> np.ndarray:
    """The 4x5 map W(q, s) from u to wheel angular velocities (rad/s): w = W u.

    ``jac``, when given, is J(q, s) already evaluated (it saves recomputing it).
    """
    params = params if params is not None else RobotParams()
    jac = jacobian(q, s, params) if jac is None else jac
    return wheel_drive_jacobian(q, params) @ jac / params.wheel_radius_m


def wheel_velocities(
    q: ArrayLike, s, u: ArrayLike, params: RobotParams | None = None
) -> np.ndarray:
    """Wheel angular velocities [head w1, head w2, tail w1, tail w2] (rad/s) for command u."""
    u = _as_array(u)
    return wheel_map(q, s, params) @ u


def applied_command(
    q: ArrayLike,
    s,
    u: ArrayLike,
    params: RobotParams | None = None,
    *,
    jac: np.ndarray | None = None,
    gains=None,
) -> np.ndarray:
    """The velocity the robot actually realizes for command u in mode s.

    Scales u by the actuator gains (``gains``, 5 values; default ``params.efficiency``) and
    drops a soft input whose motion would push a curvature past the cable-chain limit
    +-pi/(2L): the chain is at its stop, so the LU cannot travel further along its cardioid
    (and the pose coupled to it does not move either).
    """
    params = params if params is not None else RobotParams()
    q = _as_array(q)
    eff = params.efficiency
    gains = np.r_[eff.rigid, eff.soft] if gains is None else np.asarray(gains)
    u = _as_array(u)
    applied = u * gains
    jac = jacobian(q, s, params) if jac is None else jac
    limit = params.curvature_limit_per_m
    symbolic = _is_symbolic(q) or _is_symbolic(applied)
    if symbolic:
        applied = applied.astype(object)
    for k in (3, 4):
        rates = jac[3:5, k] * applied[k]
        if symbolic:
            from pydrake.symbolic import if_then_else, logical_and, logical_or

            stops = [
                logical_or(
                    logical_and(q[3 + i] >= limit, rates[i] > 0),
                    logical_and(q[3 + i] <= -limit, rates[i] < 0),
                )
                for i in (0, 1)
            ]
            applied[k] = if_then_else(logical_or(*stops), 0.0, applied[k])
            continue
        blocked = [
            (q[3 + i] >= limit and rates[i] > 0) or (q[3 + i] <= -limit and rates[i] < 0)
            for i in (0, 1)
        ]
        if any(blocked):
            applied[k] = 0.0 * applied[k]  # keeps an AutoDiffXd an AutoDiffXd
    return applied
