"""Mode-switched MPC of paper eq. 10: one MathematicalProgram per stiffness mode, built once.

For mode s and horizon N (step dt), with q_0 the measured configuration:

    minimize    sum_{k=1..N} q~_k^T Q_s q~_k + sum_{k=0..N-1} u_k^T R_s u_k,  q~_k = q_k - q_ref
    subject to  q_{k+1} = q_k + J(q_k, s) u_k dt
                |W(q_0, s) u_k| <= (1 - margin) w_max       (all four wheels, every stage)
                |u_k| <= u_max(s),  |u_k - u_{k-1}| <= du_max(s) dt

The heading error is wrapped: q_ref's theta is moved by a multiple of 2 pi to within pi of
theta_0, so the program turns the short way. A mode's decision variables are only the inputs
it can use ([v_x, v_y, omega] rigid, [v1, v2] soft): the other columns of J are zero there, and
leaving them out fixes them to 0 exactly.

Two variants share this set-up (``ControlParams.solver``):
- "osqp" (default): the QP with J evaluated along the previous plan rolled out through the
  kinematics ("trajectory") or at q_0 ("initial"); every call only rewrites the dense coefficient
  arrays of the kept bindings (UpdateCoefficients, set_bounds).
- "snopt": J(q_k) at every stage as symbolic constraints, solved by SNOPT from the previous
  plan. benchmarks/mpc.py has the figures behind the default.

The wheel map is taken at q_0 for every stage. It does not depend on the pose, and in the rigid
mode the curvatures are constant, so there it is exact. In the soft modes the curvature moves
during the control period while u_0 is held, and W moves with it: near the chain limit the held
command can push a wheel past w_max although |W(q_0) u_0| is within it (measured 10.04 rad/s
against 10 for the target [0.02, 0, 0, 19.5, 19.5] from the straight start). So the applied
command is checked along its own roll-out over the control period (``limit_held_command``) and
scaled down until every wheel stays within (1 - margin) w_max at every instant.

Because the box, wheel and rate sets are the same convex sets at every stage and the anchor
u_{-1} is scaled into them, every program is feasible by construction: a failed solve is a
numerical failure, reported as a zero command and counted, never raised.
"""

from __future__ import annotations

import dataclasses as dc
import logging
import time
from typing import Protocol

import numpy as np
import pydrake.math as pm
from pydrake.solvers import (
    MathematicalProgram,
    MathematicalProgramResult,
    OsqpSolver,
    SnoptSolver,
    SolverOptions,
)

from twosr_drake.control.tracking import leg_references
from twosr_drake.geometry import wrap_angle
from twosr_drake.kinematics import StiffnessMode, jacobian, wheel_map
from twosr_drake.params import ControlParams, RobotParams

_log = logging.getLogger(__name__)

RIGID_INPUTS = (0, 1, 2)
SOFT_INPUTS = (3, 4)


def mode_inputs(mode: StiffnessMode) -> tuple[int, ...]:
    """Indices into u = [v_x, v_y, omega, v1, v2] a mode can use."""
    return RIGID_INPUTS if mode == StiffnessMode.RIGID else SOFT_INPUTS


def wrapped_reference(q0, q_ref) -> np.ndarray:
    """q_ref with its heading moved by k 2 pi to within pi of q0's, so errors are wrapped."""
    ref = np.array(q_ref, dtype=float)
    ref[2] = q0[2] + wrap_angle(ref[2] - q0[2])
    return ref


@dc.dataclass
class SolveStats:
    """One MPC call.

    Args:
        mode: the stiffness mode solved.
        solve_time_s: wall time of the whole call (coefficient update and solve).
        status: the solver's SolutionResult name, or the exception text.
        success: False when the command was replaced by zero.
        iterations: solver iterations (OSQP), -1 when the solver does not report them.
    """

    mode: StiffnessMode
    solve_time_s: float
    status: str
    success: bool
    iterations: int


@dc.dataclass
class MpcSolution:
    """The command to apply and what the program predicted.

    Args:
        command: u_0 as a full 5-vector (zero on failure), scaled so that holding it for
            one control period keeps every wheel within the bound.
        inputs: planned u_0..u_{N-1} (N x 5), zero on failure.
        predicted: predicted q_1..q_N (N x 5), q_0 repeated on failure.
        stats: solver statistics of the call.
        warm_start: the plan shifted by one step, to pass as ``warm_start`` to the next call
            in the same mode (zeros after a failure: the next call starts cold).
    """

    command: np.ndarray
    inputs: np.ndarray
    predicted: np.ndarray
    stats: SolveStats
    warm_start: np.ndarray


