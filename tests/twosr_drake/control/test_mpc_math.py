"""The mode-switched MPC's math (twosr_drake.control.mpc), without Drake systems.

Expected values come from the problem statement (limits from ControlParams and RobotParams,
targets chosen here) and from the kinematics module, never from the MPC itself.
"""

import math

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgramResult

from twosr_drake.control.mpc import ModeSwitchedMpc, wrapped_reference
from twosr_drake.control.supervisor import mode11_curvature_pair
from twosr_drake.kinematics import (
    StiffnessMode,
    applied_command,
    curvature_rate_gain,
    jacobian,
    wheel_velocities,
)
from twosr_drake.params import Params

SOFT_MODES = [StiffnessMode.HEAD_SOFT, StiffnessMode.TAIL_SOFT, StiffnessMode.BOTH_SOFT]


@pytest.fixture(scope="module")
def params():
    return Params()


@pytest.fixture(scope="module")
def mpc(params):
    # Shared by the module's tests: the controller keeps no run state (warm starts go in and
    # out of ``solve``), so the tests cannot depend on their order.
    return ModeSwitchedMpc(params.robot, params.control)


def run_episode(mpc, params, q, ref, mode, steps):
    """Euler-integrate the kinematics under the MPC's commands; returns q and the commands."""
    u = np.zeros(5)
    warm_start = None
    commands = []
    period = params.control.control_period_s
    for _ in range(steps):
        solution = mpc.solve(q, ref, mode, u, warm_start)
        u, warm_start = solution.command, solution.warm_start
        commands.append(u)
        q = q + jacobian(q, mode, params.robot) @ u * period
    return q, np.array(commands)


def test_wrapped_reference_moves_heading_within_pi():
    ref = wrapped_reference([0, 0, -math.pi + 0.1, 0, 0], [1, 2, math.pi - 0.1, 3, 4])
    assert ref[2] == pytest.approx(-math.pi - 0.1)
    np.testing.assert_array_equal(ref[[0, 1, 3, 4]], [1, 2, 3, 4])


def test_angle_wrap_turns_the_short_way(params, mpc):
    q0 = np.array([0.0, 0.0, -math.pi + 0.1, 0.0, 0.0])
    q, commands = run_episode(
        mpc, params, q0.copy(), [0, 0, math.pi - 0.1, 0, 0], StiffnessMode.RIGID, 30
    )
    turned = np.sum(commands[:, 2]) * params.control.control_period_s
    assert turned == pytest.approx(-0.2, abs=0.02)
    assert np.all(commands[:, 2] <= 1e-6)


@pytest.mark.parametrize("mode", list(StiffnessMode))
def test_plan_respects_wheel_velocity_and_rate_limits(params, mpc, mode):
    c, robot = params.control, params.robot
    rng = np.random.default_rng(int(mode))
    for _ in range(10):
        q0 = np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(-3, 3), rng.uniform(-15, 15, 2)]
        ref = np.r_[q0[:3] + rng.uniform(-0.3, 0.3, 3), rng.uniform(-18, 18, 2)]
        u_prev = np.zeros(5)
        sol = mpc.solve(q0, ref, mode, u_prev)
        assert sol.stats.success
        for u in sol.inputs:
            w = wheel_velocities(q0, mode, u, robot)
            # the MPC's own limit, to OSQP's tolerance (0.1 % of w_max)
            assert (
                np.max(np.abs(w))
                <= robot.wheel_speed_limit_rad_s * (1 - c.wheel_speed_margin) + 1e-2
            )
        # the applied command also at the end of the control period
        w_end = wheel_velocities(sol.predicted[0], mode, sol.command, robot)
        assert np.max(np.abs(w_end)) <= robot.wheel_speed_limit_rad_s
        if mode == StiffnessMode.RIGID:
            limits = np.r_[c.rigid_velocity_limits, 0.0, 0.0]
            rates = np.r_[c.rigid_rate_limits, 0.0, 0.0]
        else:
            limits = np.r_[0.0, 0.0, 0.0, c.soft_velocity_limit_m_s, c.soft_velocity_limit_m_s]
            rates = np.r_[0.0, 0.0, 0.0, c.soft_rate_limit_m_s2, c.soft_rate_limit_m_s2]
        assert np.all(np.abs(sol.inputs) <= limits + 1e-6)
        steps = np.diff(np.vstack([u_prev, sol.inputs]), axis=0)
        # OSQP's feasibility tolerance, far below the limits themselves (>= 0.025 per step)
        assert np.all(np.abs(steps) <= rates * c.horizon_dt_s + 1e-4)


