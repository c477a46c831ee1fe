"""Object transport (paper 5.3): the Bezier reference path and the object-frame MPC.

Reference: a cubic Bezier curve through the scenario's four control points, sampled at
``path_samples`` points; its yaw from central differences, unwrapped.

MPC (grasp_transport spec): error state e = [x, y, yaw] of the object minus the reference
point, world frame, linearised unicycle-like model

    e_{k+1} = A e_k + B u_k,  A = I + dt [[0, 0, -v_ref sin phi], [0, 0, v_ref cos phi], [0, 0, 0]],
    B = dt R(phi)  (R the planar rotation acting on x, y; yaw passes),

phi the reference yaw, u = [heading-speed correction, lateral speed, yaw rate] in the
object's heading frame, over N steps:

    minimize  sum_k u_k' R u_k + sum_{k=1..N-1} e_k' Q e_k + e_N' Q_f e_N
              + sum_k (u_k - u_{k-1})' R_d (u_k - u_{k-1}),  u_{-1} the last command.

The program is built once (one QuadraticCost over the stacked inputs after eliminating the
error states, e = S e_0 + T u) and updated in place each call; OSQP solves it. The output is
the object twist [v_ref + u_0, u_1, omega_ref + u_2] in the object's heading frame: v_ref and
the reference's yaw rate omega_ref along the path are the feed-forward, u the correction (the
spec writes u_2 alone, but its error model's yaw row e_yaw' = u_2 holds for the error only
when the reference's own turning is fed forward; on a straight path they agree).

Robot twist from the object twist through the grasp's rigid offset (the adjoint of the
planar transform): v_r = Ad v_o, Ad = [[R(theta_o - theta_r), [p_y, -p_x]'], [0, 1]], p the
object position in the robot frame.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

from twosr_drake.geometry import rot, wrap_angle
from twosr_drake.kinematics import StiffnessMode, wheel_map
from twosr_drake.params import ControlParams, RobotParams, TransportParams


def bezier_path(control_points, samples: int = 100) -> np.ndarray:
    """(samples, 3) points [x, y, yaw] of the cubic Bezier curve, uniform in its parameter.

    The yaw is the tangent direction from central differences (one-sided at the ends),
    unwrapped so it is continuous along the path.
    """
    p = np.asarray(control_points, dtype=float)
    if p.shape != (4, 2):
        raise ValueError(f"a cubic Bezier needs 4 [x, y] control points, got shape {p.shape}")
    t = np.linspace(0.0, 1.0, samples)[:, None]
    xy = (1 - t) ** 3 * p[0] + 3 * (1 - t) ** 2 * t * p[1] + 3 * (1 - t) * t**2 * p[2] + t**3 * p[3]
    dx, dy = np.gradient(xy[:, 0]), np.gradient(xy[:, 1])
    return np.column_stack([xy, np.unwrap(np.arctan2(dy, dx))])


@dc.dataclass(frozen=True)
class ReferencePath:
    """A sampled path with its cumulative arc length, for projections and look-ahead.

    Fields:
        points: (n, 3) [x, y, yaw].
        arc_length_m: (n,) cumulative length from the first point.
    """

    points: np.ndarray
    arc_length_m: np.ndarray

    @classmethod
    def from_points(cls, points) -> ReferencePath:
        points = np.asarray(points, dtype=float)
        steps = np.hypot(*np.diff(points[:, :2], axis=0).T)
        return cls(points, np.concatenate([[0.0], np.cumsum(steps)]))

    @property
    def length_m(self) -> float:
        return float(self.arc_length_m[-1])

    @property
    def end(self) -> np.ndarray:
        return self.points[-1, :2]

    def project(self, xy) -> tuple[float, float]:
        """(arc length of the closest point, distance to it) of a point onto the polyline."""
        a, b = self.points[:-1, :2], self.points[1:, :2]
        ab = b - a
        lengths2 = np.maximum((ab * ab).sum(axis=1), 1e-18)
        t = np.clip(((np.asarray(xy) - a) * ab).sum(axis=1) / lengths2, 0.0, 1.0)
        closest = a + t[:, None] * ab
        distance = np.hypot(*(closest - xy).T)
        i = int(np.argmin(distance))
        return float(self.arc_length_m[i] + t[i] * np.sqrt(lengths2[i])), float(distance[i])

    def at(self, arc_length_m) -> np.ndarray:
        """[x, y, yaw] interpolated at arc length(s), clamped to the path."""
        s = np.clip(arc_length_m, 0.0, self.length_m)
        return np.stack(
            [np.interp(s, self.arc_length_m, self.points[:, i]) for i in range(3)], axis=-1
        )


def adjoint_robot_twist(object_twist, object_pose, robot_pose) -> np.ndarray:
    """Robot twist [v_x, v_y, omega] in its body frame from the object twist in its frame.

    v_r = Ad v_o with Ad = [[R(theta_o - theta_r), [p_y, -p_x]'], [0, 1]] and p the object's
    position in the robot frame: the robot moves as if rigidly attached to the object.
    """
    v_o = np.asarray(object_twist, dtype=float)
    theta_o, theta_r = float(object_pose[2]), float(robot_pose[2])
    p = rot(-theta_r) @ (np.asarray(object_pose[:2], float) - np.asarray(robot_pose[:2], float))
    ad = np.zeros((3, 3))
    ad[:2, :2] = rot(theta_o - theta_r)
    ad[:2, 2] = [p[1], -p[0]]
    ad[2, 2] = 1.0
    return ad @ v_o


@dc.dataclass
class TransportSolution:
    """One MPC call: the object twist to apply and the call's statistics.

    Fields:
        object_twist: [v_ref + u_0, u_1, omega_ref + u_2] in the object's heading frame,
            omega_ref the reference's yaw rate along the path at v_ref.
        inputs: (N, 3) planned u.
        reference: [x, y, yaw] of the reference point e was taken against.
        success: False when the solver failed (the twist is then v_ref straight ahead).
        solve_time_s: wall time of the update and solve.
    """

    object_twist: np.ndarray
    inputs: np.ndarray
    reference: np.ndarray
    success: bool
    solve_time_s: float


class TransportMpc:
    """The object-frame MPC, one MathematicalProgram built once and updated in place.

    The inputs are bounded by the rigid velocity box (``ControlParams.rigid_velocity_limits``)
    taken for the object: 0 <= v_ref + u_0 <= v_x max (the robot only pushes), |u_1| <= v_y max,
    |u_2| <= omega max; the robot twist is scaled into the exact limits afterwards
    (``limit_rigid_twist``).

    Args:
        params: horizon, weights, look-ahead.
        speed_m_s: v_ref, the commanded object speed along the path.
        velocity_limits: [v_x, v_y, omega] bounds (default ControlParams' rigid ones).
    """

    def __init__(self, params: TransportParams, speed_m_s: float, velocity_limits=None):
        self.params = params
        self.speed_m_s = float(speed_m_s)
        n = params.horizon_steps
        self.n_steps = n
        self.prog = MathematicalProgram()
        self.u_vars = self.prog.NewContinuousVariables(3 * n, "u")
        self._q = [np.diag(params.state_weights)] * (n - 1) + [np.diag(params.terminal_weights)]
        self._r = np.kron(np.eye(n), np.diag(params.input_weights))
        # Rate penalty: D u - [u_prev; 0...] with D the block first-difference matrix.
        d = np.eye(3 * n) - np.eye(3 * n, k=-3)
        self._diff = d
        self._rd = np.kron(np.eye(n), np.diag(params.rate_weights))
        self._cost = self.prog.AddQuadraticCost(
            np.eye(3 * n), np.zeros(3 * n), self.u_vars, is_convex=True
        )
        limits = np.asarray(
            velocity_limits
            if velocity_limits is not None
            else ControlParams().rigid_velocity_limits,
            dtype=float,
        )
        low = np.array([-self.speed_m_s, -limits[1], -limits[2]])
        high = np.array([limits[0] - self.speed_m_s, limits[1], limits[2]])
        self.prog.AddBoundingBoxConstraint(np.tile(low, n), np.tile(high, n), self.u_vars)
        self._solver = OsqpSolver()
        self._options = SolverOptions()
        # The unconstrained optimum is common; OSQP's polish step would only report that.
        self._options.SetOption(self._solver.solver_id(), "polishing", 0)

    def error(self, object_pose, reference) -> np.ndarray:
        """e = object pose - reference point, the yaw difference wrapped."""
        e = np.asarray(object_pose, float) - np.asarray(reference, float)
        e[2] = wrap_angle(e[2])
        return e

    def prediction_matrices(self, phi_ref) -> tuple[np.ndarray, np.ndarray]:
        """S (3N x 3) and T (3N x 3N) with [e_1; ...; e_N] = S e_0 + T u for the references."""
        dt, v = self.params.horizon_dt_s, self.speed_m_s
        n = self.n_steps
        s_mat = np.zeros((3 * n, 3))
        t_mat = np.zeros((3 * n, 3 * n))
        prev = np.eye(3)
        blocks: list[np.ndarray] = []
        for k in range(n):
            phi = phi_ref[k]
            a = np.eye(3)
            a[0, 2] = -dt * v * np.sin(phi)
            a[1, 2] = dt * v * np.cos(phi)
            b = np.eye(3) * dt
            b[:2, :2] = dt * rot(phi)
            prev = a @ prev
            s_mat[3 * k : 3 * k + 3] = prev
            blocks = [a @ blk for blk in blocks] + [b]
            for j, blk in enumerate(blocks):
                t_mat[3 * k : 3 * k + 3, 3 * j : 3 * j + 3] = blk
        return s_mat, t_mat

    def solve(self, object_pose, path: ReferencePath, u_prev=None) -> TransportSolution:
        """The object twist that brings the object onto the path at v_ref."""
        clock = time.perf_counter()
        p = self.params
        n = self.n_steps
        u_prev = np.zeros(3) if u_prev is None else np.asarray(u_prev, float)
        s0, _ = path.project(np.asarray(object_pose[:2], float))
        s_ref = s0 + p.lookahead_m + self.speed_m_s * p.horizon_dt_s * np.arange(n + 1)
        refs = path.at(s_ref)
        # Keep the reference yaw within pi of the object's so the wrapped error is small.
        refs[:, 2] = object_pose[2] + wrap_angle(refs[:, 2] - object_pose[2])
        e0 = self.error(object_pose, refs[0])
        # The linearisation at step k uses the reference yaw of that step; the reference
        # moves on at v_ref, so the error dynamics see each step's own phi.
        s_mat, t_mat = self.prediction_matrices(refs[:-1, 2])
        q_big = np.zeros((3 * n, 3 * n))
        for k in range(n):
            q_big[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = self._q[k]
        free = s_mat @ e0
        anchor = np.zeros(3 * n)
        anchor[:3] = u_prev
        hessian = 2.0 * (t_mat.T @ q_big @ t_mat + self._r + self._diff.T @ self._rd @ self._diff)
        gradient = 2.0 * (t_mat.T @ q_big @ free - self._diff.T @ self._rd @ anchor)
        self._cost.evaluator().UpdateCoefficients(hessian, gradient, is_convex=True)
        # Warm start from the last command held over the horizon (kept in the caller's
        # context, not on this object).
        result = self._solver.Solve(self.prog, np.tile(u_prev, n), self._options)
        ok = result.is_success()
        u = result.GetSolution(self.u_vars) if ok else np.zeros(3 * n)
        inputs = u.reshape(n, 3)
        # The reference turns along the path: its yaw rate is the feed-forward of the object's
        # yaw rate, as v_ref is of its speed (the error model's yaw row, e_yaw' = omega -
        # omega_ref, holds only with u_2 = omega - omega_ref).
        yaw_rate_ref = (refs[1, 2] - refs[0, 2]) / p.horizon_dt_s
        twist = np.array([self.speed_m_s + inputs[0, 0], inputs[0, 1], yaw_rate_ref + inputs[0, 2]])
        return TransportSolution(twist, inputs, refs[0], ok, time.perf_counter() - clock)


def limit_rigid_twist(u, q, robot: RobotParams, control: ControlParams) -> np.ndarray:
    """The rigid twist [v_x, v_y, omega] scaled down (direction kept) into the velocity box
    and the wheel limits (1 - wheel_speed_margin) w_max of the rigid wheel map at q."""
    u = np.asarray(u, dtype=float)
    limits = np.asarray(control.rigid_velocity_limits, float)
    wheels = wheel_map(q, StiffnessMode.RIGID, robot)[:, :3] @ u
    wheel_limit = (1.0 - control.wheel_speed_margin) * robot.wheel_speed_limit_rad_s
    ratios = np.r_[np.abs(u) / limits, np.abs(wheels) / wheel_limit]
    worst = float(ratios.max())
    return u / worst if worst > 1.0 else u


def object_heading_offset(path: ReferencePath, object_pose) -> float:
    """Heading of the path where the object is minus the object's yaw: the object's heading
    frame is its own frame turned by this, so its heading starts along the path."""
    s, _ = path.project(np.asarray(object_pose[:2], float))
    return float(wrap_angle(path.at(s)[2] - object_pose[2]))