class Solver(Protocol):
    """What the MPC needs of a solver: pydrake's ``Solve(prog, initial_guess, options)``."""

    def Solve(self, prog, initial_guess, solver_options) -> MathematicalProgramResult: ...


def _mode_weights(mode: StiffnessMode, control: ControlParams):
    if mode == StiffnessMode.RIGID:
        return np.asarray(control.rigid_state_weights, float), np.asarray(
            control.rigid_input_weights, float
        )
    return np.asarray(control.soft_state_weights, float), np.asarray(
        control.soft_input_weights, float
    )


def _mode_limits(mode: StiffnessMode, control: ControlParams):
    """Velocity and per-second rate bounds on the mode's inputs."""
    if mode == StiffnessMode.RIGID:
        return np.asarray(control.rigid_velocity_limits, float), np.asarray(
            control.rigid_rate_limits, float
        )
    return (np.full(2, control.soft_velocity_limit_m_s), np.full(2, control.soft_rate_limit_m_s2))


class _ModeProgram:
    """The set-up common to both variants: variables, cost, wheel, box and rate constraints.

    The program's shape (horizon, variables, constraint bindings) is built once; its numbers
    (weights, limits, wheel margin) are set by ``set_numbers`` before every call, so one
    program serves contexts with different control numbers.
    """

    def __init__(self, mode: StiffnessMode, robot: RobotParams, control: ControlParams):
        self.mode = mode
        self.robot = robot
        self.n_steps = control.horizon_steps
        self.dt = control.horizon_dt_s
        self.inputs = mode_inputs(mode)
        self.n_u = len(self.inputs)
        n, m = self.n_steps, self.n_u
        self.select = np.zeros((5, m))
        self.select[list(self.inputs), range(m)] = 1.0
        self.prog = MathematicalProgram()
        self.q_vars = self.prog.NewContinuousVariables(n, 5, "q")
        self.u_vars = self.prog.NewContinuousVariables(n, m, "u")
        self.cost_gradient = np.zeros(n * (5 + m))
        self.cost = self.prog.AddQuadraticCost(
            np.eye(n * (5 + m)), self.cost_gradient, self._all_vars(), is_convex=True
        )
        self.wheel_matrix = np.zeros((4 * n, m * n))
        self.wheels = self.prog.AddLinearConstraint(
            self.wheel_matrix,
            np.full(4 * n, -np.inf),
            np.full(4 * n, np.inf),
            self.u_vars.reshape(-1),
        )
        self.box = self.prog.AddBoundingBoxConstraint(
            np.full(m * n, -np.inf), np.full(m * n, np.inf), self.u_vars.reshape(-1)
        )
        # u_0 - u_{-1}, u_1 - u_0, ...: a fixed difference matrix; only u_{-1} moves the bounds.
        diff = np.eye(m * n) - np.eye(m * n, k=-m)
        self.rates = self.prog.AddLinearConstraint(
            diff, np.full(m * n, -np.inf), np.full(m * n, np.inf), self.u_vars.reshape(-1)
        )
        self.period = control.control_period_s
        self.set_numbers(control)

    def set_numbers(self, control: ControlParams, speed_fraction: float = 1.0) -> None:
        """Take this call's weights, velocity and rate limits and wheel margin from
        ``control`` (the horizon and period stay the program's own); the velocity limits
        scaled by speed_fraction (a VMMP plan's local speed, control.tracking)."""
        n = self.n_steps
        self.u_max, rate = _mode_limits(self.mode, control)
        self.u_max = speed_fraction * self.u_max
        self.du_max = rate * self.dt
        self.wheel_limit = (1.0 - control.wheel_speed_margin) * self.robot.wheel_speed_limit_rad_s
        q_w, r_w = _mode_weights(self.mode, control)
        self.q_weights = q_w
        self.cost_hessian = 2.0 * np.diag(np.r_[np.tile(q_w, n), np.tile(r_w, n)])
        self.box.evaluator().set_bounds(np.tile(-self.u_max, n), np.tile(self.u_max, n))
        self.rate_lower = np.tile(-self.du_max, n)
        self.rate_upper = np.tile(self.du_max, n)

    def _all_vars(self):
        return np.r_[self.q_vars.reshape(-1), self.u_vars.reshape(-1)]

    def anchor(self, u_prev: np.ndarray, wheel: np.ndarray) -> np.ndarray:
        """The previous command in this mode's inputs, scaled into the box and wheel limits.

        Scaling (not clipping) keeps it inside both symmetric convex sets, so u_k = anchor for
        all k satisfies every constraint and the program stays feasible after a mode change.
        """
        u = np.asarray(u_prev, float)[list(self.inputs)]
        scale = 1.0
        for value, bound in ((np.abs(u), self.u_max), (np.abs(wheel @ u), self.wheel_limit)):
            worst = np.max(value / bound)
            if worst > 1.0:
                scale = min(scale, 1.0 / worst)
        return scale * u

    def update_common(self, q0, q_ref, u_prev) -> np.ndarray:
        """Rewrite cost, wheel and rate coefficients for this call; return W(q_0) E.

        q_ref is one reference (5) for every stage, or one per stage (N, 5)."""
        n, m = self.n_steps, self.n_u
        refs = np.broadcast_to(np.asarray(q_ref, float), (n, 5))
        refs = np.array([wrapped_reference(q0, ref) for ref in refs])
        self.cost_gradient[: 5 * n] = (-2.0 * self.q_weights * refs).reshape(-1)
        self.cost.evaluator().UpdateCoefficients(
            self.cost_hessian, self.cost_gradient, 0.0, is_convex=True
        )
        wheel = wheel_map(q0, self.mode, self.robot) @ self.select
        for k in range(n):
            self.wheel_matrix[4 * k : 4 * k + 4, m * k : m * k + m] = wheel
        self.wheels.evaluator().UpdateCoefficients(
            self.wheel_matrix, np.full(4 * n, -self.wheel_limit), np.full(4 * n, self.wheel_limit)
        )
        anchor = self.anchor(u_prev, wheel)
        self.rate_lower[:m] = anchor - self.du_max
        self.rate_upper[:m] = anchor + self.du_max
        self.rates.evaluator().set_bounds(self.rate_lower, self.rate_upper)
        return wheel

    @property
    def warm_start_size(self) -> int:
        """Length of this program's warm-start vector (its decision variables)."""
        return self.prog.num_vars()

    def next_warm_start(self, result: MathematicalProgramResult) -> np.ndarray:
        """The plan shifted by one step: the next call's initial guess."""
        q = result.GetSolution(self.q_vars)
        u = result.GetSolution(self.u_vars)
        q_next = np.vstack([q[1:], q[-1:]])
        u_next = np.vstack([u[1:], u[-1:]])
        return np.r_[q_next.reshape(-1), u_next.reshape(-1)]

    def nominal_inputs(self, warm_start: np.ndarray) -> np.ndarray:
        """The shifted previous plan (N x m), zeros before the first success."""
        n, m = self.n_steps, self.n_u
        return warm_start[5 * n : 5 * n + m * n].reshape(n, m)

    def limit_held_command(self, q0, command: np.ndarray, substeps: int = 2) -> np.ndarray:
        """Scale ``command`` (5) so that holding it for one control period from q0 keeps every
        wheel within the MPC's wheel limit at ``substeps + 1`` instants of its roll-out.

        In the rigid mode the curvatures (and so W) cannot change: the command is returned as
        it is. In a soft mode W changes smoothly and almost linearly over one period, so the
        start, middle and end bound it closely (tested at 20 instants per period). Scaling a
        command down slows the curvature change, so W moves less: the loop ends after a pass
        within the limit, at most four.
        """
        u = np.asarray(command, float).copy()
        if self.mode == StiffnessMode.RIGID:
            return u
        dt = self.period / substeps
        for _ in range(4):
            q = np.asarray(q0, float)
            worst = 0.0
            for _ in range(substeps + 1):
                jac = jacobian(q, self.mode, self.robot)
                worst = max(
                    worst, float(np.max(np.abs(wheel_map(q, self.mode, self.robot, jac=jac) @ u)))
                )
                q = q + jac @ u * dt
            if worst <= self.wheel_limit:
                return u
            u *= self.wheel_limit / worst
        return u