@pytest.mark.parametrize("mode", SOFT_MODES)
def test_soft_modes_use_only_the_lu_speeds(params, mpc, mode):
    # A reference with a large pose error: the rigid inputs would help, but the mode has none.
    sol = mpc.solve([0, 0, 0, 2.0, -3.0], [0.3, -0.2, 1.0, 10.0, 6.0], mode, np.zeros(5))
    assert sol.stats.success
    np.testing.assert_array_equal(sol.inputs[:, :3], 0.0)
    assert np.max(np.abs(sol.inputs[:, 3:])) > 1e-3


def test_rigid_mode_never_moves_the_lus(params, mpc):
    sol = mpc.solve(
        [0, 0, 0, 2.0, -3.0], [0.3, -0.2, 1.0, 10.0, 6.0], StiffnessMode.RIGID, np.zeros(5)
    )
    np.testing.assert_array_equal(sol.inputs[:, 3:], 0.0)


def test_rate_limit_anchor_is_scaled_into_the_new_mode(params, mpc):
    # The previous command came from a rigid mode far outside the soft limits: the soft
    # program must still be feasible.
    sol = mpc.solve(
        [0, 0, 0, 0, 0],
        [0, 0, 0, 8, 0],
        StiffnessMode.HEAD_SOFT,
        np.array([0.09, 0.07, 0.7, 0.3, -0.3]),
    )
    assert sol.stats.success


@pytest.mark.parametrize(
    "mode,ref",
    [
        (StiffnessMode.RIGID, [0.12, -0.08, 0.6, 0.0, 0.0]),
        (StiffnessMode.HEAD_SOFT, [0.0, 0.0, 0.0, 12.0, 0.0]),
        (StiffnessMode.TAIL_SOFT, [0.0, 0.0, 0.0, 0.0, -9.0]),
    ],
)
def test_episode_converges(params, mode, ref):
    mpc = ModeSwitchedMpc(params.robot, params.control)
    q, _ = run_episode(mpc, params, np.zeros(5), np.asarray(ref), mode, 100)
    assert np.hypot(*(q[:2] - ref[:2])) < params.control.position_tolerance_m
    assert abs(q[2] - ref[2]) < params.control.angle_tolerance_rad
    assert np.max(np.abs(q[3:] - ref[3:])) < params.control.shape_tolerance_per_m


class _FailingSolver:
    def __init__(self, raise_error=False):
        self.raise_error = raise_error

    def Solve(self, prog, initial_guess, solver_options):
        if self.raise_error:
            raise RuntimeError("solver crashed")
        return MathematicalProgramResult()  # kSolutionResultNotSet: not a success


@pytest.mark.parametrize("raise_error", [False, True])
def test_failed_solve_gives_zero_command_and_a_cold_start(params, raise_error):
    mpc = ModeSwitchedMpc(params.robot, params.control, solver=_FailingSolver(raise_error))
    for _ in range(2):
        sol = mpc.solve([0, 0, 0, 0, 0], [0.3, 0, 0, 0, 0], StiffnessMode.RIGID, np.zeros(5))
        np.testing.assert_array_equal(sol.command, 0.0)
        assert not sol.stats.success
        assert not sol.warm_start.any()


def test_solver_stats_are_recorded(params):
    mpc = ModeSwitchedMpc(params.robot, params.control)
    stats = mpc.solve([0, 0, 0, 0, 0], [0.3, 0, 0, 0, 0], StiffnessMode.RIGID, np.zeros(5)).stats
    assert stats.success and stats.status == "kSolutionFound"
    assert 0 < stats.solve_time_s < 1.0
    assert stats.iterations > 0  # OSQP reports them


