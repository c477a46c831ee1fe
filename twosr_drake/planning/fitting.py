"""VMMP stage 6: configurations fitted to the control-point paths (paper section 4.0.5, eq. 20).

For each sample n of the smoothed, resampled paths the configuration q_n = [x, y, theta, k1, k2]
minimises

    sum_i w_i ||xi_i(q_n) - S_i(n)||  +  dq^T W dq  +  lambda_theta |theta - gamma_n|
        + lambda_kappa (|k1| + |k2|),                      dq = q_n - q_{n-1},

subject to |k_j| <= pi / (2 L), |x - S_m,x(n)|, |y - S_m,y(n)| <= planning.fit.position_bound_m and
|theta - gamma_n| <= planning.fit.heading_bound_rad. The problems are solved one after the other,
each warm-started from the previous solutions (q_{-1} = q_start): the initial guess is the linear
extrapolation 2 q_{n-1} - q_{n-2}, clipped to the bounds, which cut the SLSQP iterations from
18 to 12 on the benchmark's paths without changing the solutions.

Smooth reformulation. The norms and absolute values have kinks exactly where good fits land
(zero residual, zero curvature). Every |v| is replaced by the pseudo-Huber form
sqrt(v^2 + eps^2) - eps, one eps per unit (params.planning.fit.smoothing_*). It keeps the
problem at five variables with box bounds only (all bounds of eq. 20 are boxes), so each SLSQP
subproblem stays tiny. The alternative, a slack s_i >= ||r_i|| per norm, puts the solution on
the apex of a cone whose constraint gradient vanishes there (no constraint qualification, and
SLSQP stalls). The price of eps is a residual bias of about eps * F / w_i, with F the pull of
the regularisers, below 0.1 mm at the defaults; a smaller eps raises the curvature 1/eps that
BFGS must learn and costs iterations.

Angles. gamma_n is unwrapped onto the branch of the previous solution's heading before each
solve, so theta - gamma_n and theta - theta_{n-1} are the wrapped differences and stay smooth
inside one solve; the reported headings are wrapped to [-pi, pi).

Solver. scipy SLSQP with analytic gradients: 1.25 ms median, 1.5 ms p95 per configuration and
12 iterations on the synthetic paths of benchmarks/fitting.py, inside the 2 ms target. Drake's
MathematicalProgram with SNOPT on the same cost and gradient (``planning.fit.solver="snopt"``)
reaches the same residuals and curvature errors in 1.5 ms median (benchmarks/fitting.py --solver
slsqp snopt): SLSQP is the default because it is faster here.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions
from scipy.optimize import minimize

from twosr_drake.geometry import control_points_with_jacobian, wrap_angle
from twosr_drake.params import Params

FRONTS = ("head", "tail")
"""Which locomotion unit leads along the paths."""


@dc.dataclass(frozen=True)
class FitResult:
    """Configurations fitted along the control-point paths.

    Fields:
        configurations: (n, 5) fitted q_n = [x, y, theta, k1, k2] (m, rad, 1/m), theta
            wrapped to [-pi, pi).
        residuals_m: (n, 3) distances of the [front, middle, rear] control points to their
            targets S_f(n), S_m(n), S_r(n) (m).
        solve_time_s: (n,) wall time of each solve (s).
        gamma_rad: (n,) the heading target gamma_n: tangent of the middle path pointing
            towards the tail LU (rad, wrapped).
        iterations: (n,) SLSQP iterations per solve.
        status: (n,) SLSQP exit mode (0 = converged).
        success: (n,) whether each solve converged.
        front: the leading LU, "head" or "tail".
    """

    configurations: np.ndarray
    residuals_m: np.ndarray
    solve_time_s: np.ndarray
    gamma_rad: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    success: np.ndarray
    front: str


def heading_targets(middle_path, front: str, front_path=None, rear_path=None) -> np.ndarray:
    """gamma_n: tangent of the middle path at each sample, pointing towards the tail LU (rad).

    The paths run in the direction of travel, so the tangent points at the front LU; with the
    head in front the tail lies behind and gamma is the tangent turned by pi. Samples where the
    path does not move take the tangent of the nearest moving sample; with front_path and
    rear_path given, a sample whose middle point stands still between its neighbours (a turn
    in place) takes the direction from its rear to its
    front point instead.
    """
    middle_path = np.asarray(middle_path, dtype=float)
    if len(middle_path) < 2:
        raise ValueError("the middle path needs at least 2 samples to have a tangent")
    tangents = np.gradient(middle_path, axis=0)
    moving = np.hypot(tangents[:, 0], tangents[:, 1]) > 0.0
    if not moving.any():
        raise ValueError("the middle path does not move: its tangent is undefined")
    nearest = np.flatnonzero(moving)
    pick = nearest[np.abs(np.arange(len(tangents))[:, None] - nearest[None, :]).argmin(axis=1)]
    tangents = tangents[pick]
    if front_path is not None and rear_path is not None:
        steps = np.linalg.norm(np.diff(middle_path, axis=0), axis=1) == 0.0
        still = np.zeros(len(middle_path), dtype=bool)
        still[:-1] |= steps
        still[1:] |= steps
        chord = np.asarray(front_path, dtype=float) - np.asarray(rear_path, dtype=float)
        tangents = np.where(still[:, None], chord, tangents)
    travel = np.arctan2(tangents[:, 1], tangents[:, 0])
    return wrap_angle(travel + (np.pi if front == "head" else 0.0))


def _pseudo_abs(v, eps):
    """sqrt(v^2 + eps^2) - eps and its derivative: a smooth |v| (exact to eps)."""
    root = np.sqrt(v * v + eps * eps)
    return root - eps, v / root


def _solve_slsqp(evaluate, guess, lower, upper, plan) -> tuple[np.ndarray, int, int]:
    """scipy SLSQP on the box; returns (x, iterations, status 0 = converged)."""
    solution = minimize(
        lambda z: evaluate(z)[0],
        guess,
        jac=lambda z: evaluate(z)[1],
        method="SLSQP",
        bounds=list(zip(lower, upper)),
        options={"maxiter": plan.fit.max_iterations, "ftol": plan.fit.tolerance},
    )
    return solution.x, solution.nit, solution.status


def _solve_snopt(evaluate, guess, lower, upper, plan) -> tuple[np.ndarray, int, int]:
    """The same problem as a Drake MathematicalProgram solved by SNOPT (for comparison).

    The cost is a Python evaluator that feeds the analytic gradient into AutoDiffXd, so SNOPT
    sees exactly the function and derivative SLSQP does. Iterations are not reported (-1).
    """
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(5, "z")

    def cost(values):
        if values.dtype == float:
            return evaluate(values)[0]
        f, g = evaluate(ExtractValue(values).ravel())
        return AutoDiffXd(f, ExtractGradient(values).T @ g)

    prog.AddCost(cost, z)
    prog.AddBoundingBoxConstraint(lower, upper, z)
    options = SolverOptions()
    options.SetOption(SnoptSolver.id(), "Major optimality tolerance", plan.fit.tolerance**0.5)
    options.SetOption(SnoptSolver.id(), "Major iterations limit", plan.fit.max_iterations)
    result = SnoptSolver().Solve(prog, guess, options)
    return result.GetSolution(z), -1, 0 if result.is_success() else 1


def fit_configurations(
    front_path, middle_path, rear_path, q_start, *, front: str, params: Params
) -> FitResult:
    """Fit q_n to the n-th samples of the three control-point paths (eq. 20).

    Args:
        front_path, middle_path, rear_path: (n, 2) smoothed, equally resampled paths (m) of
            the front, middle and rear control points, in the direction of travel.
        q_start: the configuration before the first sample; the first solve is warm-started
            from it and its smoothness term measures the change from it.
        front: "head" or "tail", the LU that leads (it decides which end is front, and the
            direction of gamma_n).
        params: fit weights, bounds and solver settings from params.planning, the robot
            geometry and curvature limit from params.robot.

    Returns:
        FitResult; a solve that did not converge keeps its last iterate (inside the bounds)
        and is flagged in ``success``.
    """
    if front not in FRONTS:
        raise ValueError(f"front must be one of {FRONTS}, got {front!r}")
    paths = [np.asarray(p, dtype=float) for p in (front_path, middle_path, rear_path)]
    n = len(paths[1])
    if any(p.shape != (n, 2) for p in paths):
        raise ValueError(
            "front, middle and rear paths must be (n, 2) arrays of equal length, got "
            f"{[p.shape for p in paths]}"
        )
    targets = np.stack(paths, axis=1)  # (n, 3, 2): [front, middle, rear]
    robot, plan = params.robot, params.planning
    # geometry returns [head, middle, tail]; reorder to [front, middle, rear].
    order = [0, 1, 2] if front == "head" else [2, 1, 0]
    w_m, w_f, w_r = plan.fit.weights
    weights = np.array([w_f, w_m, w_r])
    smooth_w = np.asarray(plan.fit.smoothness_diag, dtype=float)
    k_max = robot.curvature_limit_per_m
    eps_r = plan.fit.smoothing_position_m
    eps_t = plan.fit.smoothing_heading_rad
    eps_k = plan.fit.smoothing_curvature_per_m
    # Variables scaled to metres of control-point motion (theta by the tip lever arm, kappa by
    # the tip's displacement per unit curvature), so that BFGS starts from a sensible Hessian.
    length = robot.segment_length_m
    reach = robot.connector_length_m + robot.lu_side_m
    scale = np.array(
        [1.0, 1.0, length + reach, length * (length / 2 + reach), length * (length / 2 + reach)]
    )
    gammas = heading_targets(paths[1], front, paths[0], paths[2])

    out = np.empty((n, 5))
    residuals = np.empty((n, 3))
    times, iterations, status = np.empty(n), np.empty(n, dtype=int), np.empty(n, dtype=int)
    previous = np.array(q_start, dtype=float)
    if previous.shape != (5,):
        raise ValueError(f"q_start must have 5 entries, got shape {previous.shape}")
    before = previous  # q_{n-2}, for the extrapolated initial guess
    for i in range(n):
        target = targets[i]
        gamma = previous[2] + wrap_angle(gammas[i] - previous[2])
        lower = np.array(
            [
                target[1, 0] - plan.fit.position_bound_m,
                target[1, 1] - plan.fit.position_bound_m,
                gamma - plan.fit.heading_bound_rad,
                -k_max,
                -k_max,
            ]
        )
        upper = np.array(
            [
                target[1, 0] + plan.fit.position_bound_m,
                target[1, 1] + plan.fit.position_bound_m,
                gamma + plan.fit.heading_bound_rad,
                k_max,
                k_max,
            ]
        )
        anchor = previous.copy()
        cache: dict = {}

        def evaluate(z, target=target, gamma=gamma, anchor=anchor, cache=cache):
            # SLSQP asks for the cost and the gradient at the same point in two calls.
            key = z.tobytes()
            if key not in cache:
                q = z / scale
                points, jac = control_points_with_jacobian(q, robot)
                r = points[order] - target
                norms = np.sqrt((r * r).sum(axis=1) + eps_r * eps_r)
                dq = q - anchor
                a_t, d_t = _pseudo_abs(q[2] - gamma, eps_t)
                a_k, d_k = _pseudo_abs(q[3:5], eps_k)
                cost = (
                    weights @ (norms - eps_r)
                    + dq @ (smooth_w * dq)
                    + plan.fit.lambda_theta * a_t
                    + plan.fit.lambda_kappa * a_k.sum()
                )
                grad = np.einsum("i,ij,ijk->k", weights / norms, r, jac[order]) + 2 * smooth_w * dq
                grad[2] += plan.fit.lambda_theta * d_t
                grad[3:5] += plan.fit.lambda_kappa * d_k
                cache.clear()
                cache[key] = (cost, grad / scale)
            return cache[key]

        guess = np.clip(2.0 * previous - before, lower, upper) * scale
        start = time.perf_counter()
        solve = _solve_snopt if plan.fit.solver == "snopt" else _solve_slsqp
        x, iterations[i], status[i] = solve(evaluate, guess, lower * scale, upper * scale, plan)
        times[i] = time.perf_counter() - start
        before = previous
        previous = np.clip(x / scale, lower, upper)
        points, _ = control_points_with_jacobian(previous, robot)
        residuals[i] = np.linalg.norm(points[order] - target, axis=1)
        out[i] = previous
    out[:, 2] = wrap_angle(out[:, 2])
    return FitResult(
        configurations=out,
        residuals_m=residuals,
        solve_time_s=times,
        gamma_rad=gammas,
        iterations=iterations,
        status=status,
        success=status == 0,
        front=front,
    )