class LinearizedModeProgram(_ModeProgram):
    """The QP: dynamics q_{k+1} = q_k + J_k E u_k dt with J_k fixed for the call."""

    def __init__(self, mode, robot, control):
        super().__init__(mode, robot, control)
        n, m = self.n_steps, self.n_u
        self.along_trajectory = control.linearization == "trajectory"
        # [I 0 ...; -I I ...; ...] on q_1..q_N, then -dt J_k E on u_k: only the J blocks change.
        self.dyn_matrix = np.zeros((5 * n, n * (5 + m)))
        self.dyn_matrix[:, : 5 * n] = np.eye(5 * n) - np.eye(5 * n, k=-5)
        self.dyn_rhs = np.zeros(5 * n)
        self.dynamics = self.prog.AddLinearEqualityConstraint(
            self.dyn_matrix, self.dyn_rhs, self._all_vars()
        )

    def linearization(self, q0, warm_start: np.ndarray) -> list[np.ndarray]:
        """J_0..J_{N-1}: J at the previous plan (``warm_start``) rolled out from q0
        (q-bar_{k+1} = q-bar_k + J(q-bar_k) u-bar_k dt), or J(q0) at every stage."""
        q = np.asarray(q0, float)
        jac = jacobian(q, self.mode, self.robot)
        if not self.along_trajectory:
            return [jac] * self.n_steps
        nominal = self.nominal_inputs(warm_start) @ self.select.T
        jacobians = [jac]
        for k in range(1, self.n_steps):
            q = q + jacobians[-1] @ nominal[k - 1] * self.dt
            jacobians.append(jacobian(q, self.mode, self.robot))
        return jacobians

    def update(self, q0, q_ref, u_prev, warm_start: np.ndarray) -> np.ndarray:
        """Rewrite every coefficient for this call; return the initial guess to solve from."""
        n, m = self.n_steps, self.n_u
        self.update_common(q0, q_ref, u_prev)
        for k, jac in enumerate(self.linearization(q0, warm_start)):
            block = -self.dt * jac @ self.select
            self.dyn_matrix[5 * k : 5 * k + 5, 5 * n + m * k : 5 * n + m * k + m] = block
        self.dyn_rhs[:5] = q0
        self.dynamics.evaluator().UpdateCoefficients(self.dyn_matrix, self.dyn_rhs)
        return warm_start