def test_snopt_variant_solves_and_moves_toward_the_target():
    params = Params()
    params.control.solver = "snopt"
    mpc = ModeSwitchedMpc(params.robot, params.control)
    sol = mpc.solve([0, 0, 0, 0, 0], [0.2, 0.0, 0.0, 0.0, 0.0], StiffnessMode.RIGID, np.zeros(5))
    assert sol.stats.success
    assert sol.command[0] > 0 and abs(sol.command[1]) < 1e-3
    sol = mpc.solve([0, 0, 0, 0, 0], [0, 0, 0, 10.0, 0], StiffnessMode.HEAD_SOFT, np.zeros(5))
    assert sol.stats.success and np.all(sol.inputs[:, :3] == 0.0)


def test_mode11_curve_matches_integrated_rate_law(params):
    # Integrate d kappa_j / d tau = K_3(kappa_j) (tau = integral of v2 - v1) with small steps.
    kappa = np.array([2.0, -5.0])
    step = 1e-5
    while kappa[0] < 12.0:
        kappa = kappa + step * np.array([curvature_rate_gain(k, 3, params.robot) for k in kappa])
    predicted = mode11_curvature_pair([2.0, -5.0], kappa[0], params.robot)
    assert predicted == pytest.approx(kappa[1], abs=0.05)


def test_mode11_curve_keeps_equal_curvatures_equal_and_stops_at_the_chain_limit(params):
    # From equal curvatures both segments change at the same K_3, so they stay equal.
    for kappa1 in (-15.0, 0.0, 7.5, 20.0):
        assert mode11_curvature_pair([3.0, 3.0], kappa1, params.robot) == pytest.approx(
            kappa1, abs=1e-9
        )
    # kappa2 leads kappa1 upwards, so it reaches the stop first and stays clamped there.
    limit = params.robot.curvature_limit_per_m
    assert mode11_curvature_pair([0.0, 15.0], limit, params.robot) == limit
    assert mode11_curvature_pair([0.0, -15.0], -limit, params.robot) == -limit


def test_solve_is_a_function_of_its_arguments(params, mpc):
    """No state on the controller: the same call gives the same plan whatever ran before."""
    args = (
        [0.01, 0.0, 0.1, 5.0, -3.0],
        [0.0, 0.0, 0.0, 12.0, -3.0],
        StiffnessMode.HEAD_SOFT,
        np.zeros(5),
    )
    first = mpc.solve(*args)
    for q, ref in (([0, 0, 0, 0, 0], [0.1, 0, 0, 14.0, 0]), ([0, 0, 1, -5, 2], [0, 0, 0, 9, 2])):
        mpc.solve(q, ref, StiffnessMode.HEAD_SOFT, np.zeros(5), first.warm_start)
    again = mpc.solve(*args)
    np.testing.assert_array_equal(first.inputs, again.inputs)
    np.testing.assert_array_equal(first.warm_start, again.warm_start)


@pytest.mark.parametrize("mode", SOFT_MODES)
def test_held_command_keeps_every_wheel_within_the_limit_over_the_period(params, mpc, mode):
    """Episodes from the straight shape to targets at the chain limit: every applied command,
    held for its control period through the kinematics in fine steps, keeps every wheel
    within the MPC's wheel limit (1 - margin) w_max, although W changes with the curvature.
    The check is at 20 instants a period, the controller's at 3: 0.1 % of slack between them,
    far below the margin that separates the MPC's limit from w_max itself."""
    robot, c = params.robot, params.control
    limit = (1 - c.wheel_speed_margin) * robot.wheel_speed_limit_rad_s
    fine = 20
    for ref in ([0.02, 0, 0, 19.5, 19.5], [0, 0, 0, -19.5, 19.5], [0, 0, 0, 19.5, -19.5]):
        q, u, warm_start = np.zeros(5), np.zeros(5), None
        for _ in range(80):
            solution = mpc.solve(q, ref, mode, u, warm_start)
            u, warm_start = solution.command, solution.warm_start
            for _ in range(fine):
                assert np.max(np.abs(wheel_velocities(q, mode, u, robot))) <= limit * (1 + 1e-3)
                q = q + jacobian(q, mode, robot) @ applied_command(q, mode, u, robot) * (
                    c.control_period_s / fine
                )