class NonlinearModeProgram(_ModeProgram):
    """The nonlinear program: q_{k+1} = q_k + J(q_k, s) E u_k dt as symbolic constraints."""

    def __init__(self, mode, robot, control):
        super().__init__(mode, robot, control)
        self.q_start = self.prog.NewContinuousVariables(5, "q0")
        self.start = self.prog.AddBoundingBoxConstraint(np.zeros(5), np.zeros(5), self.q_start)
        states = np.vstack([self.q_start, self.q_vars])
        # J(q_k) is the kinematics' own (the plant's), evaluated on the symbolic states.
        # numpy's object-array loops report a floating-point "invalid" flag left behind by
        # pydrake's symbolic arithmetic; the expressions are tested against the float J.
        with np.errstate(invalid="ignore"):
            for k in range(self.n_steps):
                step = states[k] + self.dt * jacobian(states[k], mode, robot) @ (
                    self.select @ self.u_vars[k]
                )
                self.prog.AddConstraint(pm.eq(states[k + 1] - step, 0.0))

    def next_warm_start(self, result):
        return np.r_[super().next_warm_start(result), result.GetSolution(self.q_start)]

    def update(self, q0, q_ref, u_prev, warm_start: np.ndarray) -> np.ndarray:
        self.update_common(q0, q_ref, u_prev)
        q0 = np.asarray(q0, float)
        self.start.evaluator().set_bounds(q0, q0)
        if not warm_start.any():
            # Cold start: the states at q0 are consistent with zero inputs.
            return np.r_[np.tile(q0, self.n_steps), np.zeros(self.n_steps * self.n_u), q0]
        return np.r_[warm_start[:-5], q0]


class ModeSwitchedMpc:
    """The four mode programs, the solver, and the failure handling.

    Args:
        robot: robot parameters (J, wheel map, w_max).
        control: MPC settings.
        solver: anything with pydrake's ``Solve(prog, initial_guess, options)``; by default
            OSQP or SNOPT as ``control.solver`` says. Tests inject a failing one.

    The object holds no run state: the previous plan of a mode comes in as ``warm_start``
    and the next one goes out in ``MpcSolution.warm_start``, so the caller (the Drake system,
    which keeps it in its context's discrete state) decides whose plan it is. The programs'
    coefficient arrays are scratch, rewritten in full by every call.
    """

    def __init__(self, robot: RobotParams, control: ControlParams, *, solver: Solver | None = None):
        self.robot = robot
        self.control = control
        nonlinear = control.solver == "snopt"
        program = NonlinearModeProgram if nonlinear else LinearizedModeProgram
        self.programs = {mode: program(mode, robot, control) for mode in StiffnessMode}
        self.solver = (
            solver if solver is not None else (SnoptSolver() if nonlinear else OsqpSolver())
        )
        self.options = SolverOptions()
        if nonlinear:
            self.options.SetOption(
                SnoptSolver().solver_id(), "Major iterations limit", control.snopt_major_iterations
            )

    def warm_start_size(self, mode) -> int:
        """Length of mode s's warm-start vector."""
        return self.programs[StiffnessMode.from_stiffness(mode)].warm_start_size

    def solve(
        self,
        q0,
        q_ref,
        mode,
        u_prev=None,
        warm_start=None,
        control: ControlParams | None = None,
        leg_start=None,
        speed_fraction: float = 1.0,
    ) -> MpcSolution:
        """Solve mode s's program from q0 toward q_ref; never raises on a solver failure.

        Args:
            q0: measured configuration.
            q_ref: reference configuration (its heading is wrapped to within pi of q0's).
            mode: the stiffness mode to plan for.
            u_prev: the command applied during the last period (rate-limit anchor); zero
                when None.
            warm_start: the previous call's ``MpcSolution.warm_start`` in this mode; None or
                zeros start cold.
            control: this call's weights, limits and wheel margin (a Drake context's numeric
                parameters); None uses the controller's own. Its horizon, period and solver
                must be the controller's (the programs are built for them).
            leg_start: in the rigid mode, the start of the planned leg that ends at q_ref:
                the horizon's stages then aim along the leg (control.tracking.leg_references)
                instead of all at q_ref. None (or a soft mode): every stage aims at q_ref.
            speed_fraction: the rigid velocity limits (and the leg's pace) are scaled by it
                (a VMMP plan's local speed, control.tracking.local_tolerances).
        """
        mode = StiffnessMode.from_stiffness(mode)
        q0 = np.asarray(q0, float)
        u_prev = np.zeros(5) if u_prev is None else np.asarray(u_prev, float)
        program = self.programs[mode]
        warm_start = (
            np.zeros(program.warm_start_size)
            if warm_start is None
            else np.asarray(warm_start, float)
        )
        start = time.perf_counter()
        iterations = -1
        try:
            numbers = self.control if control is None else control
            rigid = mode == StiffnessMode.RIGID
            program.set_numbers(numbers, speed_fraction if rigid else 1.0)
            if rigid and leg_start is not None:
                q_ref = leg_references(
                    q0, leg_start, q_ref, program.n_steps, program.dt, numbers, speed_fraction
                )
            guess = program.update(q0, q_ref, u_prev, warm_start)
            result = self.solver.Solve(program.prog, guess, self.options)
            success = bool(result.is_success())
            status = result.get_solution_result().name
            iterations = _iterations(result)
        except Exception as error:  # noqa: BLE001 - a solver must never stop the simulation.
            result, success, status = None, False, f"exception: {error}"
        n = program.n_steps
        if success:
            # OSQP meets constraints to its tolerance (1e-3); the velocity box is an actuator
            # limit, so the plan is clipped onto it exactly.
            u_mode = np.clip(result.GetSolution(program.u_vars), -program.u_max, program.u_max)
            inputs = u_mode @ program.select.T
            predicted = result.GetSolution(program.q_vars)
            next_warm_start = program.next_warm_start(result)
            command = program.limit_held_command(q0, inputs[0])
        else:
            _log.warning("MPC solve failed in mode %s (%s): zero command", mode.label, status)
            inputs = np.zeros((n, 5))
            predicted = np.tile(q0, (n, 1))
            next_warm_start = np.zeros(program.warm_start_size)
            command = np.zeros(5)
        stats = SolveStats(mode, time.perf_counter() - start, status, success, iterations)
        return MpcSolution(command, inputs, predicted, stats, next_warm_start)


def _iterations(result: MathematicalProgramResult) -> int:
    """OSQP reports its iteration count; SNOPT and injected solvers do not."""
    try:
        return int(result.get_solver_details().iter)
    except (AttributeError, RuntimeError, TypeError):
        return -1
